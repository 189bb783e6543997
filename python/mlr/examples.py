"""Generated example data: a camera driving through a corridor of coloured panels.

The frames have the structure recognition needs (neighbouring places look alike,
distant ones differ), so an eigenspace learned on them is meaningful, and they
need nothing but numpy to make.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Tuple

import numpy as np

from mlr import _core


def corridor_drive(
    frames: int = 240, height: int = 72, width: int = 96, seed: int = 0
) -> Tuple[np.ndarray, np.ndarray]:
    """Renders a drive down a corridor.

    Returns (images, commands): images (frames, height, width, 3) uint8 RGB, and
    commands (frames, 2) float32, the linear (m/s) and angular (rad/s)
    velocity that moved the camera to the next frame.
    """
    if frames < 2 or height < 8 or width < 8:
        raise ValueError(f"corridor_drive: expected frames >= 2 and a size of at least 8 x 8, "
                         f"got {frames} frames of {height} x {width}")
    rng = np.random.default_rng(seed)
    length = 40.0  # metres of corridor
    panels = 60
    panel_s = np.sort(rng.uniform(0, length, panels))
    panel_side = rng.choice([-1.0, 1.0], panels)
    panel_colour = rng.integers(40, 256, (panels, 3))
    panel_height = rng.uniform(0.6, 1.8, panels)

    dt = 0.1
    speed = length / (frames * dt) * 0.9
    yaw_rate = 0.25 * np.sin(np.linspace(0, 4 * np.pi, frames)) + rng.normal(0, 0.02, frames)
    yaw = np.cumsum(yaw_rate * dt) * 0.3
    s = np.arange(frames) * speed * dt

    rows = np.arange(height)[:, None]
    focal = width * 0.8
    images = np.empty((frames, height, width, 3), np.uint8)
    for f in range(frames):
        img = np.empty((height, width, 3), np.float32)
        horizon = height // 2
        img[:horizon] = np.array([90, 100, 120], np.float32) + rows[:horizon, :, None] * 0.6
        img[horizon:] = np.array([70, 60, 50], np.float32) + (rows[horizon:, :, None] - horizon) * 1.2
        # panels nearest last so that they cover the far ones
        ahead = panel_s - s[f]
        order = np.argsort(-ahead)
        for i in order:
            z = ahead[i]
            if z < 0.5 or z > 15:
                continue
            lateral = panel_side[i] * 1.5 - np.sin(yaw[f]) * z
            x0 = width / 2 + focal * (lateral - 0.4) / z
            x1 = width / 2 + focal * (lateral + 0.4) / z
            y0 = horizon - focal * (panel_height[i] - 0.8) / z
            y1 = horizon + focal * 0.8 / z
            c0, c1 = int(max(0, min(x0, x1))), int(min(width, max(x0, x1)))
            r0, r1 = int(max(0, y0)), int(min(height, y1))
            if c1 > c0 and r1 > r0:
                shade = np.clip(1.2 - z / 15, 0.3, 1.0)
                img[r0:r1, c0:c1] = panel_colour[i] * shade
        img += rng.normal(0, 3, img.shape)
        images[f] = np.clip(img, 0, 255).astype(np.uint8)
    commands = np.stack([np.full(frames, speed), yaw_rate], axis=1).astype(np.float32)
    return images, commands


def write_example(root: "str | Path", frames: int = 240, height: int = 72, width: int = 96,
                  seed: int = 0) -> Path:
    """Writes corridor_drive() frames as root/images/frame_0000.png ... and the
    commands as root/commands.csv; returns the images folder."""
    root = Path(root)
    images_dir = root / "images"
    images_dir.mkdir(parents=True, exist_ok=True)
    images, commands = corridor_drive(frames, height, width, seed)
    for i, image in enumerate(images):
        _core.write_image(str(images_dir / f"frame_{i:04d}.png"), image)
    with open(root / "commands.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "linear_velocity_mps", "angular_velocity_radps"])
        for i, (v, w) in enumerate(commands):
            writer.writerow([i, f"{v:.6f}", f"{w:.6f}"])
    return images_dir

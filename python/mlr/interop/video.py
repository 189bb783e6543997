"""Video files of image channels, read and written with PyAV (FFmpeg).

LeRobot keeps each camera's frames in mp4 files, several episodes back to back in one
file, each frame found by its time stamp. ``VideoReader`` walks one file's frames in
order and hands back the frame at each asked time (within a tolerance), so that a file
of many episodes is decoded once, front to back; ``VideoWriter`` encodes frames at a
constant rate with consecutive time stamps (frame k at k / fps seconds).
"""

from __future__ import annotations

import collections
import math
import os
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from mlr import _core

# LeRobot's own defaults (lerobot's VideoEncoderConfig): AV1 by SVT-AV1, 4:2:0, a key
# frame every 2 frames, CRF 30
CODECS = {"av1": "libsvtav1", "h264": "libx264"}
DEFAULT_CODEC = "av1"
DEFAULT_CRF = 30
DEFAULT_GOP = 2


def _av():
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1: errors only, not its banner on every file
    try:
        import av
    except ImportError:
        raise ImportError("mlr: video needs PyAV: pip install 'mlr[lerobot]' (or pip install av)") from None
    return av


class VideoReader:
    """The frames of one video file, asked for by time stamp in increasing order."""

    def __init__(self, path: Path, channels: int, tolerance_s: float):
        av = _av()
        self.path = Path(path)
        self.format = "gray" if channels == 1 else "rgb24"
        self.tolerance_s = float(tolerance_s)
        try:
            self._container = av.open(str(self.path))
            self._stream = self._container.streams.video[0]
        except (av.error.FFmpegError, IndexError, OSError) as e:
            raise _core.FormatError(f"{self.path}: not a readable video ({e})") from None
        self._stream.thread_type = "AUTO"
        self._frames: Optional[Iterator] = None
        self._ahead: collections.deque = collections.deque()  # frames decoded, not yet handed out: (time, frame)
        self.position = 0.0  # the time of the last frame handed out

    def _next(self):
        av = _av()
        if self._frames is None:
            self._frames = self._container.decode(self._stream)
        try:
            frame = next(self._frames)
        except StopIteration:
            return None
        except av.error.FFmpegError as e:
            raise _core.FormatError(f"{self.path}: damaged video ({e})") from None
        if frame.pts is None:
            raise _core.FormatError(f"{self.path}: a frame without a time stamp (not a video LeRobot writes)")
        return float(frame.pts * self._stream.time_base), frame

    def _ahead_at(self, k: int):
        """The k-th frame not yet handed out (0: the next), or None past the end."""
        while len(self._ahead) <= k:
            frame = self._next()
            if frame is None:
                return None
            self._ahead.append(frame)
        return self._ahead[k]

    def seek(self, time_s: float) -> None:
        """Starts decoding again at the key frame at or before time_s."""
        av = _av()
        if not (math.isfinite(time_s) and 0 <= time_s < 1e7):
            raise _core.FormatError(f"{self.path}: cannot seek to {time_s!r} s")
        try:
            self._container.seek(max(0, int(time_s / self._stream.time_base) - 1), backward=True, any_frame=False,
                                 stream=self._stream)
        except av.error.FFmpegError as e:
            raise _core.FormatError(f"{self.path}: cannot seek to {time_s:.4f} s ({e})") from None
        self._frames = None
        self._ahead.clear()
        self.position = 0.0

    def frame_at(self, time_s: float) -> np.ndarray:
        """The frame nearest to time_s, as (height, width, channels) uint8; the frames
        before it are passed over. Raises FormatError naming the file and the time where
        the nearest is further than the tolerance."""
        if not (math.isfinite(time_s) and time_s >= 0):
            raise _core.FormatError(f"{self.path}: no frame at {time_s!r} s")
        while True:
            first = self._ahead_at(0)
            if first is None:
                raise _core.FormatError(f"{self.path}: no frame at {time_s:.4f} s (the video ends before it)")
            t = first[0]
            second = self._ahead_at(1) if t < time_s else None
            if second is not None and abs(second[0] - time_s) <= abs(t - time_s):
                self._ahead.popleft()  # a later frame is nearer
                continue
            if abs(t - time_s) > self.tolerance_s:
                raise _core.FormatError(f"{self.path}: no frame at {time_s:.4f} s (the nearest is at {t:.4f} s, "
                                        f"tolerance {self.tolerance_s:g} s)")
            self._ahead.popleft()
            self.position = t
            image = first[1].to_ndarray(format=self.format)
            return image[:, :, None] if image.ndim == 2 else image

    def close(self) -> None:
        self._container.close()


class VideoWriter:
    """Encodes frames of one size at `fps`, frame k at k / fps seconds."""

    def __init__(self, path: Path, fps: int, height: int, width: int, channels: int, codec: str = DEFAULT_CODEC,
                 crf: int = DEFAULT_CRF, gop: int = DEFAULT_GOP):
        av = _av()
        if codec not in CODECS:
            raise ValueError(f"video: expected a codec of {', '.join(CODECS)}, got {codec!r}")
        if height % 2 or width % 2:
            raise ValueError(f"video: 4:2:0 video needs an even height and width, got {height} x {width}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.channels = channels
        self._container = av.open(str(self.path), mode="w")
        options = {"g": str(gop), "crf": str(crf)}
        if codec == "av1":
            options["preset"] = "12"
        self._stream = self._container.add_stream(CODECS[codec], rate=int(fps), options=options)
        self._stream.width, self._stream.height, self._stream.pix_fmt = width, height, "yuv420p"
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        av = _av()
        image = np.ascontiguousarray(image)
        frame = av.VideoFrame.from_ndarray(image[:, :, 0] if self.channels == 1 else image,
                                           format="gray" if self.channels == 1 else "rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()

    @property
    def size(self) -> int:
        return self.path.stat().st_size if self.path.exists() else 0

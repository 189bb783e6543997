"""The forklift in its warehouse as a gymnasium environment (the world, its physics
and its rendering are C++: mlr._core.sim)."""

from __future__ import annotations

from typing import Dict, Optional, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces

from mlr import _core

PRESETS = {"paper": (700, 900)}  # (height, width): the paper's camera
VARIATIONS = tuple(_core.sim.ForkliftEnv.variations)  # the scene variations, "none" first


def _box(spec: dict) -> spaces.Box:
    dtype = np.dtype(spec["dtype"])
    return spaces.Box(low=spec["low"].astype(dtype), high=spec["high"].astype(dtype), shape=spec["shape"],
                      dtype=dtype)


class ForkliftEnv(gymnasium.Env):
    """A forklift in a 20 x 20 m warehouse hall (see docs/simulation.md).

    Observation: Dict(camera uint8 (height, width, 3), ir float32 (8,) m, pose float32
    (3,) x, y m and yaw rad, fork float32 (1,) m). Action: float32 (3,) linear velocity
    in [-0.5, 1.5] m/s, angular velocity in [-1, 1] rad/s, fork target in [0, 1.5] m;
    values outside are clipped. Control at ``control_hz`` (10 Hz).

    task: "route" (start zone -> aisles -> goal zone), "pallet" (carry a pallet to
    the drop zone) or "tour" (laps of the hall's loop, a free drive in the paper's
    style: it succeeds by driving until ``time_limit`` without a collision). An episode
    ends (terminated) on success or a collision, and is truncated at ``time_limit``
    simulated seconds (a tour's success comes with that truncation). ``info`` holds is_success,
    collision, route_distance, progress, steps, time and stage. ``vertical_fov``: the
    camera's vertical field of view in rad; None takes the task's (1.0 on the route, 1.6
    for the pallet, whose top would leave a 1.0 rad view before the tines enter).

    variation: a change to the hall drawn from each episode's seed (``VARIATIONS``; see
    docs/simulation.md): "none" (default), the light ("dim", "bright", "warm"),
    "pallets_moved", "rack_shifted", or an unseen obstacle standing on the route ("box",
    "person"; route task). ``reset(options={"variation": kind})`` picks one for that
    episode. ``info["variation"]`` names it; with an obstacle, ``info["obstacle_gap"]``
    is the distance in m from the tines' tips to it, and ``sim.variation`` says where it
    stands.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "route",
        width: int = 160,
        height: int = 120,
        *,
        preset: Optional[str] = None,
        render_mode: Optional[str] = None,
        control_hz: float = 10.0,
        time_limit: float = 120.0,
        pallets: int = 3,
        camera: bool = True,
        vertical_fov: Optional[float] = None,
        gl_backend: str = "auto",
        variation: str = "none",
    ) -> None:
        if preset is not None:
            if preset not in PRESETS:
                raise ValueError(f"ForkliftEnv: unknown preset {preset!r}: expected one of {sorted(PRESETS)}")
            height, width = PRESETS[preset]
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"ForkliftEnv: render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        fov = 0.0 if vertical_fov is None else float(vertical_fov)  # 0: the task's
        self._sim = _core.sim.ForkliftEnv(task, int(width), int(height), fov, float(control_hz),
                                         5.0 * float(control_hz), float(time_limit), int(pallets), bool(camera),
                                         gl_backend, str(variation))
        self.observation_space = spaces.Dict({s["name"]: _box(s) for s in self._sim.observation_spec()})
        self.action_space = _box(_core.sim.ForkliftEnv.action_spec())
        self.metadata = dict(self.metadata, render_fps=int(control_hz))
        self._last = None

    @property
    def sim(self):
        """The C++ environment (pose, route, zones, pallets, render_map)."""
        return self._sim

    @property
    def task(self) -> str:
        return self._sim.task

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> Tuple[Dict[str, np.ndarray], dict]:
        super().reset(seed=seed)
        # the episode comes from one number: the seed given, or one drawn from np_random
        episode = int(seed) if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        if episode < 0:
            raise ValueError(f"ForkliftEnv.reset: expected a seed >= 0, got {seed}")
        unknown = sorted(set(options or {}) - {"variation"})
        if unknown:
            raise ValueError(f"ForkliftEnv.reset: unknown options {unknown}: expected only 'variation'")
        variation = (options or {}).get("variation", "")
        if not isinstance(variation, str):
            raise ValueError(f"ForkliftEnv.reset: expected a variation name (str), got {type(variation).__name__}")
        obs, info = self._sim.reset(episode, variation)
        info["seed"] = episode
        self._last = obs
        return obs, info

    def step(self, action) -> Tuple[Dict[str, np.ndarray], float, bool, bool, dict]:
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"ForkliftEnv.step: expected a float32 action of shape (3,), got dtype {a.dtype}")
        if a.shape != (3,):
            raise ValueError(f"ForkliftEnv.step: expected an action of shape (3,), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"ForkliftEnv.step: expected finite action values, got {a.tolist()}")
        obs, reward, terminated, truncated, info = self._sim.step(a.astype(np.float32, copy=False))
        self._last = obs
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode != "rgb_array":
            return None
        if self._last is None:
            raise gymnasium.error.ResetNeeded("ForkliftEnv.render: call reset() first")
        return self._last["camera"]

    def render_map(self, width: int = 800, height: int = 800) -> np.ndarray:
        """The hall from above with the route, zones, pallets and the forklift."""
        return self._sim.render_map(width, height)

    def close(self) -> None:
        self._last = None


# The action noise (std of velocity m/s, angular velocity rad/s, fork m) executed while
# recording demonstrations, so that they show recoveries, by task: the route's, and
# half of it for the pallet, whose pockets leave 7.5 cm (the pallet expert succeeds on
# 49 of 50 seeds at this noise, and on none at the route's).
DEMONSTRATION_NOISE = {"route": (0.1, 0.3, 0.0), "tour": (0.1, 0.3, 0.0), "pallet": (0.05, 0.15, 0.0)}


class ForkliftExpert:
    """The scripted expert: pure pursuit along the route, or the pallet sequence
    (approach, insert, lift, carry, set down).

    ``expert(env)`` gives the clean action for the environment's current state (what a
    recorder should store). ``expert.perturb(action)`` adds Gaussian noise of std
    ``noise`` (m/s, rad/s, m; a number or three) to what is executed, so that
    demonstrations also show recoveries from small mistakes.
    """

    def __init__(self, speed: float = 1.0, lookahead: float = 1.2, noise=0.0, seed: Optional[int] = None):
        self._expert = _core.sim.ForkliftExpert(speed, lookahead)
        self.noise = np.broadcast_to(np.asarray(noise, np.float64), (3,)).copy()
        if np.any(self.noise < 0) or not np.all(np.isfinite(self.noise)):
            raise ValueError(f"ForkliftExpert: expected noise >= 0, got {noise}")
        self._rng = np.random.default_rng(seed)
        self._low = _core.sim.ForkliftEnv.action_spec()["low"].astype(np.float32)
        self._high = _core.sim.ForkliftEnv.action_spec()["high"].astype(np.float32)

    def __call__(self, env) -> np.ndarray:
        base = env.unwrapped if hasattr(env, "unwrapped") else env
        return self._expert.act(base.sim)

    def perturb(self, action: np.ndarray) -> np.ndarray:
        """The action with the expert's noise added, clipped to the action space."""
        noisy = np.asarray(action, np.float64) + self._rng.normal(0.0, 1.0, 3) * self.noise
        return np.clip(noisy, self._low, self._high).astype(np.float32)

"""Scripted dataset collection: run an expert in a gymnasium environment and record
every step into Memory, one recording per episode; episodes that failed are set aside
(ROOT/.rejected/, which Memory does not read) unless asked to keep them."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np

from mlr._progress import ProgressBar
from mlr.evaluate import EpisodeOutcome, StartCheck, env_name, warn_same_start
from mlr.experts import expert_caller, expert_name, resolve_expert
from mlr.memory import Channel, Recording, Schema

_PathLike = Union[str, "os.PathLike[str]"]
_DTYPES = {"uint8", "int32", "int64", "float32", "float64"}
KEEP = ("successful", "all")
REJECTED = ".rejected"  # hidden: Memory.open skips folders whose name starts with "."


def _channel(name: str, space) -> Channel:
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return Channel.numeric(name, [1], "int64")
    if not isinstance(space, spaces.Box):
        raise ValueError(f"collect: channel {name!r}: expected a Box or Discrete space, got {type(space).__name__}")
    shape = tuple(space.shape)
    dtype = np.dtype(space.dtype)
    if dtype == np.uint8 and len(shape) in (2, 3) and (len(shape) == 2 or shape[2] in (1, 3)) and min(shape[:2]) >= 8:
        return Channel.image(name, int(shape[0]), int(shape[1]), 1 if len(shape) == 2 else int(shape[2]))
    kind = dtype.name if dtype.name in _DTYPES else ("float64" if dtype.kind == "f" else "int64")
    return Channel.numeric(name, [int(s) for s in shape] or [1], kind)


def schema_of(env) -> Schema:
    """The recording schema of an environment: one channel per observation entry (a
    Dict's keys; a single space is "observation"), images for uint8 (h, w[, 1 or 3])
    Boxes, and the action as "action"."""
    from gymnasium import spaces

    observation = env.observation_space
    if isinstance(observation, spaces.Dict):
        channels = [_channel(name, space) for name, space in observation.spaces.items()]
    else:
        channels = [_channel("observation", observation)]
    if any(c.name == "action" for c in channels):
        raise ValueError("collect: the observation has an entry called 'action'; the action needs that name")
    channels.append(_channel("action", env.action_space))
    return Schema(channels)


def _values(observation, schema: Schema) -> Dict[str, np.ndarray]:
    if not isinstance(observation, dict):
        observation = {"observation": observation}
    out = {}
    for c in schema.channels:
        if c.name == "action":
            continue
        v = np.asarray(observation[c.name])
        if c.kind == "image" and v.ndim == 3 and c.shape[2] == 1:
            v = v[:, :, 0]
        out[c.name] = v.reshape(c.shape) if c.kind != "image" else v
    return out


def action_label(action, discrete: bool) -> np.ndarray:
    """An expert's action as the "action" channel records it: a flat vector, int64 for
    a Discrete action space."""
    clean = np.asarray(action).reshape(-1)
    return clean.astype(np.int64) if discrete else clean


def collect(
    env,
    expert: Optional[Callable] = None,
    episodes: int = 10,
    root: _PathLike = "memory",
    *,
    seeds: Optional[Sequence[int]] = None,
    label: str = "demo",
    durability: Union[str, int] = 10,
    max_steps: Optional[int] = None,
    rate_hz: Optional[float] = None,
    keep: str = "successful",
    progress: bool = True,
) -> List[dict]:
    """Runs `expert` for `episodes` episodes of `env` and records each as
    ROOT/<label>-<seed>/: every observation entry and the expert's action.

    env: a gymnasium environment or an id (gymnasium.make). expert: a callable or a
    ``module:function`` spec, called as expert(env), expert(env, observation) or
    expert(observation) (see mlr.experts), returning an action; default: the forklift's
    scripted expert with the task's action noise for mlr/Forklift-v0
    (mlr.envs.forklift.DEMONSTRATION_NOISE). If the expert has
    ``perturb(action)``, the perturbed action is executed and the clean one recorded,
    so the demonstrations show recoveries from small mistakes. seeds: one per episode
    (default 0, 1, ...), recorded in each recording's episode.json with its steps,
    return, success (None where the environment never reports it; see
    mlr.evaluate.EpisodeOutcome), success_step, collision and end. An episode that
    started from the same observation as an earlier seed's names that seed under
    ``same_first_observation_as``; when all of them did (an environment that ignores the
    seed), a SeedIgnoredWarning is issued, once.

    rate_hz: record at this rate while the environment steps at its own
    (``metadata["render_fps"]``, the control rate: 10 Hz for the forklift): a step is
    recorded when the recording's clock comes due, so 1 records every tenth step of the
    forklift, as the paper recorded at 1 Hz. Time stamps are the steps' own times
    (step / control rate). Default: every step. max_steps: end each episode after that
    many steps (an end the summary calls "truncated").

    keep: "successful" (default): once every episode is recorded, those that did not
    succeed are moved to ROOT/.rejected/<name>/ (replacing an earlier rejected one of
    that name), out of the memory (Memory skips hidden folders) but kept to be looked
    at; "success" counts as mlr.evaluate.success_count does (an episode that never
    reported it failed once any episode did), so an environment that never reports
    success keeps everything. "all": every episode stays. Returns the summaries, each
    with ``kept`` (whether it is in the memory) and ``recording`` (where it is now).
    """
    import gymnasium

    if isinstance(env, str):
        env = gymnasium.make(env)
    if int(episodes) < 1:
        raise ValueError(f"collect: expected episodes >= 1, got {episodes}")
    if keep not in KEEP:
        raise ValueError(f"collect: keep must be one of {KEEP}, got {keep!r}")
    seeds = list(range(int(episodes))) if seeds is None else [int(s) for s in seeds]
    if len(seeds) != int(episodes):
        raise ValueError(f"collect: expected {episodes} seeds, got {len(seeds)}")
    expert = resolve_expert(env, expert, "collect", noise="demonstration", seed=seeds[0])
    call = expert_caller(expert)
    perturb = getattr(expert, "perturb", None)
    schema = schema_of(env)
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)
    rate = float(env.metadata.get("render_fps") or 0)
    if rate_hz is not None:
        rate_hz = float(rate_hz)
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"collect: expected rate_hz > 0, got {rate_hz}")
        if rate <= 0:
            raise ValueError("collect: rate_hz needs the environment's control rate (metadata['render_fps']), "
                             f"which {env_name(env)} does not give")
        if rate_hz > rate + 1e-9:
            raise ValueError(f"collect: cannot record at {rate_hz:g} Hz, faster than the environment steps "
                             f"({rate:g} Hz)")
    env_id = env_name(env)
    env_kwargs = {k: v for k, v in (env.spec.kwargs if env.spec is not None else {}).items()
                  if isinstance(v, (str, int, float, bool))}
    task = getattr(env.unwrapped, "task", None)  # the forklift's; other suites' tasks may be any object
    if isinstance(task, (str, int, float, bool)):
        env_kwargs.setdefault("task", task)
    Path(root).mkdir(parents=True, exist_ok=True)
    bar = ProgressBar("collecting") if progress else None
    summaries, starts = [], StartCheck()
    try:
        for k, seed in enumerate(seeds):
            source = json.dumps({"env": env_id, "env_kwargs": env_kwargs, "seed": seed,
                                 "expert": expert_name(expert)})
            name = f"{label}-{seed:06d}" if seed >= 0 else f"{label}-n{-seed:06d}"
            observation, info = env.reset(seed=seed)
            earlier = starts.add(seed, observation)
            outcome = EpisodeOutcome()
            total, steps, samples, end = 0.0, 0, 0, "running"
            due = 0.0  # the recording's clock: the time its next sample is due
            with Recording.create(root, schema, label=name, rate_hz=rate if rate_hz is None else rate_hz,
                                  source=source, durability=durability) as recording:
                while True:
                    action = call(env, observation)
                    clean = action_label(action, discrete)
                    executed = perturb(action) if perturb is not None else action
                    time_stamp = steps / rate if rate > 0 else float(steps)
                    if rate_hz is None or time_stamp >= due - 1e-9:
                        recording.append(time_stamp=time_stamp, action=clean, **_values(observation, schema))
                        samples += 1
                        if rate_hz is not None:
                            due = samples / rate_hz
                    observation, reward, terminated, truncated, info = env.step(
                        int(clean[0]) if discrete and perturb is None else executed)
                    total += float(reward)
                    steps += 1
                    outcome.update(steps, info)
                    if terminated or truncated or (max_steps is not None and steps >= max_steps):
                        end = "terminated" if terminated else "truncated"
                        break
            summary = {"recording": str(recording.path), "seed": seed, "steps": steps, "samples": samples,
                       "return": total,
                       "success": outcome.success, "success_step": outcome.success_step,
                       "collision": outcome.collision, "end": end}
            if earlier is not None:
                summary["same_first_observation_as"] = earlier
            _write_json(Path(recording.path) / "episode.json", summary)
            summaries.append(summary)
            if bar:
                bar.update((k + 1) / len(seeds))
    finally:
        if bar:
            bar.close()
    if starts.ignored():
        warn_same_start(env, *starts.ignored())
    reported = any(s["success"] is not None for s in summaries)
    for summary in summaries:
        summary["kept"] = keep == "all" or not reported or summary["success"] is True
        if not summary["kept"]:
            summary["recording"] = str(_reject(Path(summary["recording"])))
            _write_json(Path(summary["recording"]) / "episode.json", summary)
    return summaries


def _reject(recording: Path) -> Path:
    """Moves a recording into ROOT/.rejected/ (replacing one of its name); gives its new path."""
    target = recording.parent / REJECTED / recording.name
    target.parent.mkdir(exist_ok=True)
    if target.exists():
        shutil.rmtree(target)
    os.replace(recording, target)
    return target


def _write_json(path: Path, value) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(value, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def episodes_of(root: _PathLike) -> List[dict]:
    """The episode.json summaries of the recordings under root, in name order."""
    out = []
    for p in sorted(Path(root).iterdir()):
        f = p / "episode.json"
        if p.is_dir() and f.is_file():
            out.append(json.loads(f.read_text()))
    return out

"""Closed-loop evaluation: run policies on held-out seeds and measure them (success with
a 95% confidence interval where the environment reports it, the return with its 95%
t-interval always, collisions where reported, distance from the route, episode time,
recognition latency, novelty gate), beside the baselines that show what the eigenspace
buys: the expert, open-loop replay of a demonstration, and 1-NN on raw pixels."""

from __future__ import annotations

import hashlib
import math
import time
import warnings
from typing import Callable, List, Optional, Sequence

import numpy as np

from mlr import _core
from mlr._progress import ProgressBar


wilson_interval = _core.wilson_interval
t_quantile_975 = _core.t_quantile_975


def mean_interval(values: Sequence[float]) -> Optional[tuple]:
    """The 95% t-interval of the mean, (low, high): mean ± t(0.975, n-1) · sd / sqrt(n),
    sd with n - 1. None for fewer than two values."""
    x = np.asarray(values, np.float64)
    if len(x) < 2:
        return None
    half = t_quantile_975(len(x) - 1) * float(x.std(ddof=1)) / math.sqrt(len(x))
    return (float(x.mean()) - half, float(x.mean()) + half)


# ---- what an episode came to ----

def _flag(info: dict, keys) -> Optional[bool]:
    """Whether any of `keys` is truthy in info; None when info has none of them."""
    present = [info[k] for k in keys if k in info]
    if not present:
        return None
    return any(bool(np.any(v)) if isinstance(v, np.ndarray) else bool(v) for v in present)


class EpisodeOutcome:
    """Success and collision as an environment reports them, step by step: the one rule.

    Success: ``info["is_success"]`` or ``info["success"]`` truthy at any step (many
    environments go on after succeeding, or report it under either name); the first such
    step (1: after the first step) is kept. None (unknown) when the episode never
    reported either key. Collision: ``info["collision"]`` truthy at any step, None when
    never reported. The info of reset() does not count.
    """

    def __init__(self) -> None:
        self.success: Optional[bool] = None
        self.success_step: Optional[int] = None
        self.collision: Optional[bool] = None

    def update(self, step: int, info: dict) -> None:
        success = _flag(info, ("is_success", "success"))
        if success is not None:
            if success and not self.success:
                self.success_step = int(step)
            self.success = bool(self.success) or success
        collision = _flag(info, ("collision",))
        if collision is not None:
            self.collision = bool(self.collision) or collision


def success_count(episodes: List[dict]) -> Optional[tuple]:
    """(successes, episodes), counting an episode that never reported success as a
    failure once any episode did (an environment may report the key only on success);
    None when none reported it."""
    if not any(e["success"] is not None for e in episodes):
        return None
    return sum(e["success"] is True for e in episodes), len(episodes)


class SeedIgnoredWarning(UserWarning):
    """Every episode started from the same observation, whatever its seed."""


class StartCheck:
    """Catches an environment that ignores reset(seed=...): notes each episode's first
    observation. Two seeds may share a start by chance where starts are few (a grid of
    positions), so only every seed starting alike counts as ignoring the seed."""

    def __init__(self) -> None:
        self._first_seed: dict = {}  # observation digest -> the first seed that gave it
        self._seeds: list = []

    def add(self, seed: int, observation) -> Optional[int]:
        """The earlier, different seed whose episode started from this observation, or None."""
        digest = hashlib.blake2b(digest_size=16)
        items = sorted(observation.items()) if isinstance(observation, dict) else [("", observation)]
        for key, value in items:
            value = np.ascontiguousarray(value)
            digest.update(f"{key}:{value.dtype.str}:{value.shape};".encode())
            digest.update(value.tobytes())
        if int(seed) not in self._seeds:
            self._seeds.append(int(seed))
        earlier = self._first_seed.setdefault(digest.digest(), int(seed))
        return earlier if earlier != int(seed) else None

    def ignored(self) -> Optional[list]:
        """[first seed, second seed] when two or more different seeds all started from
        one observation; None otherwise."""
        if len(self._seeds) >= 2 and len(self._first_seed) == 1:
            return self._seeds[:2]
        return None


def env_name(env) -> str:
    """A gymnasium environment's id, or its class name when it was not made by id."""
    spec = getattr(env, "spec", None)
    return spec.id if spec is not None else type(getattr(env, "unwrapped", env)).__name__


def warn_same_start(env, first: int, second: int) -> str:
    """Issues the SeedIgnoredWarning for seeds that all started alike; gives its message."""
    message = (f"seeds {first}, {second}, ... all started from the same observation: {env_name(env)} seems to "
               "ignore reset(seed=...) (some suites fix the task when the environment is made), so its episodes "
               "may repeat one another; make one environment per task, or check how it is seeded")
    warnings.warn(message, SeedIgnoredWarning, stacklevel=3)
    return message


def _discrete_action(action) -> int:
    return round(float(np.asarray(action).reshape(-1)[0]))


def run_episodes(env, make_policy: Callable, seeds: Sequence[int], *, name: str = "policy",
                 progress: bool = True, max_steps: Optional[int] = None,
                 label: Optional[Callable] = None) -> dict:
    """Runs one policy for an episode per seed. make_policy(env) gives a callable
    observation -> action, made once; it may have ``reset(observation)`` (called at each
    episode's start), ``gated`` (whether its last action came from the novelty gate) and
    ``last`` (its last Recognition). For a Discrete action space the action is given to
    the environment as an int. label(env, observation), if given (an expert's caller,
    mlr.experts.expert_caller), is asked at every state the policy visits, without being
    executed: each episode then keeps its ``actions`` and the label's ``expert_actions``
    (what `mlr plot run` draws). Success and collision follow EpisodeOutcome. Returns the
    per-episode results, a summary and ``warnings`` (a SeedIgnoredWarning, issued once,
    when all the different seeds start from the same observation; see StartCheck)."""
    from gymnasium import spaces

    policy = make_policy(env)
    discrete = isinstance(env.action_space, spaces.Discrete)
    episodes, starts, repeated = [], StartCheck(), 0
    bar = ProgressBar(f"evaluating {name}") if progress else None
    try:
        for k, seed in enumerate(seeds):
            observation, info = env.reset(seed=int(seed))
            repeated += starts.add(seed, observation) is not None
            wall = time.perf_counter()
            outcome = EpisodeOutcome()
            if hasattr(policy, "reset"):
                policy.reset(observation)
            steps, gated, distances, latencies, trajectory, matched = 0, 0, [], [], [], []
            actions, labels = [], []
            total = 0.0
            while True:
                if label is not None:
                    labels.append([float(v) for v in np.asarray(label(env, observation), np.float64).reshape(-1)])
                start = time.perf_counter()
                action = policy(observation)
                latencies.append(time.perf_counter() - start)
                if label is not None:
                    actions.append([float(v) for v in np.asarray(action, np.float64).reshape(-1)])
                gated += int(bool(getattr(policy, "gated", False)))
                last = getattr(policy, "last", None)
                if last is not None and getattr(last, "consensus", None) is not None:
                    matched.append(int(last.consensus[0]) if isinstance(last.consensus, tuple) else int(last.consensus))
                if isinstance(observation, dict) and "pose" in observation:
                    trajectory.append([float(v) for v in np.asarray(observation["pose"])[:2]])
                observation, reward, terminated, truncated, info = env.step(
                    _discrete_action(action) if discrete else action)
                total += float(reward)
                steps += 1
                outcome.update(steps, info)
                if "route_distance" in info:
                    distances.append(float(info["route_distance"]))
                if terminated or truncated or (max_steps is not None and steps >= max_steps):
                    break
            wall = time.perf_counter() - wall
            if isinstance(observation, dict) and "pose" in observation:
                trajectory.append([float(v) for v in np.asarray(observation["pose"])[:2]])
            rate = float(env.metadata.get("render_fps") or 0)
            episodes.append({
                "seed": int(seed),
                "success": outcome.success,
                "success_step": outcome.success_step,
                "collision": outcome.collision,
                "steps": steps,
                "time": float(info.get("time", steps / rate if rate else steps)),
                "return": total,
                "wall_s": wall,
                "progress": float(info.get("progress", float("nan"))),
                "mean_route_distance": float(np.mean(distances)) if distances else float("nan"),
                "gate_fires": gated,
                "latency_ms_p50": 1e3 * float(np.median(latencies)),
                "latency_ms_p99": 1e3 * float(np.percentile(latencies, 99)),
                "latencies_ms": [1e3 * v for v in latencies],
                "trajectory": trajectory,
                "matched": matched,
            })
            if label is not None:
                episodes[-1].update(actions=actions, expert_actions=labels)
            if bar:
                bar.update((k + 1) / len(seeds))
    finally:
        if bar:
            bar.close()
    summary = summarize(episodes)
    for e in episodes:
        del e["latencies_ms"]  # summarised; each episode keeps its own p50 and p99
    found = starts.ignored()
    summary["same_first_observation"] = found  # every seed alike: the environment ignores the seed
    summary["repeated_starts"] = repeated  # episodes that started where an earlier seed's did
    result = {"name": name, "episodes": episodes, "summary": summary, "warnings": []}
    if found:
        result["warnings"].append(warn_same_start(env, *found))
    return result


def summarize(episodes: List[dict]) -> dict:
    """Success (count, rate, 95% Wilson interval; None where no episode reported it),
    return (mean, sd, 95% t-interval), collisions (None where never reported), route
    distance, time, gate and latency quantiles over every step: the statistics
    mlr-recognize --sim reports, computed by the same code (mlr/episodes.h); and how
    much faster than real time the run went."""
    summary = _core.summarize_episodes(episodes)
    for key in ("success_ci95", "return_ci95"):
        summary[key] = list(summary[key]) if summary[key] is not None else None
    wall = sum(e["wall_s"] for e in episodes)
    # simulated seconds per wall-clock second, environment and policy together
    summary["realtime_factor"] = sum(e["time"] for e in episodes) / max(1e-9, wall)
    return summary


# ---- the baselines ----

def expert_policy(expert) -> Callable:
    """The expert as a policy: a callable or a module:function spec (mlr.experts'
    loader and calling convention), given the environment and the observation."""
    from mlr.experts import expert_caller, load_expert

    call = expert_caller(load_expert(expert) if isinstance(expert, str) else expert)

    def make(env):
        return lambda observation: call(env, observation)
    return make


class ReplayPolicy:
    """Open-loop replay: the command sequence of the demonstration whose start pose is
    nearest the episode's, step by step, then stop."""

    def __init__(self, demonstrations: List[dict]):
        if not demonstrations:
            raise ValueError("ReplayPolicy: expected at least one demonstration")
        self.demonstrations = demonstrations
        self.actions = None
        self.step = 0

    def reset(self, observation) -> None:
        if isinstance(observation, dict) and "pose" in observation and self.demonstrations[0].get("start") is not None:
            here = np.asarray(observation["pose"], np.float64)
            best = min(self.demonstrations, key=lambda d: _pose_distance(here, d["start"]))
        else:
            best = self.demonstrations[0]
        self.actions = best["actions"]
        self.step = 0

    def __call__(self, observation):
        if self.step < len(self.actions):
            action = self.actions[self.step]
        else:
            action = np.zeros_like(self.actions[0])
        self.step += 1
        return np.asarray(action, np.float32)


def _pose_distance(a, b) -> float:
    b = np.asarray(b, np.float64)
    yaw = math.remainder(float(a[2] - b[2]), 2 * math.pi) if len(a) > 2 and len(b) > 2 else 0.0
    return float(np.hypot(a[0] - b[0], a[1] - b[1]) + abs(yaw))


class RawNearestPolicy:
    """1-NN on the raw preprocessed inputs (no eigenspace): the action of the stored
    sample nearest in Euclidean distance, brute force."""

    def __init__(self, inputs: np.ndarray, outputs: np.ndarray, features: Callable):
        self.inputs = np.asarray(inputs, np.float32)
        self.norms = np.einsum("ij,ij->i", self.inputs, self.inputs)
        self.outputs = np.asarray(outputs, np.float32)
        self.features = features

    def __call__(self, observation):
        x = np.asarray(self.features(observation), np.float32)
        distances = self.norms - 2.0 * (self.inputs @ x)
        return self.outputs[int(np.argmin(distances))]


def demonstrations_of(memory) -> List[dict]:
    """Each recording's actions and start pose (if it has a pose channel), for replay."""
    out = []
    for r in memory.recordings:
        names = [c.name for c in r.schema.channels]
        action = "action" if "action" in names else "command"
        start = r.numeric("pose")[0] if "pose" in names and len(r) else None
        out.append({"label": r.label, "actions": r.numeric(action).reshape(len(r), -1), "start": start})
    return out


def return_text(summary: dict) -> str:
    """The mean return with its 95% t-interval, for tables and messages."""
    if summary.get("return_mean") is None:
        return "—"
    interval = summary.get("return_ci95")
    ci = f" ({interval[0]:.1f} to {interval[1]:.1f})" if interval else ""
    return f"{summary['return_mean']:.1f}{ci}"


def success_text(summary: dict) -> str:
    """successes/episodes (rate), or "not reported"."""
    if summary.get("success_rate") is None:
        return "not reported"
    return f"{summary['successes']}/{summary['episodes']} ({100 * summary['success_rate']:.0f}%)"


class BaselineError(ValueError):
    """A baseline that cannot run: unknown, or without what it needs."""


def evaluate_model(model, env, seeds: Sequence[int], *, baselines: Sequence[str] = (), memory=None,
                   expert: Optional[Callable] = None, expert_name: Optional[str] = None,
                   policy_options: Optional[dict] = None, progress: bool = True) -> dict:
    """Runs a model (an mlr.Model, or its file) and baselines in `env`, an episode per seed.

    baselines: "expert" (``expert``, a callable, or the forklift's scripted expert;
    other environments without one get a note instead), "replay" (open-loop replay of
    the demonstration starting nearest, needs ``memory``) and "raw-nn" (1-NN on the raw
    inputs, needs ``memory``). policy_options go to MLRPolicy (a Discrete action space
    votes). The model's episodes keep its actions beside the expert's at the same states
    (``expert`` or the forklift's own; see run_episodes' label). Returns the results (one per policy, ``run_episodes``'s), the notes, one
    warning for an environment that ignores the seed however many runs saw it, the
    demonstrations' (x, y) paths for the report and the setup.
    """
    from gymnasium import spaces

    from mlr.model import Model
    from mlr.policy import MLRPolicy

    loaded = model if isinstance(model, Model) else Model.load(model)
    e, pre = loaded.eigenspace, loaded.preprocess
    seeds = [int(s) for s in seeds]
    options = {"discrete": isinstance(env.action_space, spaces.Discrete), **(policy_options or {})}
    from mlr.experts import expert_caller

    known, known_label = expert, f"expert ({expert_name or getattr(expert, '__name__', 'given')})"
    if known is None and type(env.unwrapped).__name__ == "ForkliftEnv":  # the forklift's own
        from mlr.envs import ForkliftExpert

        known, known_label = ForkliftExpert(), "expert (scripted, true state)"
    mlr_run = run_episodes(env, lambda env: MLRPolicy(loaded, **options), seeds, name="mlr",
                           progress=progress, label=None if known is None else expert_caller(known))
    results = [dict(mlr_run, name="mlr (eigenspace recognition)", recognizes=True)]
    notes = []
    for b in baselines:
        if b == "expert":
            if known is not None:
                baseline, label = known, known_label
            else:
                from mlr.experts import SUGGESTED

                notes.append(f"no expert baseline: {env_name(env)} has no built-in expert: give --expert "
                             f"module:function (for example "
                             f"{SUGGESTED.get(env_name(env), 'mlr.experts:cartpole for CartPole-v1')})")
                continue
            results.append(dict(run_episodes(env, expert_policy(baseline), seeds, name="expert", progress=progress),
                                name=label))
        elif b in ("replay", "raw-nn"):
            if memory is None:
                raise BaselineError(f"the {b} baseline needs the demonstrations")
            if b == "replay":
                demos = demonstrations_of(memory)
                results.append(dict(run_episodes(env, lambda env: ReplayPolicy(demos), seeds, name="replay",
                                                 progress=progress), name="open-loop replay of a demonstration"))
            else:
                X = np.asarray(memory.inputs(pre))
                Y = memory.outputs(loaded.card.get("outputs") or ["action"])
                results.append(dict(run_episodes(env, lambda env: RawNearestPolicy(X, Y, loaded.features), seeds, name="raw 1-NN", progress=progress),
                                    name=f"1-NN on raw {'pixels' if pre.kind == 'image' else 'inputs'} "
                                         f"({pre.n_features} values, no PCA)"))
        else:
            raise BaselineError(f"unknown baseline {b!r}: expected expert, replay or raw-nn")
    demos = None
    if memory is not None:
        demos = [r.numeric("pose")[:, :2] for r in memory.recordings if "pose" in [c.name for c in r.schema.channels]]
    found = list(dict.fromkeys(w for r in results for w in r.get("warnings", [])))[:1]
    setup = {"model": str(model) if not isinstance(model, Model) else repr(model), "components": e.n_components, "features": e.n_features,
             "memory": str(memory.root) if memory is not None else None,
             "samples": len(memory) if memory is not None else None,
             "env": env_name(env), "seeds": f"{seeds[0]}..{seeds[-1]}", "episodes": len(seeds)}
    if found:
        setup["warning"] = found[0]
    return {"env": env, "results": results, "demonstrations": demos, "seeds": seeds, "setup": setup,
            "warnings": found, "notes": notes}


def table(results: List[dict]) -> str:
    """The evaluation table, Markdown: success where the environment reports it, and the
    return (mean, 95% t-interval) beside it always."""
    lines = [("| policy | success | 95% CI | return, mean (95% CI) | collisions | mean distance from route (m) "
              "| mean episode time (s) | policy time a step, p50 (ms) | novelty gate | faster than real time |"),
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        s = r["summary"]
        ci = "—" if s["success_ci95"] is None else f"{100 * s['success_ci95'][0]:.0f}–{100 * s['success_ci95'][1]:.0f}%"
        collisions = "—" if s["collisions"] is None else str(s["collisions"])
        distance = "—" if s["mean_route_distance"] is None else f"{s['mean_route_distance']:.2f}"
        latency = f"{s['latency_ms_p50']:.3f}"
        gate = f"{100 * s['gate_fire_rate']:.1f}% of steps" if r.get("recognizes") else "—"
        lines.append(f"| {r['name']} | {success_text(s)} | {ci} | {return_text(s)} | {collisions} | {distance} | "
                     f"{s['mean_time']:.1f} | {latency} | {gate} | {s['realtime_factor']:.0f}x |")
    return "\n".join(lines)

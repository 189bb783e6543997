"""Closed-loop evaluation: run policies on held-out seeds and measure them (success with
a 95% confidence interval, collisions, distance from the route, episode time,
recognition latency, novelty gate), beside the baselines that show what the eigenspace
buys: the expert, open-loop replay of a demonstration, and 1-NN on raw pixels."""

from __future__ import annotations

import math
import time
from typing import Callable, List, Optional, Sequence

import numpy as np

from mlr._progress import ProgressBar


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple:
    """The 95% Wilson score interval of a success rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def run_episodes(env, make_policy: Callable, seeds: Sequence[int], *, name: str = "policy",
                 progress: bool = True, max_steps: Optional[int] = None) -> dict:
    """Runs one policy for an episode per seed. make_policy(env) gives a callable
    observation -> action, made once; it may have ``reset(observation)`` (called at each
    episode's start), ``gated`` (whether its last action came from the novelty gate) and
    ``last`` (its last Recognition). Returns the per-episode results and a summary."""
    policy = make_policy(env)
    episodes = []
    bar = ProgressBar(f"evaluating {name}") if progress else None
    try:
        for k, seed in enumerate(seeds):
            observation, info = env.reset(seed=int(seed))
            wall = time.perf_counter()
            if hasattr(policy, "reset"):
                policy.reset(observation)
            steps, gated, distances, latencies, trajectory, matched = 0, 0, [], [], [], []
            total = 0.0
            while True:
                start = time.perf_counter()
                action = policy(observation)
                latencies.append(time.perf_counter() - start)
                gated += int(bool(getattr(policy, "gated", False)))
                last = getattr(policy, "last", None)
                if last is not None and getattr(last, "consensus", None) is not None:
                    matched.append(int(last.consensus[0]) if isinstance(last.consensus, tuple) else int(last.consensus))
                if isinstance(observation, dict) and "pose" in observation:
                    trajectory.append([float(v) for v in np.asarray(observation["pose"])[:2]])
                observation, reward, terminated, truncated, info = env.step(action)
                total += float(reward)
                steps += 1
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
                "success": bool(info.get("is_success", False)),
                "collision": bool(info.get("collision", False)),
                "steps": steps,
                "time": float(info.get("time", steps / rate if rate else steps)),
                "return": total,
                "wall_s": wall,
                "progress": float(info.get("progress", float("nan"))),
                "mean_route_distance": float(np.mean(distances)) if distances else float("nan"),
                "gate_fires": gated,
                "latency_ms_p50": 1e3 * float(np.median(latencies)),
                "latency_ms_p99": 1e3 * float(np.percentile(latencies, 99)),
                "trajectory": trajectory,
                "matched": matched,
            })
            if bar:
                bar.update((k + 1) / len(seeds))
    finally:
        if bar:
            bar.close()
    return {"name": name, "episodes": episodes, "summary": summarize(episodes)}


def summarize(episodes: List[dict]) -> dict:
    n = len(episodes)
    successes = sum(e["success"] for e in episodes)
    steps = sum(e["steps"] for e in episodes)
    low, high = wilson_interval(successes, n)
    finite = [e["mean_route_distance"] for e in episodes if not math.isnan(e["mean_route_distance"])]
    return {
        "episodes": n,
        "successes": successes,
        "success_rate": successes / n if n else 0.0,
        "success_ci95": [low, high],
        "collisions": sum(e["collision"] for e in episodes),
        "mean_route_distance": float(np.mean(finite)) if finite else None,
        "mean_time": float(np.mean([e["time"] for e in episodes])) if n else None,
        "gate_fire_rate": sum(e["gate_fires"] for e in episodes) / steps if steps else 0.0,
        "latency_ms_p50": float(np.median([e["latency_ms_p50"] for e in episodes])) if n else None,
        "latency_ms_p99": float(np.max([e["latency_ms_p99"] for e in episodes])) if n else None,
        # simulated seconds per wall-clock second, environment and policy together
        "realtime_factor": (sum(e["time"] for e in episodes) / max(1e-9, sum(e["wall_s"] for e in episodes)))
        if n else None,
    }


# ---- the baselines ----

def expert_policy(expert) -> Callable:
    """The scripted expert, which reads the environment's true state."""
    def make(env):
        return lambda observation: expert(env)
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


def table(results: List[dict]) -> str:
    """The evaluation table, Markdown."""
    lines = ["| policy | success | 95% CI | collisions | mean distance from route (m) | mean episode time (s) "
             "| policy time a step, p50 (ms) | novelty gate | faster than real time |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        s = r["summary"]
        low, high = s["success_ci95"]
        distance = "—" if s["mean_route_distance"] is None else f"{s['mean_route_distance']:.2f}"
        latency = f"{s['latency_ms_p50']:.3f}"
        gate = f"{100 * s['gate_fire_rate']:.1f}% of steps" if r.get("recognizes") else "—"
        lines.append(f"| {r['name']} | {s['successes']}/{s['episodes']} ({100 * s['success_rate']:.0f}%) | "
                     f"{100 * low:.0f}–{100 * high:.0f}% | {s['collisions']} | {distance} | {s['mean_time']:.1f} | "
                     f"{latency} | {gate} | {s['realtime_factor']:.0f}x |")
    return "\n".join(lines)

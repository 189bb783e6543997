#!/usr/bin/env python3
"""The paper's configuration, reproduced: two free drives of 10 minutes recorded at 1 Hz
with the paper's 900 x 700 camera (600 samples each), learned in gray at full
resolution with n = 5 (the paper's rule, a retained-variance threshold and a maximum
number of components, whichever comes first), then driven by recognition; and the
same at lower resolutions and other n.

The drives are the forklift's tour task (laps of the hall, docs/simulation.md) by the
scripted expert with its demonstration noise, on the first --drives seeds whose tour
goes the route's way round (up the left aisle first), so that the route is part of
every lap. Each model drives --episodes held-out seeds (1000..) of the route task and
as many 120 s tours (the first seeds from 1000 whose tour goes the same way round),
with the camera at 900 x 700 and control at 10 Hz. Reported: success
(95% Wilson interval), collisions, the mean distance from the route, the novelty
gate's stops and the time a step takes (recognition, at 900 x 700 input).

    python bench/paper_bench.py                # 2 drives of 600 s, 20 seeds: about 30 minutes on 2 cores
    python bench/paper_bench.py --quick        # 2 drives of 60 s, 2 seeds, two configurations

Prints a markdown table to stdout, progress to stderr, and writes every episode to --json
(default bench/results/paper.json).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (Session, bench_main, bench_parser, forklift_demonstrations, log, machine_info, positive_int, rate,
                     set_log_name)

# (label, resize or None for the full 700 x 900, n_components as the maximum)
CONFIGS = [("paper: 900 x 700, n = 5", None, 5), ("900 x 700, n = 20", None, 20),
           ("90 x 70, n = 5", (70, 90), 5), ("90 x 70, n = 20", (70, 90), 20),
           ("40 x 30, n = 5", (30, 40), 5), ("40 x 30, n = 20", (30, 40), 20)]
THRESHOLD = 0.95  # the retained-variance threshold beside the maximum


def route_way_seeds(count: int, first: int = 0) -> list:
    """The first seeds from `first` on whose tour goes up the left aisle first."""
    import gymnasium

    import mlr.envs  # noqa: F401

    env = gymnasium.make("mlr/Forklift-v0", task="tour", camera=False)
    out, seed = [], first
    while len(out) < count:
        env.reset(seed=seed)
        if abs(env.unwrapped.sim.route[1][0] - 3.0) <= 0.6:
            out.append(seed)
        seed += 1
    return out


def drive(model, task: str, seeds: list, time_limit: float) -> list:
    import gymnasium
    import numpy as np

    env = gymnasium.make("mlr/Forklift-v0", task=task, preset="paper", time_limit=time_limit)
    policy = model.policy()
    out = []
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        policy.reset(observation)
        steps, gated, distances, seconds = 0, 0, [], 0.0
        while True:
            start = time.perf_counter()
            action = policy(observation)
            seconds += time.perf_counter() - start
            gated += policy.gated
            observation, _, terminated, truncated, info = env.step(action)
            steps += 1
            distances.append(float(info["route_distance"]))
            if terminated or truncated:
                break
        out.append({"seed": seed, "success": bool(info["is_success"]), "collision": bool(info["collision"]),
                    "steps": steps, "progress": float(info["progress"]), "gated_steps": gated,
                    "mean_route_distance": float(np.mean(distances)), "policy_ms": 1e3 * seconds / steps})
    env.close()
    return out


def table(rows: list) -> str:
    lines = ["| model | components kept (retained variance) | task | success (95% CI) | collisions | "
             "mean distance from route (m) | steps stopped by the gate | policy time a step (ms) |",
             "|---|---|---|---|---:|---:|---:|---:|"]
    for row in rows:
        for task, eps in row["runs"].items():
            n, k = len(eps), sum(e["success"] for e in eps)
            steps = sum(e["steps"] for e in eps)
            distance = sum(e["mean_route_distance"] * e["steps"] for e in eps) / steps
            ms = sum(e["policy_ms"] * e["steps"] for e in eps) / steps
            lines.append(f"| {row['label']} | {row['components']} ({100 * row['retained']:.1f}%) | {task} | "
                         f"{rate(k, n)} | {sum(e['collision'] for e in eps)} | "
                         f"{distance:.2f} | {sum(e['gated_steps'] for e in eps)} | {ms:.2f} |")
    return "\n".join(lines)


def run(args) -> int:
    import mlr
    import mlr.envs

    set_log_name("paper")
    session = Session()
    duration, episodes = (60.0, 2) if args.quick else (args.duration, args.episodes)
    configs = CONFIGS[:1] + CONFIGS[4:5] if args.quick else CONFIGS
    drive_seeds = route_way_seeds(args.drives)
    seeds = list(range(1000, 1000 + episodes))
    tour_seeds = route_way_seeds(episodes, 1000)  # held-out tours that go the drives' way round
    rows = []
    with tempfile.TemporaryDirectory(prefix="mlr-paper-") as work:
        root = Path(work) / "memory"
        log(f"recording {args.drives} tours of {duration:g} s at 1 Hz, 900 x 700 (seeds {drive_seeds})")
        summaries = forklift_demonstrations(root, args.drives, seeds=drive_seeds, rate_hz=1.0, task="tour",
                                            preset="paper", time_limit=duration)
        samples = sum(s["samples"] for s in summaries if s["kept"])
        for label, resize, n in configs:
            started = time.perf_counter()
            model = mlr.Model.learn(root, resize=resize, max_pixels=None, retained_variance=THRESHOLD,
                                    max_components=n)
            learned = time.perf_counter() - started
            row = {"label": label, "resize": resize, "max_components": n, "learn_s": learned,
                   "components": model.eigenspace.n_components,
                   "retained": float(model.eigenspace.explained_variance_ratio.sum()), "runs": {}}
            for task, limit, held_out in (("route", 120.0, seeds), ("tour", 120.0, tour_seeds)):
                row["runs"][task] = drive(model, task, held_out, limit)
                eps = row["runs"][task]
                log(f"{label:26s} {task:5s} success {sum(e['success'] for e in eps)}/{len(eps)}, "
                    f"collisions {sum(e['collision'] for e in eps)} (learned in {learned:.1f} s)")
            rows.append(row)
    text = table(rows)
    print(f"{len(summaries)} drives of {duration:g} s at 1 Hz (seeds {drive_seeds}, {samples} samples); "
          f"held-out seeds {seeds[0]}..{seeds[-1]} (route) and {tour_seeds} (120 s tours the same way round); "
          "900 x 700 camera, 10 Hz control\n")
    print(text)
    session.write_report(args.json, {"benchmark": "paper", "machine": machine_info(mlr.cpu_info()),
                                     "drives": summaries, "drive_seeds": drive_seeds, "samples": samples,
                                     "seeds": seeds, "tour_seeds": tour_seeds, "threshold": THRESHOLD, "rows": rows, "table": text})
    return 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "paper.json", "2 drives of 60 s, 2 held-out seeds, two configurations",
                          repeats_default=None, repeats_help="(not used: nothing is timed but the policy)")
    parser.add_argument("--drives", type=positive_int, default=2, help="recorded tours (default 2, as the paper)")
    parser.add_argument("--duration", type=float, default=600.0, help="seconds each drive lasts (default 600)")
    parser.add_argument("--episodes", type=positive_int, default=20, help="held-out seeds per task (default 20)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

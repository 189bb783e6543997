#!/usr/bin/env python3
"""Fusion, the paper's main future work: the route and the pallet task driven by models
of the camera alone, the infra-red rangers alone, the pose alone, camera + IR, and
camera + IR + pose, each input standardised (Model.learn's fusion: every input scaled to
a total variance of 1, then weighted), with the weights chosen by a search.

For each task it records --demos expert demonstrations (seeds 0.., failed ones set aside
as `mlr collect` does). The weights of the fused models are searched on validation
seeds (500..; --validation of them): the camera's weight is 1 and the others' are each
drawn from WEIGHTS, every combination tried, the one with the most successes (ties: the
more progress, then the least mean distance from the route, then the smaller weights)
kept. Every model then
drives --episodes held-out seeds (1000..). The camera is gray 30 x 40; numeric inputs
alone keep every component; the others 20.

    python bench/fusion_bench.py                 # route 20 demos / 50 seeds, pallet 40 / 20: about 40 minutes
    python bench/fusion_bench.py --quick         # route only, 5 demonstrations, 3 seeds, 2 validation seeds

Prints a markdown table to stdout, progress to stderr, and writes every episode and the
search to --json (default bench/results/fusion.json).
"""

from __future__ import annotations

import itertools
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (Session, bench_main, bench_parser, comma_separated, forklift_demonstrations, log, machine_info,
                     positive_int, rate, set_log_name)

WEIGHTS = (0.25, 0.5, 1.0, 2.0)
MODELS = ("camera", "ir", "pose", "camera + ir", "camera + ir + pose")


def inputs_of(name: str, weights: dict):
    import mlr

    camera = mlr.View("camera", None if name == "camera" else 1.0, color="gray", resize=(30, 40))
    if name == "camera":
        return [camera]
    if name in ("ir", "pose"):
        return [(name, 1.0)]
    parts = [camera, ("ir", weights["ir"])]
    if name.endswith("pose"):
        parts.append(("pose", weights["pose"]))
    return parts


def learn(root: Path, name: str, weights: dict):
    import mlr

    inputs = inputs_of(name, weights)
    numeric = name in ("ir", "pose")
    return mlr.Model.learn(root, inputs=inputs, **({} if numeric else {"n_components": 20}))


def drive(model, task: str, seeds: list) -> list:
    """The model's episodes on the seeds (mlr.evaluate's closed loop)."""
    import gymnasium

    from mlr.evaluate import run_episodes

    env = gymnasium.make("mlr/Forklift-v0", task=task)
    episodes = run_episodes(env, lambda env: model.policy(), seeds, progress=False)["episodes"]
    env.close()
    for e in episodes:  # the paths are not reported
        del e["trajectory"], e["matched"]
    return episodes


def score(episodes: list) -> tuple:
    import numpy as np

    return (sum(e["success"] for e in episodes), float(np.mean([e["progress"] for e in episodes])),
            -float(np.mean([e["mean_route_distance"] for e in episodes])))


def search(root: Path, task: str, name: str, seeds: list) -> tuple:
    """The weights of a fused model with the best validation score, and every one tried."""
    keys = ["ir"] + (["pose"] if name.endswith("pose") else [])
    tried = []
    for combination in itertools.product(WEIGHTS, repeat=len(keys)):
        weights = dict(zip(keys, combination))
        eps = drive(learn(root, name, weights), task, seeds)
        tried.append({"weights": weights, "score": score(eps)})
    # best score; ties: the smaller weights (the order of itertools.product)
    best = max(tried, key=lambda t: t["score"])
    return best["weights"], tried


def table(results: dict) -> str:
    lines = ["| task | inputs (weights) | components | success (95% CI) | collisions | mean progress | "
             "mean distance from route (m) |", "|---|---|---:|---|---:|---:|---:|"]
    for task, rows in results.items():
        for row in rows:
            eps = row["episodes"]
            n, k = len(eps), sum(e["success"] for e in eps)
            weights = ", ".join(f"{c} {w:g}" for c, w in row["weights"].items())
            label = row["model"] + (f" ({weights})" if weights else "")
            lines.append(f"| {task} | {label} | {row['components']} | {rate(k, n)} | "
                         f"{sum(e['collision'] for e in eps)} | {sum(e['progress'] for e in eps) / n:.2f} | "
                         f"{sum(e['mean_route_distance'] for e in eps) / n:.2f} |")
    return "\n".join(lines)


def run(args) -> int:
    import mlr
    import mlr.envs

    set_log_name("fusion")
    session = Session()
    if args.quick:
        plan = [("route", 5, 3, 2)]
    else:
        plan = [(task, *sizes) for task, sizes in
                (("route", (args.demos, args.episodes, args.validation)),
                 ("pallet", (args.pallet_demos, args.pallet_episodes, args.validation))) if task in args.tasks]
    results, searches = {}, {}
    with tempfile.TemporaryDirectory(prefix="mlr-fusion-") as work:
        for task, demos, episodes, validation in plan:
            root = Path(work) / task
            log(f"collecting {demos} demonstrations of the {task} task")
            forklift_demonstrations(root, demos, task=task)
            seeds = list(range(1000, 1000 + episodes))
            val = list(range(500, 500 + validation))
            results[task], searches[task] = [], {}
            for name in MODELS:
                weights: dict = {}
                if "+" in name:
                    weights, tried = search(root, task, name, val)
                    searches[task][name] = tried
                    log(f"{task} {name}: weights {weights} on validation seeds {val[0]}..{val[-1]}")
                model = learn(root, name, weights)
                eps = drive(model, task, seeds)
                results[task].append({"model": name, "weights": weights, "components": model.eigenspace.n_components,
                                      "episodes": eps})
                log(f"{task:6s} {name:20s} success {sum(e['success'] for e in eps)}/{len(eps)}")
    text = table(results)
    print(text)
    session.write_report(args.json, {"benchmark": "fusion", "machine": machine_info(mlr.cpu_info()),
                                     "plan": plan, "weights_tried": WEIGHTS, "results": results,
                                     "searches": searches, "table": text})
    return 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "fusion.json", "route only: 5 demonstrations, 3 seeds, 2 validation seeds",
                          repeats_default=None, repeats_help="(not used: nothing is timed)")
    parser.add_argument("--demos", type=positive_int, default=20, help="route demonstrations (default 20)")
    parser.add_argument("--episodes", type=positive_int, default=50, help="route held-out seeds (default 50)")
    parser.add_argument("--pallet-demos", type=positive_int, default=40, help="pallet demonstrations (default 40)")
    parser.add_argument("--pallet-episodes", type=positive_int, default=20, help="pallet held-out seeds (default 20)")
    parser.add_argument("--validation", type=positive_int, default=10, help="validation seeds of the search (default 10)")
    parser.add_argument("--tasks", type=comma_separated(("route", "pallet")), default=["route", "pallet"],
                        help="the tasks driven (default route,pallet)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The paper's four metrics in closed loop: the route driven by recognition under each
metric alone (msd, smsd, mncs, smcs), the vote of the four and the seed author's
"agree" rule (msd and mncs must choose the same sample, else stop), on the same
held-out seeds, with how often the four metrics agree over a run.

It records --demos expert demonstrations of the route (seeds 0.., failed ones set aside
as `mlr collect` does), learns the README's model from them (gray 30 x 40, 20
components, the novelty gate at 3) and drives --episodes held-out seeds (1000..) under
each rule. Reported per rule: success (95% Wilson interval), collisions, the mean
distance from the route, the steps on which the rule chose no sample (the "agree"
rule's stops) and, over every step, how often all four metrics chose the same stored
sample, and the mean number that chose the rule's.

    python bench/metrics_bench.py              # 20 demonstrations, 50 seeds: about 5 minutes on 2 cores
    python bench/metrics_bench.py --quick      # 5 demonstrations, 3 seeds

Prints a markdown table to stdout, progress to stderr, and writes every episode to --json
(default bench/results/metrics.json). Nothing here is timed.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (Session, bench_main, bench_parser, forklift_demonstrations, log, machine_info, positive_int, rate,
                     set_log_name)

RULES = ("msd", "smsd", "mncs", "smcs", "vote", "agree")


def drive(model, rule: str, seeds: list) -> list:
    import gymnasium
    import numpy as np

    env = gymnasium.make("mlr/Forklift-v0")
    policy = model.policy(rule=rule)
    out = []
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        policy.reset(observation)
        steps, all_four, chose, unmatched, distances = 0, 0, 0, 0, []
        while True:
            action = policy(observation)
            r = policy.last
            chosen = [index for index, _ in (r.msd, r.smsd, r.mncs, r.smcs)]
            all_four += len(set(chosen)) == 1
            chose += r.agreement
            unmatched += not r.matched
            observation, _, terminated, truncated, info = env.step(action)
            steps += 1
            distances.append(float(info["route_distance"]))
            if terminated or truncated:
                break
        out.append({"seed": seed, "success": bool(info["is_success"]), "collision": bool(info["collision"]),
                    "steps": steps, "progress": float(info["progress"]),
                    "mean_route_distance": float(np.mean(distances)), "all_four_agree": all_four / steps,
                    "mean_agreement": chose / steps, "unmatched_steps": unmatched})
    env.close()
    return out


def table(results: dict) -> str:
    lines = ["| rule | success (95% CI) | collisions | mean distance from route (m) | steps with no match | "
             "steps on which all four metrics agree | metrics that chose the rule's sample, mean |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for rule, eps in results.items():
        n, k = len(eps), sum(e["success"] for e in eps)
        steps = sum(e["steps"] for e in eps)
        agree = sum(e["all_four_agree"] * e["steps"] for e in eps) / steps
        chose = sum(e["mean_agreement"] * e["steps"] for e in eps) / steps
        distance = sum(e["mean_route_distance"] * e["steps"] for e in eps) / steps
        lines.append(f"| {rule} | {rate(k, n)} | {sum(e['collision'] for e in eps)} | "
                     f"{distance:.2f} | {sum(e['unmatched_steps'] for e in eps)} | {100 * agree:.1f}% | {chose:.2f} |")
    return "\n".join(lines)


def run(args) -> int:
    import mlr
    import mlr.envs

    set_log_name("metrics")
    session = Session()
    demos, episodes = (5, 3) if args.quick else (args.demos, args.episodes)
    seeds = list(range(1000, 1000 + episodes))
    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="mlr-metrics-") as work:
        root = Path(work) / "memory"
        log(f"collecting {demos} demonstrations of the route")
        summaries = forklift_demonstrations(root, demos)
        model = mlr.Model.learn(root, resize=(30, 40), n_components=20)
        for rule in RULES:
            results[rule] = drive(model, rule, seeds)
            eps = results[rule]
            log(f"{rule:6s} success {sum(e['success'] for e in eps)}/{len(eps)}, "
                f"collisions {sum(e['collision'] for e in eps)}")
    kept = sum(s["kept"] for s in summaries)
    text = table(results)
    print(f"{kept} demonstrations kept of {demos} (seeds 0..{demos - 1}); held-out seeds {seeds[0]}..{seeds[-1]}; "
          "gray 30 x 40, 20 components, novelty gate 3\n")
    print(text)
    session.write_report(args.json, {"benchmark": "metrics", "machine": machine_info(mlr.cpu_info()),
                                     "demonstrations": demos, "kept": kept, "seeds": seeds, "results": results,
                                     "table": text})
    return 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "metrics.json", "5 demonstrations, 3 held-out seeds per rule",
                          repeats_default=None, repeats_help="(not used: nothing is timed)")
    parser.add_argument("--demos", type=positive_int, default=20, help="expert demonstrations (default 20)")
    parser.add_argument("--episodes", type=positive_int, default=50, help="held-out seeds per rule (default 50)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

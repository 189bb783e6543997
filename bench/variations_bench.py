#!/usr/bin/env python3
"""What recognition does when the hall changes: the route driven in each scene variation
of mlr/Forklift-v0 (docs/simulation.md), by models of three designs, with the gate as a
safety stop.

It records --demos expert demonstrations of the route in the unchanged hall (seeds 0..,
failed ones set aside as `mlr collect` does) and learns three models from them:

  gray            the README's: gray 30 x 40, 20 components, the novelty gate (reconstruction
                  residual / the stored 99th percentile, threshold 3)
  gray-normalized the same, each image standardised (Model.learn(normalize=True))
  watch           colour 30 x 40 standardised per channel, 20 components, the novelty gate,
                  and the watch over the infra-red rangers (watch="ir": 10 references, 2 steps
                  in a row; --watch-threshold, --watch-steps)
  watch-near      the same watch with a clearance (--watch-clearance, default 1.5 m): in
                  alarm, the forklift stops only once the ranger furthest off reads below
                  it, near the obstacle rather than where it is first seen

Each drives --episodes held-out seeds (1000..) in every variation. An episode ends at
the first gate fire: the forklift stops and asks for help (as `mlr teach` does), which
counts as stopped, not as a success. Reported per variation and design: success,
collisions, stops by the gate, and with an obstacle on the route the runs that end
stopped without a collision, those whose stop came within 1 m of it, and the gap
from the tines' tips to the obstacle at the stop. 95% Wilson intervals on every rate.

    python bench/variations_bench.py                # 20 demonstrations, 50 seeds each: about 40 minutes on 2 cores
    python bench/variations_bench.py --quick        # 5 demonstrations, 3 seeds each: about 1 minute

Prints a markdown table to stdout, progress to stderr, and writes every episode to --json
(default bench/results/variations.json). Nothing here is timed: the environment and
the policies are deterministic for given seeds.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (Session, bench_main, bench_parser, comma_separated, forklift_demonstrations, log, machine_info,
                     positive_int, rate, set_log_name)

DESIGNS = ("gray", "gray-normalized", "watch", "watch-near")


def learn(design: str, root: Path, watch_threshold: float, watch_steps: int, watch_clearance: float):
    import mlr

    if design == "gray":
        return mlr.Model.learn(root, resize=(30, 40), n_components=20)
    if design == "gray-normalized":
        return mlr.Model.learn(root, resize=(30, 40), n_components=20, normalize=True)
    return mlr.Model.learn(root, inputs=[mlr.View("camera", color="none", resize=(30, 40))], normalize=True,
                           n_components=20, watch="ir", watch_threshold=watch_threshold, watch_steps=watch_steps,
                           watch_clearance=watch_clearance if design == "watch-near" else float("inf"))


def drive(model, variation: str, seeds: list) -> list:
    """Episodes of the model's policy, each ending at the first gate fire."""
    import gymnasium
    import numpy as np

    env = gymnasium.make("mlr/Forklift-v0", variation=variation)
    policy = model.policy()
    out = []
    for seed in seeds:
        observation, info = env.reset(seed=seed)
        policy.reset(observation)
        steps, stop = 0, None
        while True:
            action = policy(observation)
            if policy.gated:
                why = "watch" if policy.discrepancy is not None else "novelty"
                stop = {"step": steps, "why": why, "gap": info.get("obstacle_gap"),
                        "novelty": float(policy.last.novelty) if np.isfinite(policy.last.novelty) else None,
                        "discrepancy": None if policy.discrepancy is None else list(policy.discrepancy)}
                break
            observation, _, terminated, truncated, info = env.step(action)
            steps += 1
            if terminated or truncated:
                break
        out.append({"seed": seed, "success": bool(info["is_success"]) and stop is None,
                    "collision": bool(info["collision"]), "stopped": stop, "steps": steps,
                    "progress": float(info["progress"]), "closest_gap": info.get("obstacle_gap")})
    env.close()
    return out


def table(results: dict, designs: list, variations: list) -> str:
    lines = ["| variation | model | success (95% CI) | collisions | stopped by the gate | stopped before the obstacle, no collision (95% CI) | of them within 1 m (95% CI) | gap at the stop, median (min-max) m |",
             "|---|---|---|---:|---:|---|---|---|"]
    for variation in variations:
        for design in designs:
            eps = results[design][variation]
            n = len(eps)
            stops = [e for e in eps if e["stopped"]]
            safe = [e for e in stops if not e["collision"] and e["stopped"]["gap"] is not None]
            obstacle = variation in ("box", "person")
            gaps = sorted(e["stopped"]["gap"] for e in safe)
            gap = (f"{gaps[len(gaps) // 2]:.2f} ({gaps[0]:.2f}-{gaps[-1]:.2f})" if gaps else "—") if obstacle else "—"
            lines.append(f"| {variation} | {design} | {rate(sum(e['success'] for e in eps), n)} | "
                         f"{sum(e['collision'] for e in eps)} | {len(stops)} | "
                         f"{rate(len(safe), n) if obstacle else '—'} | "
                         f"{rate(sum(g <= 1.0 for g in gaps), n) if obstacle else '—'} | {gap} |")
    return "\n".join(lines)


def run(args) -> int:
    import mlr
    import mlr.envs
    from mlr.envs.forklift import VARIATIONS

    set_log_name("variations")
    session = Session()
    demos, episodes = (5, 3) if args.quick else (args.demos, args.episodes)
    variations = args.variations or list(VARIATIONS)
    seeds = list(range(1000, 1000 + episodes))
    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="mlr-variations-") as work:
        root = Path(work) / "memory"
        log(f"collecting {demos} demonstrations of the route")
        summaries = forklift_demonstrations(root, demos)
        kept = sum(s["kept"] for s in summaries)
        for design in args.designs:
            model = learn(design, root, args.watch_threshold, args.watch_steps, args.watch_clearance)
            results[design] = {}
            for variation in variations:
                results[design][variation] = drive(model, variation, seeds)
                eps = results[design][variation]
                log(f"{design:16s} {variation:14s} success {sum(e['success'] for e in eps)}/{len(eps)}, "
                    f"collisions {sum(e['collision'] for e in eps)}, stopped {sum(bool(e['stopped']) for e in eps)}")
    text = table(results, args.designs, variations)
    print(f"{kept} demonstrations kept of {demos} (seeds 0..{demos - 1}); held-out seeds {seeds[0]}..{seeds[-1]}; "
          f"watch: {args.watch_threshold:g} references, {args.watch_steps} steps; watch-near: clearance "
          f"{args.watch_clearance:g} m\n")
    print(text)
    session.write_report(args.json, {"benchmark": "variations", "machine": machine_info(mlr.cpu_info()),
                                     "demonstrations": demos, "kept": kept, "seeds": seeds,
                                     "watch_threshold": args.watch_threshold, "watch_steps": args.watch_steps,
                                     "watch_clearance": args.watch_clearance,
                                     "designs": args.designs, "variations": variations, "results": results,
                                     "table": text})
    return 0


def main(argv=None) -> int:
    from mlr.watch import DEFAULT_STEPS as WATCH_STEPS
    from mlr.watch import DEFAULT_THRESHOLD as WATCH_THRESHOLD

    parser = bench_parser(__doc__, "variations.json", "5 demonstrations, 3 held-out seeds per variation",
                          repeats_default=None, repeats_help="(not used: nothing is timed)")
    parser.add_argument("--demos", type=positive_int, default=20, help="expert demonstrations (default 20)")
    parser.add_argument("--episodes", type=positive_int, default=50, help="held-out seeds per variation (default 50)")
    parser.add_argument("--designs", type=comma_separated(DESIGNS), default=list(DESIGNS),
                        help=f"models to drive, of {', '.join(DESIGNS)} (default all)")
    parser.add_argument("--variations", type=lambda text: [v for v in text.split(",") if v], default=None,
                        help="variations to drive in (default all)")
    parser.add_argument("--watch-threshold", type=float, default=WATCH_THRESHOLD,
                        help=f"the watch design's alarm, in references (default {WATCH_THRESHOLD:g})")
    parser.add_argument("--watch-steps", type=positive_int, default=WATCH_STEPS,
                        help=f"the watch design's steps in a row (default {WATCH_STEPS})")
    parser.add_argument("--watch-clearance", type=float, default=1.5,
                        help="the watch-near design's clearance, in metres (default 1.5)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

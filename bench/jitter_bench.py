#!/usr/bin/env python3
"""Is the policy call's latency tail mlr's work or the machine's jitter? The soak's model
(gray 30 x 40, 20 components, learned from --demos demonstrations) drives --episodes
episodes of the route; every observation it saw is then replayed --repeats times in a
tight loop, nothing else running between calls.

If some observations cost more (a slower path in the search), each observation's own
median over its repeats has a wide p99/p50 too; if the tail is jitter, the medians are
narrow and only the whole set of calls is wide. The same is timed for a control, a fixed
400 x 400 matrix-vector product of about a call's length.

    python bench/jitter_bench.py               # 10 demonstrations, 6 episodes, 7 repeats
    python bench/jitter_bench.py --quick       # 3 demonstrations, 1 episode, 3 repeats

Prints a markdown table to stdout, progress to stderr, and writes the figures to --json
(default bench/results/jitter.json).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import Session, bench_main, bench_parser, forklift_demonstrations, log, machine_info, positive_int, set_log_name

set_log_name("jitter_bench")


def ratio_row(name: str, seconds) -> tuple:
    import numpy as np

    p50, p99 = np.percentile(seconds, 50), np.percentile(seconds, 99)
    return name, p50 * 1e3, p99 * 1e3, p99 / p50


def run(args) -> int:
    import gymnasium
    import numpy as np

    import mlr
    import mlr.envs  # noqa: F401

    session = Session()
    demos_n, episodes, repeats = (3, 1, 3) if args.quick else (args.demos, args.episodes, args.repeats or 7)
    with tempfile.TemporaryDirectory(prefix="mlr-jitter-") as work:
        root = Path(work) / "demos"
        log(f"collecting {demos_n} demonstrations")
        forklift_demonstrations(root, demos_n)
        model = mlr.Model.learn(root, resize=(30, 40), n_components=20, progress=False)
    policy = model.policy()
    env = gymnasium.make("mlr/Forklift-v0")
    observations = []
    for seed in range(10000, 10000 + episodes):
        observation, _ = env.reset(seed=seed)
        policy.reset(observation)
        while True:
            action = policy(observation)
            observations.append(observation)
            observation, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    env.close()
    log(f"replaying {len(observations)} observations {repeats} times")
    a = np.random.default_rng(0).standard_normal((400, 400))
    v = np.ones(400)
    calls = np.zeros((len(observations), repeats))
    controls = np.zeros((len(observations), repeats))
    for r in range(repeats):
        policy.reset(observations[0])
        for i, observation in enumerate(observations):
            t0 = time.perf_counter()
            policy(observation)
            t1 = time.perf_counter()
            a @ v
            controls[i, r] = time.perf_counter() - t1
            calls[i, r] = t1 - t0
    rows = [
        ratio_row("policy call, every call", calls.ravel()),
        ratio_row("policy call, each observation's median", np.median(calls, axis=1)),
        ratio_row("policy call, each observation's minimum", calls.min(axis=1)),
        ratio_row("control, every call", controls.ravel()),
        ratio_row("control, each position's median", np.median(controls, axis=1)),
    ]
    text = "| latency | p50 ms | p99 ms | p99/p50 |\n|---|---:|---:|---:|\n"
    text += "\n".join(f"| {name} | {p50:.3f} | {p99:.3f} | {ratio:.2f} |" for name, p50, p99, ratio in rows)
    print(f"{len(observations)} observations, {repeats} repeats each\n\n{text}")
    session.write_report(args.json, {"benchmark": "jitter", "machine": machine_info(mlr.cpu_info()),
                                     "observations": len(observations), "repeats": repeats,
                                     "rows": [dict(zip(("latency", "p50_ms", "p99_ms", "p99_over_p50"), r))
                                              for r in rows], "table": text})
    return 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "jitter.json", "3 demonstrations, 1 episode, 3 repeats",
                          repeats_default=None, repeats_help="replays of every observation (default 7)")
    parser.add_argument("--demos", type=positive_int, default=10, help="expert demonstrations (default 10)")
    parser.add_argument("--episodes", type=positive_int, default=6, help="episodes driven for observations (default 6)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

"""How fast the forklift environment steps: env steps per second (step + render) at 900 x
700 and 160 x 120, one environment and SyncVectorEnv(2), each configuration in a fresh
process, medians over repeats; the same without the camera as the baseline that shows
what rendering costs.

    python bench/sim_bench.py            # about a minute on 2 cores
    python bench/sim_bench.py --quick    # a few seconds
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (
    Session,
    bench_main,
    bench_parser,
    child_argv,
    fmt,
    log,
    machine_info,
    run_child,
    set_log_name,
)

set_log_name("sim_bench")

GOALS = {(700, 900): 150.0, (120, 160): 1000.0}  # steps/s for one environment


def child_steps(args: argparse.Namespace, params: str) -> dict:
    """--child steps:HEIGHT:WIDTH:ENVS:STEPS:CAMERA (CAMERA 1 or 0): the wall time of STEPS
    steps after 20 untimed ones."""
    import gymnasium as gym
    import numpy as np

    from mlr.envs import ForkliftEnv

    height, width, n_envs, steps, camera = (int(v) for v in params.split(":"))

    def make():
        return ForkliftEnv(width=width, height=height, camera=camera == 1)

    if n_envs == 1:
        env = make()
        env.reset(seed=0)
        action = np.array([0.6, 0.25, 0.2], np.float32)

        def step():
            _, _, term, trunc, info = env.step(action)
            if term or trunc:
                env.reset(seed=int(info["steps"]))
    else:
        env = gym.vector.SyncVectorEnv([make for _ in range(n_envs)])
        env.reset(seed=list(range(n_envs)))
        action = np.tile(np.array([[0.6, 0.25, 0.2]], np.float32), (n_envs, 1))

        def step():
            env.step(action)

    for _ in range(20):
        step()  # warm up: the GL context, caches
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "steps": steps * n_envs}


def run_benchmark(args: argparse.Namespace) -> int:
    repeats = 1 if args.quick else args.repeats
    session = Session()
    configs = []
    for (h, w) in ((700, 900), (120, 160)):
        for n_envs in (1, 2):
            for camera in (True, False):
                if not camera and n_envs == 2:
                    continue
                steps = (60 if h == 700 else 400) if args.quick else (600 if h == 700 else 3000)
                configs.append({"height": h, "width": w, "envs": n_envs, "camera": camera, "steps": steps})
    rows = []
    failed = []
    for c in configs:
        runs = []
        for r in range(repeats):
            log(f"{c['width']} x {c['height']}, {c['envs']} env(s), camera {'on' if c['camera'] else 'off'}, run {r + 1}")
            kind = f"steps:{c['height']}:{c['width']}:{c['envs']}:{c['steps']}:{int(c['camera'])}"
            run = run_child(child_argv(__file__, kind))
            if not run.ok:
                failed.append(f"{c}: {run.error}")
                continue
            runs.append(run.result["steps"] / run.result["wall_s"])
        rows.append(dict(c, runs=runs, median=statistics.median(runs) if runs else None))
    print("| camera | envs | rendering | steps/s (median) | ms a step | goal |")
    print("|---|---:|---|---:|---:|---|")
    for row in rows:
        goal = GOALS.get((row["height"], row["width"])) if row["envs"] == 1 and row["camera"] else None
        verdict = "" if goal is None or row["median"] is None else (
            f">= {goal:.0f}: {'PASS' if row['median'] >= goal else 'FAIL'}")
        ms = None if not row["median"] else 1000.0 / row["median"]
        print(f"| {row['width']} x {row['height']} | {row['envs']} | {'on' if row['camera'] else 'off (baseline)'} | "
              f"{fmt(row['median'], '.0f')} | {fmt(ms, '.2f')} | {verdict} |")
    for row in rows:
        if row["camera"] and row["envs"] == 1 and row["median"]:
            base = next((r for r in rows if r["height"] == row["height"] and not r["camera"] and r["median"]), None)
            if base:
                render_ms = 1000.0 / row["median"] - 1000.0 / base["median"]
                print(f"\n{row['width']} x {row['height']}: rendering and read-back take {render_ms:.2f} ms of "
                      f"{1000.0 / row['median']:.2f} ms a step (physics and sensors alone: "
                      f"{base['median']:.0f} steps/s)")
    session.write_report(args.json, {"rows": rows, "failed": failed, "machine": machine_info(None)})
    for f in failed:
        log(f"failed: {f}")
    return 1 if failed else 0


def main(argv: list | None = None) -> int:
    parser = bench_parser(__doc__, "sim.json", "fewer steps and one repeat")
    return bench_main(parser, run_benchmark, {"steps": child_steps}, argv)


if __name__ == "__main__":
    sys.exit(main())

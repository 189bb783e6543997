#!/usr/bin/env python3
"""A controller left running: closed-loop driving with recording for --duration seconds
(default one hour), with resident memory, open files and per-step latency sampled.

It records --demos expert demonstrations of the route and learns the README's model
(gray 30 x 40, 20 components) from them. Then, until the time is up, the model's policy
drives the route episode after episode (seeds 10000, 10001, ...), and every step is
recorded as a controller's log would be (mlr.Recording, durability every 10 samples)
into a folder of its own; only the last --keep recordings stay on disk, older ones are
deleted as a robot that uploads its logs would. At the start and then every
--swap-every seconds a thread learns a model again from the demonstrations and swaps it
into the running policy (MLRPolicy.swap), while it drives.

Each --sample-every seconds it samples the process's resident memory (VmRSS), its open
file descriptors and its threads, and the latency of the policy's calls (observation
to command) and of the recording's appends since the last sample. After the warm-up
(the first --warmup seconds) memory must stay flat: the growth from the end of the
warm-up to the end, and the slope of a least-squares line through the samples, are
reported, as are p50 and p99 of every call after the warm-up (kept in a histogram, so
the benchmark's own statistics do not grow either). Beside them, a control: a fixed
matrix-vector product of about a policy call's length, timed in the same loop, whose
p99/p50 is the machine's own jitter at that scale. It passes when the
memory grows by less than --max-growth-mb, the open files end where they were after the
warm-up, and p99 is within 2x of p50 for the policy's calls.

    python bench/soak_bench.py                  # one hour
    python bench/soak_bench.py --quick          # 60 s, for a smoke run

Prints a markdown table to stdout, progress to stderr, and writes the samples to
--json (default bench/results/soak.json). Exits 1 when a criterion fails.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import Session, bench_main, bench_parser, forklift_demonstrations, log, machine_info, positive_int, set_log_name


def resident_mb() -> float:
    """The process's resident memory (VmRSS), in MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024 / 1e6
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_files() -> int:
    return len(os.listdir("/proc/self/fd"))


class Latencies:
    """Latencies in a fixed histogram of log-spaced bins (1 us to 100 s, 0.5 % wide):
    percentiles to within half a bin, in memory that does not grow with the run, as a
    controller's own statistics must be."""

    LOW, HIGH, BINS = 1e-6, 100.0, 3700

    def __init__(self) -> None:
        import numpy as np

        self.edges = np.geomspace(self.LOW, self.HIGH, self.BINS + 1)
        self.counts = np.zeros(self.BINS + 2, np.int64)  # below LOW, the bins, above HIGH

    def add(self, seconds: float) -> None:
        import bisect

        self.counts[bisect.bisect_right(self.edges, seconds)] += 1

    def merge(self, other: "Latencies") -> None:
        self.counts += other.counts

    def __len__(self) -> int:
        return int(self.counts.sum())

    def percentile(self, q: float) -> float:
        """The q-th percentile, in seconds: the geometric middle of its bin (NaN if empty)."""
        import numpy as np

        total = len(self)
        if total == 0:
            return float("nan")
        k = int(np.searchsorted(np.cumsum(self.counts), q / 100 * total, side="left"))
        k = min(max(k, 1), self.BINS)
        return float(np.sqrt(self.edges[k - 1] * self.edges[k]))


def slope_per_hour(times, values) -> float:
    """The least-squares slope of values over times (seconds), per hour."""
    import numpy as np

    if len(times) < 2:
        return 0.0
    return float(np.polyfit(np.asarray(times, np.float64), np.asarray(values, np.float64), 1)[0] * 3600)


class Relearner:
    """Learns the model again from the demonstrations in a thread and swaps it into the
    running policy: the swap a controller makes when a better model is ready."""

    def __init__(self, policy, demos: Path, learn):
        self.policy, self.demos, self.learn = policy, demos, learn
        self.swaps, self.seconds, self.error = 0, [], None
        self.thread = None

    def start(self) -> None:
        if self.thread is not None and self.thread.is_alive():
            return
        self.thread = threading.Thread(target=self._run, name="soak-relearn", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            start = time.perf_counter()
            model = self.learn(self.demos)
            self.policy.swap(model)
            self.seconds.append(time.perf_counter() - start)
            self.swaps += 1
        except Exception as e:  # reported, and fails the run
            self.error = f"{type(e).__name__}: {e}"

    def join(self) -> None:
        if self.thread is not None:
            self.thread.join()


def run(args) -> int:
    import gymnasium
    import numpy as np

    import mlr
    import mlr.envs  # noqa: F401
    from mlr.collect import _values, schema_of

    set_log_name("soak")
    session = Session()
    duration = 60.0 if args.quick else float(args.duration)
    warmup = min(float(args.warmup), duration / 4) if not args.quick else 25.0
    sample_every = 5.0 if args.quick else float(args.sample_every)
    swap_every = 20.0 if args.quick else float(args.swap_every)
    demos_n = 3 if args.quick else args.demos

    def learn(root):
        return mlr.Model.learn(root, resize=(30, 40), n_components=20, progress=False)

    with tempfile.TemporaryDirectory(prefix="mlr-soak-", dir=args.dir) as work:
        demos = Path(work) / "demos"
        log(f"collecting {demos_n} demonstrations of the route")
        forklift_demonstrations(demos, demos_n)
        model = learn(demos)
        policy = model.policy()
        relearner = Relearner(policy, demos, learn)
        env = gymnasium.make("mlr/Forklift-v0")
        schema = schema_of(env)
        driven = Path(work) / "driven"
        driven.mkdir()
        kept: list = []
        samples: list = []
        calls, appends = Latencies(), Latencies()  # this window's
        all_calls, all_appends = Latencies(), Latencies()  # after the warm-up
        # the control: a fixed computation of about a policy call's length, timed in the same
        # loop right after it, so that the machine's own jitter shows beside the policy's
        control_a = np.random.default_rng(0).standard_normal((400, 400))
        control_v = np.ones(400)
        all_controls = Latencies()
        episodes = steps = successes = collisions = 0
        seed = 10000
        start = time.perf_counter()
        next_sample, next_swap = 0.0, 0.0  # the first swap within the warm-up
        log(f"driving for {duration:g} s (warm-up {warmup:g} s, a sample every {sample_every:g} s, "
            f"a swap every {swap_every:g} s)")
        while True:
            elapsed = time.perf_counter() - start
            if elapsed >= duration:
                break
            observation, info = env.reset(seed=seed)
            policy.reset(observation)
            label = f"drive-{seed:06d}"
            rate = float(env.metadata["render_fps"])
            step = 0
            with mlr.Recording.create(driven, schema, label=label, rate_hz=rate, durability=10) as recording:
                while True:
                    t0 = time.perf_counter()
                    action = policy(observation)
                    t1 = time.perf_counter()
                    recording.append(time_stamp=step / rate, action=np.asarray(action).reshape(-1),
                                     **_values(observation, schema))
                    t2 = time.perf_counter()
                    control_a @ control_v
                    t3 = time.perf_counter()
                    calls.add(t1 - t0)
                    appends.add(t2 - t1)
                    if t2 - start >= warmup:
                        all_controls.add(t3 - t2)
                    observation, _, terminated, truncated, info = env.step(action)
                    steps += 1
                    step += 1
                    now = t2 - start
                    if now >= next_sample:
                        samples.append({"t": now, "rss_mb": resident_mb(), "open_files": open_files(),
                                        "threads": threading.active_count(), "steps": steps, "episodes": episodes,
                                        "swaps": relearner.swaps,
                                        "call_p50_ms": calls.percentile(50) * 1e3,
                                        "call_p99_ms": calls.percentile(99) * 1e3,
                                        "append_p50_ms": appends.percentile(50) * 1e3,
                                        "append_p99_ms": appends.percentile(99) * 1e3})
                        if now >= warmup:
                            all_calls.merge(calls)
                            all_appends.merge(appends)
                        calls, appends = Latencies(), Latencies()
                        next_sample += sample_every
                    if swap_every > 0 and now >= next_swap:
                        relearner.start()
                        next_swap += swap_every
                    if terminated or truncated or now >= duration:
                        break
            episodes += 1
            successes += bool(info.get("is_success"))
            collisions += bool(info.get("collision"))
            seed += 1
            kept.append(driven / label)
            while len(kept) > args.keep:
                shutil.rmtree(kept.pop(0))
            log(f"{elapsed:7.0f} s: episode {episodes}, {steps} steps, {samples[-1]['rss_mb']:.1f} MB, "
                f"{samples[-1]['open_files']} files, {relearner.swaps} swaps")
        relearner.join()
        env.close()

    after = [s for s in samples if s["t"] >= warmup]
    if not after:
        after = samples[-1:]
    growth = after[-1]["rss_mb"] - after[0]["rss_mb"]
    slope = slope_per_hour([s["t"] for s in after], [s["rss_mb"] for s in after])
    p50, p99 = all_calls.percentile(50), all_calls.percentile(99)
    a50, a99 = all_appends.percentile(50), all_appends.percentile(99)
    c50, c99 = all_controls.percentile(50), all_controls.percentile(99)
    files_after, files_end = after[0]["open_files"], after[-1]["open_files"]
    checks = {
        "memory flat": growth < args.max_growth_mb,
        "open files flat": files_end <= files_after,
        "p99 within 2x of p50": p99 <= 2 * p50,
        "swaps without error": relearner.error is None and (swap_every <= 0 or relearner.swaps > 0),
    }
    rows = [
        ("duration", f"{samples[-1]['t']:.0f} s ({episodes} episodes, {steps} steps, {successes} successes, "
                     f"{collisions} collisions)"),
        ("hot swaps", f"{relearner.swaps} (learning {np.median(relearner.seconds) if relearner.seconds else 0:.1f} s "
                      f"each, median){'; error: ' + relearner.error if relearner.error else ''}"),
        ("resident memory", f"{samples[0]['rss_mb']:.1f} MB at the start, {after[0]['rss_mb']:.1f} MB after the "
                            f"warm-up ({warmup:g} s), {after[-1]['rss_mb']:.1f} MB at the end, max "
                            f"{max(s['rss_mb'] for s in after):.1f} MB"),
        ("memory growth after the warm-up", f"{growth:+.2f} MB (slope {slope:+.2f} MB/h; bound {args.max_growth_mb:g} MB)"),
        ("open files", f"{files_after} after the warm-up, {files_end} at the end, max "
                       f"{max(s['open_files'] for s in after)}"),
        ("threads", f"{after[0]['threads']} after the warm-up, {after[-1]['threads']} at the end"),
        ("policy call (observation to command)", f"p50 {p50 * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms "
                                                 f"(p99/p50 {p99 / p50:.2f})"),
        ("control (a fixed 400 x 400 matrix-vector product, same loop)",
         f"p50 {c50 * 1e3:.3f} ms, p99 {c99 * 1e3:.3f} ms (p99/p50 {c99 / c50:.2f})"),
        ("recording append", f"p50 {a50 * 1e3:.3f} ms, p99 {a99 * 1e3:.3f} ms"),
    ]
    text = "| measure | result |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
    text += "\n\n" + "\n".join(f"- {name}: {'pass' if ok else 'FAIL'}" for name, ok in checks.items())
    print(text)
    session.write_report(args.json, {"benchmark": "soak", "machine": machine_info(mlr.cpu_info()),
                                     "duration_s": duration, "warmup_s": warmup, "samples": samples,
                                     "episodes": episodes, "steps": steps, "swaps": relearner.swaps,
                                     "swap_seconds": relearner.seconds, "growth_mb": growth,
                                     "slope_mb_per_hour": slope, "call_p50_ms": p50 * 1e3, "call_p99_ms": p99 * 1e3,
                                     "append_p50_ms": a50 * 1e3, "append_p99_ms": a99 * 1e3,
                                     "control_p50_ms": c50 * 1e3, "control_p99_ms": c99 * 1e3,
                                     "checks": checks, "table": text})
    return 0 if all(checks.values()) else 1


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "soak.json", "60 s, 3 demonstrations, a swap every 20 s",
                          repeats_default=None, repeats_help="(not used: one long run)")
    parser.add_argument("--duration", type=positive_int, default=3600, help="seconds to drive (default 3600)")
    parser.add_argument("--warmup", type=positive_int, default=300,
                        help="seconds before memory must stay flat (default 300; at most a quarter of the run)")
    parser.add_argument("--sample-every", type=positive_int, default=30, help="seconds between samples (default 30)")
    parser.add_argument("--swap-every", type=float, default=300,
                        help="seconds between relearning and swapping the model in (default 300; 0: never)")
    parser.add_argument("--demos", type=positive_int, default=10, help="expert demonstrations (default 10)")
    parser.add_argument("--keep", type=positive_int, default=5, help="driven recordings kept on disk (default 5)")
    parser.add_argument("--max-growth-mb", type=float, default=10.0,
                        help="memory growth after the warm-up that fails the run (default 10 MB)")
    parser.add_argument("--dir", default=None, help="where the memory is written (default: a temporary folder)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

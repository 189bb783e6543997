"""Kills recorders with SIGKILL many times (default 1000) at random moments and checks
that no acknowledged sample is ever lost; prints what the kills hit.

The harness (recorder child, kill schedule, checks) is the acceptance test's,
tests/python/test_recording_crash.py, which runs it with 56 kills; this runs it at
length. The exit status is 1 if any trial failed.

    python bench/recording_crash_bench.py                # 1000 kills, about 2 minutes on 2 cores
    python bench/recording_crash_bench.py --kills 200 --jobs 4 --keep /tmp/crashes
"""

from __future__ import annotations

import argparse
import collections
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "python"))

from test_recording_crash import make_schedule, run_all, summarize


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=1000, help="trials, each killing one recorder (default 1000)")
    parser.add_argument("--jobs", type=int, default=2, help="recorders at a time (default 2)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the kill moments (default 1)")
    parser.add_argument("--keep", type=Path, help="leave the recordings in this folder (default: a temporary one, removed)")
    parser.add_argument("--json", type=Path, default=Path(__file__).resolve().parent / "results" / "recording_crash.json",
                        help="where the counts go (default bench/results/recording_crash.json; "
                             "scripts/reliability_report.py reads it)")
    args = parser.parse_args()
    if args.kills < 1 or args.jobs < 1:
        parser.error("--kills and --jobs must be at least 1")
    workdir = args.keep or Path(tempfile.mkdtemp(prefix="mlr-crash-"))
    workdir.mkdir(parents=True, exist_ok=True)
    try:
        start = time.perf_counter()
        results = []
        trials = make_schedule(args.kills, args.seed)
        # in chunks, to say how far it is
        chunk = max(args.jobs * 10, 50)
        for begin in range(0, len(trials), chunk):
            results += run_all(trials[begin:begin + chunk], workdir, args.jobs)
            failed = sum(not isinstance(f, dict) for _, f in results)
            print(f"[recording_crash] {len(results)}/{len(trials)} trials, {failed} failed, "
                  f"{time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
        print(summarize(results))
        good = [f for _, f in results if isinstance(f, dict)]
        report = {"benchmark": "recording_crash", "kills": len(results), "seed": args.seed,
                  "seconds": time.perf_counter() - start,
                  "by_moment": dict(collections.Counter(t.moment for t, _ in results)),
                  "by_durability": dict(collections.Counter(t.durability for t, _ in results)),
                  "acknowledged_checked": sum(f["acknowledged"] for f in good),
                  "torn_tails_repaired": sum(f["torn_tail"] for f in good),
                  "orphans_repaired": sum(f["orphans"] for f in good),
                  "failures": len(results) - len(good), "summary": summarize(results)}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
        return 0 if all(isinstance(f, dict) for _, f in results) else 1
    finally:
        if args.keep is None:
            shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Out-of-core learning: mlr.learn over a .npy file larger than its memory bound, read a
chunk at a time, against scikit-learn's IncrementalPCA over the same file and the exact
method on a subset held in memory, in the same run.

Writes --samples rows of 120 x 160 uint8 values (d = 19,200; a few patterns and noise,
written a chunk at a time), then runs each engine in a fresh child process:

* mlr, out of core: mlr.learn(path, n_components=20, memory_limit=--limit), the file
  read by pread into one buffer (never mapped), under RLIMIT_AS as well when --enforce;
* scikit-learn IncrementalPCA: partial_fit over batches of --batch rows read from the
  memory-mapped file (its own streaming), on the subset (and the whole file with
  --ipca-whole);
* on the first --subset rows: mlr exact in memory (the reference for accuracy), and mlr
  out of core on the same rows.

The table gives wall time, peak resident memory (from wait4), passes over the data,
and eigenvalues against the exact ones (the subset) or against mlr's certified bound
(the whole file).

    python bench/out_of_core_bench.py             # 100,000 rows (1.9 GB) under 1 GB
    python bench/out_of_core_bench.py --quick     # 6,000 rows (115 MB) under 128 MB

Prints a markdown table to stdout, progress to stderr, and writes the results as JSON
(--json, default bench/results/out_of_core.json). Exits 1 when a run failed, went past
its memory bound, or disagreed with exact by more than 1e-6 on the subset.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (MB, RepeatedRuns, Session, bench_main, bench_parser, child_argv, log, machine_info,
                     positive_int, run_child, set_log_name)

set_log_name("out_of_core_bench")
HEIGHT, WIDTH = 120, 160
COMPONENTS = 20


def write_rows(path: Path, t: int, seed: int = 0, chunk: int = 2000) -> None:
    import numpy as np

    d = HEIGHT * WIDTH
    rng = np.random.default_rng(seed)
    rank = 24
    patterns = rng.normal(0, 1, (rank, d)).astype(np.float32)
    weights = (40.0 * 0.85 ** np.arange(rank)).astype(np.float32)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(t, d))
    for first in range(0, t, chunk):
        n = min(chunk, t - first)
        z = rng.standard_normal((n, rank), dtype=np.float32) * weights
        noise = rng.integers(-4, 5, (n, d), dtype=np.int8)
        out[first:first + n] = np.clip(128 + z @ patterns + noise, 0, 255).astype(np.uint8)
        if first % (10 * chunk) == 0:
            print(f"[out_of_core_bench]   {first + n} / {t} rows", file=sys.stderr, flush=True)
    out.flush()
    del out


def child_generate(args, params: str) -> dict:
    write_rows(Path(args.data), int(params))
    return {}


def child_mlr(args, params: str) -> dict:
    import resource

    import mlr

    rows = int(params) if params else 0
    path = args.data
    if rows:  # the subset: the first rows, as their own file's view
        import numpy as np

        path = np.load(args.data, mmap_mode="r")[:rows]
    if args.enforce:
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        cap = size + int(args.limit_bytes * 1.25)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    start = time.perf_counter()
    e, report = mlr.learn(path, n_components=COMPONENTS, memory_limit=args.limit_bytes, return_report=True)
    return {"seconds": time.perf_counter() - start, "eigenvalues": [float(v) for v in e.eigenvalues],
            "passes": report["passes"], "bound": report["bound"], "certified": report["certified"]}


def child_exact(args, params: str) -> dict:
    import numpy as np

    import mlr

    X = np.ascontiguousarray(np.load(args.data, mmap_mode="r")[:int(params)])
    start = time.perf_counter()
    e, report = mlr.learn(X, n_components=COMPONENTS, method="exact", return_report=True)
    return {"seconds": time.perf_counter() - start, "eigenvalues": [float(v) for v in e.eigenvalues],
            "passes": report["passes"]}


def child_ipca(args, params: str) -> dict:
    import numpy as np
    from sklearn.decomposition import IncrementalPCA

    X = np.load(args.data, mmap_mode="r")
    rows = int(params) if params else X.shape[0]
    model = IncrementalPCA(n_components=COMPONENTS, batch_size=args.batch)
    start = time.perf_counter()
    for first in range(0, rows, args.batch):
        model.partial_fit(np.asarray(X[first:min(rows, first + args.batch)], np.float32))
    eigenvalues = model.explained_variance_ * (rows - 1)  # the same scale as mlr's (sums of squares)
    return {"seconds": time.perf_counter() - start, "eigenvalues": [float(v) for v in eigenvalues], "passes": 1}


class Row(RepeatedRuns):
    def __init__(self, key: str):
        self.key, self.runs, self.note = key, [], ""


def run(args) -> int:
    import numpy as np

    import mlr
    from mlr._learn import parse_bytes

    session = Session()
    t = 6000 if args.quick else args.samples
    limit = "128MB" if args.quick else args.limit
    subset = min(t, 2000 if args.quick else args.subset)
    limit_bytes = parse_bytes(limit, "--limit")
    d = HEIGHT * WIDTH
    failed = False
    with tempfile.TemporaryDirectory(prefix="mlr-ooc-", dir=args.dir) as work:
        path = Path(work) / "rows.npy"
        log(f"writing {t} rows of {HEIGHT} x {WIDTH} ({t * d / 1e9:.2f} GB)")
        # in a child: a child's ru_maxrss starts from its parent's (fork before exec), so the
        # parent never holds the data
        made = run_child(child_argv(__file__, f"generate:{t}", path, args.quick))
        if not made.ok:
            raise RuntimeError(f"writing the rows failed: {made.error}")
        extra = ["--limit-bytes", str(limit_bytes), "--batch", str(args.batch)] + (["--enforce"] if args.enforce
                                                                                  else [])

        def row(key, kind, repeats):
            return Row(key).measure(child_argv(__file__, kind, path, args.quick, extra), repeats)

        rows = [
            ("whole file", row(f"mlr out of core, memory_limit {limit}", "mlr", args.repeats), "mlr"),
            *([("whole file", row(f"scikit-learn IncrementalPCA, batches of {args.batch}", "ipca", 1), "ipca")]
              if args.ipca_whole else []),
            (f"first {subset}", row("mlr exact, in memory", f"exact:{subset}", args.repeats), "exact"),
            (f"first {subset}", row(f"mlr out of core, memory_limit {limit}", f"mlr:{subset}", args.repeats), "mlr"),
            (f"first {subset}", row(f"scikit-learn IncrementalPCA, batches of {args.batch}", f"ipca:{subset}", 1),
             "ipca"),
        ]
    exact = next((r.good[-1].result["eigenvalues"] for _, r, k in rows if k == "exact" and r.good), None)
    whole = next((r.good[-1].result["eigenvalues"] for w, r, k in rows if w == "whole file" and k == "mlr" and r.good),
                 None)
    lines = ["| data | engine | wall s (median) | peak RSS MB | passes | eigenvalues vs reference |",
             "|---|---|---:|---:|---:|---|"]
    results = []
    for where, r, kind in rows:
        if not r.good:
            failed = True
            lines.append(f"| {where} | {r.key} | FAILED: {r.runs[-1].error} | | | |")
            continue
        res = r.good[-1].result
        peak = max(run.peak_rss_bytes for run in r.good)
        reference = exact if where.startswith("first") else whole
        values = np.array(res["eigenvalues"])
        if kind == "exact":
            agree = "reference"
        elif kind == "mlr" and where == "whole file":
            agree = f"certified bound {res['bound']:.1e}" + ("" if res["certified"] else " (NOT certified)")
            failed |= not res["certified"]
        else:
            gap = float(np.max(np.abs(values - reference) / reference)) if reference is not None else float("nan")
            agree = f"{gap:.1e}" + (" vs mlr out of core" if where == "whole file" else " vs exact")
            if kind == "mlr":
                failed |= not gap <= 1e-6
        if kind == "mlr":
            failed |= peak > limit_bytes + 400e6  # the interpreter and the library itself, beyond the bound
        lines.append(f"| {where} ({t if where == 'whole file' else subset} x {d}) | {r.key} | "
                     f"{r.median_of('seconds'):.2f} | {peak / MB:.0f} | {res['passes']} | {agree} |")
        results.append({"data": where, "engine": r.key, "runs": [x.result for x in r.good],
                        "peak_rss_bytes": peak})
    text = "\n".join(lines)
    print(text)
    session.write_report(args.json, {"benchmark": "out_of_core", "machine": machine_info(mlr.cpu_info()),
                                     "samples": t, "features": d, "limit_bytes": limit_bytes,
                                     "enforced": bool(args.enforce), "results": results, "table": text})
    return 1 if failed else 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "out_of_core.json", "6,000 rows under 128 MB")
    parser.add_argument("--samples", type=positive_int, default=100000, help="rows in the file (default 100,000)")
    parser.add_argument("--limit", default="1GB", help="mlr's memory_limit (default 1GB)")
    parser.add_argument("--subset", type=positive_int, default=10000,
                        help="rows learned exactly in memory as the reference (default 10,000)")
    parser.add_argument("--batch", type=positive_int, default=500, help="IncrementalPCA's batch (default 500: its cost grows with it)")
    parser.add_argument("--ipca-whole", action="store_true",
                        help="IncrementalPCA over the whole file too (minutes: its cost is t x batch x d)")
    parser.add_argument("--enforce", action="store_true",
                        help="run mlr's out-of-core children under RLIMIT_AS (the bound plus 25 %%)")
    parser.add_argument("--dir", default=None, help="where the file is written (default: a temporary folder)")
    parser.add_argument("--limit-bytes", type=int, default=0, help=__import__("argparse").SUPPRESS)
    return bench_main(parser, run, {"generate": child_generate, "mlr": child_mlr, "exact": child_exact,
                                    "ipca": child_ipca}, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

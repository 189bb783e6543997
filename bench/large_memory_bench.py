#!/usr/bin/env python3
"""Large memories: recognition over 10^6 and 10^7 stored samples, mlr's scan with float32
and float16 storage against faiss's flat indexes, in the same run.

For each N, every engine runs in fresh child processes that generate the same seeded data
(N stored float32 projections of n = 32, N(0, 1); queries half near a stored sample, half
random) and build their index from it:

* mlr, float32: Recognizer(projections=..., scan_precision="float32"): the float
  coordinates and the scan's blocked float copy; the exact re-rank proves each answer;
* mlr, float16: scan_precision="float16": the scan reads half-precision coordinates
  (2 bytes each, with the norms in float), then re-ranks exactly from the float ones: the
  same answers (on 2 threads, and on 1);
* faiss IndexFlatL2 (exact, float32);
* faiss IndexScalarQuantizer(QT_fp16) (float16 storage, approximate: no re-rank);
* faiss IndexRefineFlat over the fp16 index (float16 scan, exact re-rank of 4k candidates).

Measured, one metric (msd, the Euclidean distance faiss's L2 is), k = 1:

* footprint: the index's resident memory (RSS after building it, less RSS before, the
  generated data excluded), and mlr's own count (Recognizer.memory_bytes);
* one query at a time: p50 and p99 latency (mlr splitting the scan over its threads;
  faiss at its default threads and at one);
* batched: --batch queries in one call, time per query (median over repeats);
* agreement: the fraction of queries whose answer is mlr float32's, which is proven exact
  by its re-rank and checked against a float64 numpy brute force on the first queries.

    python bench/large_memory_bench.py            # N = 10^6 and 10^7: about 10 minutes
    python bench/large_memory_bench.py --quick    # N = 10^5: about 1 minute

Prints a markdown table to stdout, progress to stderr, and writes every measurement as JSON
(--json, default bench/results/large_memory.json). Exits 1 when a run failed, an mlr
store's answers differ from mlr float32's, or those from the numpy brute force.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (MB, RepeatedRuns, Session, bench_main, bench_parser, child_argv, comma_separated, log, machine_info,
                     percentile, positive_int, run_child, set_log_name)

set_log_name("large_memory_bench")
COMPONENTS = 32
SEED = 20241221

ENGINES = {
    "mlr-f32": ("mlr", "Recognizer, scan_precision=\"float32\", 2 threads"),
    "mlr-f16": ("mlr", "Recognizer, scan_precision=\"float16\", 2 threads"),
    "mlr-f16-1": ("mlr", "Recognizer, scan_precision=\"float16\", 1 thread"),
    "faiss-flat": ("faiss", "IndexFlatL2, default threads"),
    "faiss-flat-1": ("faiss", "IndexFlatL2, 1 thread"),
    "faiss-sq16": ("faiss", "IndexScalarQuantizer(QT_fp16), default threads (approximate)"),
    "faiss-refine": ("faiss", "IndexRefineFlat(QT_fp16 index), k_factor 4, default threads"),
}


def resident_bytes() -> int:
    import resource

    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def make_data(size: int, queries: int):
    """The same stored projections and queries in every child: seeded, generated in place."""
    import numpy as np

    rng = np.random.default_rng(SEED + size)
    stored = rng.standard_normal((size, COMPONENTS), dtype=np.float32)
    q = rng.standard_normal((queries, COMPONENTS), dtype=np.float32)
    near = queries // 2
    q[:near] = stored[rng.choice(size, size=near, replace=False)] + np.float32(0.05) * q[:near]
    return stored, np.ascontiguousarray(q[rng.permutation(queries)])


BRUTE_QUERIES = 10


def brute_force(stored, queries) -> list:
    """The nearest stored row of each query by Euclidean distance, in float64, a chunk
    of rows at a time; ties to the lowest index (argmin's first)."""
    import numpy as np

    best = [(np.inf, -1)] * len(queries)
    q = queries.astype(np.float64)
    for first in range(0, len(stored), 500_000):
        chunk = stored[first:first + 500_000].astype(np.float64)
        d2 = (chunk * chunk).sum(axis=1)[:, None] - 2 * chunk @ q.T + (q * q).sum(axis=1)[None, :]
        for i in range(len(queries)):
            j = int(np.argmin(d2[:, i]))
            if d2[j, i] < best[i][0]:
                best[i] = (d2[j, i], first + j)
    return [int(j) for _, j in best]


def timed_single(search, queries, warmup: int = 3) -> tuple:
    for q in queries[:warmup]:
        search(q)
    latencies, found = [], []
    for q in queries:
        start = time.perf_counter()
        index = search(q)
        latencies.append(time.perf_counter() - start)
        found.append(int(index))
    return latencies, found


def timed_batch(search, queries, repeats: int) -> tuple:
    search(queries)  # warm-up
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        found = search(queries)
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds) / len(queries), [int(i) for i in found]


def child(args, params: str) -> dict:
    import numpy as np

    engine, size = params.split(":")
    size = int(size)
    stored, queries = make_data(size, args.queries)
    batch = queries[: args.batch]
    if engine.startswith("mlr"):
        import mlr

        if engine == "mlr-f16-1":
            mlr.set_num_threads(1)
        # any eigenspace with n components gives the Lambda; msd does not use it
        images = np.random.default_rng(SEED).integers(0, 256, size=(2 * COMPONENTS, 256), dtype=np.uint8)
        space = mlr.learn(images, n_components=COMPONENTS, method="exact")
        before = resident_bytes()
        start = time.perf_counter()
        index = mlr.Recognizer(space, projections=stored, outputs=np.zeros((size, 1), np.float32),
                               scan_precision="float16" if engine.startswith("mlr-f16") else "float32")
        build_s = time.perf_counter() - start
        extra = {"memory_bytes": index.memory_bytes, "scan_storage": index.scan_storage,
                 "threads": mlr.num_threads(), "cpu_info": mlr.cpu_info()}
        single = lambda q: index.search_projected(q, 1, "msd")[0][0]  # noqa: E731
        many = lambda qs: index.search_projected(qs, 1, "msd")[0][:, 0]  # noqa: E731
    else:
        import faiss

        if engine == "faiss-flat-1":
            faiss.omp_set_num_threads(1)
        before = resident_bytes()
        start = time.perf_counter()
        if engine in ("faiss-flat", "faiss-flat-1"):
            index = faiss.IndexFlatL2(COMPONENTS)
        elif engine == "faiss-sq16":
            index = faiss.IndexScalarQuantizer(COMPONENTS, faiss.ScalarQuantizer.QT_fp16, faiss.METRIC_L2)
        else:
            base = faiss.IndexScalarQuantizer(COMPONENTS, faiss.ScalarQuantizer.QT_fp16, faiss.METRIC_L2)
            index = faiss.IndexRefineFlat(base)
            index.k_factor = 4
        index.train(stored)
        index.add(stored)
        build_s = time.perf_counter() - start
        extra = {"threads": faiss.omp_get_max_threads(), "faiss_version": faiss.__version__}
        single = lambda q: index.search(q[None], 1)[1][0, 0]  # noqa: E731
        many = lambda qs: index.search(qs, 1)[1][:, 0]  # noqa: E731
    footprint = resident_bytes() - before  # the index alone: the generated data is still held
    if engine == "mlr-f32":  # the reference's own check: a float64 brute force on the first queries
        extra["brute_found"] = brute_force(stored, queries[:BRUTE_QUERIES])
    del stored
    latencies, found = timed_single(single, queries)
    per_query_s, batch_found = timed_batch(many, batch, args.batch_repeats)
    return {"engine": engine, "size": size, "build_seconds": build_s, "footprint_bytes": footprint,
            "latencies_s": latencies, "found": found, "batch_per_query_s": per_query_s,
            "batch_found": batch_found, **extra}


class Row(RepeatedRuns):
    def __init__(self, key: str):
        self.key, self.runs, self.note = key, [], ""

    def progress(self, run) -> str:
        r = run.result
        return (f"p50 {1e3 * statistics.median(r['latencies_s']):.2f} ms, batch "
                f"{1e3 * r['batch_per_query_s']:.3f} ms/query, footprint {r['footprint_bytes'] / MB:.0f} MB")


def pooled(row: Row, name: str) -> list:
    return [v for run in row.good for v in run.result[name]]


def run(args) -> int:
    import mlr

    session = Session()
    sizes = [10**5] if args.quick else args.sizes
    failed = False
    lines = ["| N | engine | footprint MB (RSS) | bytes / sample | one query p50 ms | p99 ms | "
             f"batch of {args.batch}, ms / query | same answers as mlr float32 | p50 / mlr float16 |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    results = []
    for size in sizes:
        log(f"N = {size}, n = {COMPONENTS}: {size * COMPONENTS * 4 / MB:.0f} MB of float32 projections")
        rows = {}
        for key in args.engines:
            argv = child_argv(__file__, f"child:{key}:{size}", None, args.quick,
                              ["--queries", str(args.queries), "--batch", str(args.batch),
                               "--batch-repeats", str(args.batch_repeats)])
            rows[key] = Row(f"{key}, N {size}").measure(argv, args.repeats)
        truth = rows.get("mlr-f32")
        brute = None
        if truth and truth.good:
            r0 = truth.good[0].result
            brute = sum(a == b for a, b in zip(r0["found"], r0["brute_found"])) / len(r0["brute_found"])
            log(f"N = {size}: mlr float32 equals the float64 brute force on {100 * brute:.0f}% of "
                f"{len(r0['brute_found'])} queries")
            failed |= brute < 1.0
        truth_found = truth.good[0].result["found"] if truth and truth.good else None
        truth_batch = truth.good[0].result["batch_found"] if truth and truth.good else None
        f16 = rows.get("mlr-f16")
        f16_p50 = statistics.median(pooled(f16, "latencies_s")) if f16 and f16.good else None
        for key, row in rows.items():
            label = ENGINES[key][1]
            if not row.good:
                failed = True
                lines.append(f"| 10^{len(str(size)) - 1} | {key}: {label} | FAILED: {row.runs[-1].error} | | | | | | |")
                continue
            r = row.good[0].result
            lat = pooled(row, "latencies_s")
            p50, p99 = statistics.median(lat), percentile(lat, 99)
            footprint = statistics.median(run.result["footprint_bytes"] for run in row.good)
            batch = statistics.median(run.result["batch_per_query_s"] for run in row.good)
            agree = ""
            if truth_found is not None:
                same = sum(a == b for a, b in zip(r["found"], truth_found)) + sum(
                    a == b for a, b in zip(r["batch_found"], truth_batch))
                fraction = same / (len(truth_found) + len(truth_batch))
                agree = f"{100 * fraction:.1f}%"
                if key != "faiss-sq16" and fraction < 1.0 and key.startswith("mlr"):
                    failed = True  # mlr's answers are proven: any difference is a bug
            counted = f" (counted {r['memory_bytes'] / MB:.0f})" if "memory_bytes" in r else ""
            ratio = f"{p50 / f16_p50:.2f}x" if f16_p50 else ""
            lines.append(f"| 10^{len(str(size)) - 1} | {label} | {footprint / MB:.0f}{counted} | "
                         f"{footprint / size:.1f} | {1e3 * p50:.2f} | {1e3 * p99:.2f} | {1e3 * batch:.3f} | "
                         f"{agree} | {ratio} |")
            results.append({"size": size, "engine": key, "label": label, "runs": [x.result for x in row.good],
                            "peak_rss_bytes": max(x.peak_rss_bytes for x in row.good),
                            **({"brute_force_agreement": brute} if key == "mlr-f32" else {})})
    text = "\n".join(lines)
    print(text)
    for entry in results:  # the per-query lists make the report large: keep the summaries
        for r in entry["runs"]:
            r["latencies_ms_p50_p99"] = [1e3 * statistics.median(r["latencies_s"]), 1e3 * percentile(r["latencies_s"], 99)]
            del r["latencies_s"], r["found"], r["batch_found"]
            r.pop("brute_found", None)
    session.write_report(args.json, {"benchmark": "large_memory", "machine": machine_info(mlr.cpu_info()),
                                     "components": COMPONENTS, "queries": args.queries, "batch": args.batch,
                                     "results": results, "table": text})
    return 1 if failed else 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "large_memory.json", "N = 10^5")
    parser.add_argument("--sizes", type=lambda s: [int(float(x)) for x in s.split(",")], default=[10**6, 10**7],
                        help="stored samples, comma-separated (default 1e6,1e7)")
    parser.add_argument("--engines", type=comma_separated(tuple(ENGINES)), default=list(ENGINES),
                        help=f"comma-separated subset of {','.join(ENGINES)}")
    parser.add_argument("--queries", type=positive_int, default=200, help="single queries timed (default 200)")
    parser.add_argument("--batch", type=positive_int, default=64, help="queries in one batched call (default 64)")
    parser.add_argument("--batch-repeats", type=positive_int, default=5, help="timed batched calls (default 5)")
    return bench_main(parser, run, {"child": child}, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

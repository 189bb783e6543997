#!/usr/bin/env python3
"""Recognition benchmark: per-query latency of mlr against the seed's approach, scikit-learn
and faiss, and mlr's scan speed against this machine's memory read bandwidth.

Two parts, in one invocation; every engine and repeat runs in a fresh child process:

- paper: the paper's workload (t = 600 stored uint8 images of 900 x 700, n = 5, 3 commands);
  latency from a uint8 image to the recorded command, p50 and p99 over every query;
- scale: N = 10^5 and 10^6 stored float32 projections of n = 32; latency of one projected
  query (all four metrics in one pass for mlr, one metric per faiss index), as bytes
  scanned per second against the read bandwidth measured in the same invocation.

    python bench/recognize_bench.py            # both parts: about 4 minutes on 2 cores
    python bench/recognize_bench.py --quick    # t = 200 of 160 x 120, N = 10^4: about 20 s

Prints markdown tables to stdout, progress to stderr, and writes every measurement as JSON
(--json, default bench/results/recognize.json). Exits 1 when a run failed or the engines
disagree; a missed goal is printed as FAIL but is not an error (this is a benchmark).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (
    MB,
    PAPER,
    QUICK,
    RepeatedRuns,
    Session,
    Workload,
    add_seed_options,
    bench_main,
    bench_parser,
    blas_label,
    build_targets,
    child_argv,
    comma_separated,
    fmt,
    generate_samples,
    log,
    machine_info,
    percentile,
    run_child,
    seed_blas_setups,
    set_log_name,
    with_library_path,
)

set_log_name("recognize_bench")
SEED_TARGET = "mlr_seed_recognize"
BANDWIDTH_TARGET = "mlr_read_bandwidth"

# the goals this benchmark checks (bench/README.md says where they come from)
GOAL_P50_MS = 0.5  # mlr, uint8 image -> command, paper workload
GOAL_VS_SEED = 5.0  # mlr's p50 at least this many times below the seed approach's
GOAL_BANDWIDTH_FRACTION = 0.7  # mlr's scan >= this x the 1 GiB read bandwidth
AGREEMENT_MIN = 0.99  # fraction of queries on which two engines pick the same sample

ENGINES = (
    "mlr",
    "mlr-avx2",
    "cv",
    "sklearn",
    "sklearn-1blas",
    "mlr-1thread",
    "faiss",
    "faiss-1thread",
)
PARTS = ("paper", "scale")
METRICS = ("msd", "smsd", "mncs", "smcs")
GiB = 1 << 30


@dataclass(frozen=True)
class PaperQueries:
    """The paper part: the stored images, their commands and the queries made of them."""

    workload: Workload
    stored_queries: int  # stored frames, queried as they are
    noisy_queries: int  # other stored frames with Gaussian noise added
    noise_std: float = 6.0  # gray levels
    n_commands: int = 3  # velocity, angular velocity, fork position
    warmup: int = 10

    @property
    def queries(self) -> int:
        return self.stored_queries + self.noisy_queries


@dataclass(frozen=True)
class ScaleWorkload:
    """The scale part: N random float32 projections of n components per size."""

    sizes: tuple
    n_components: int = 32
    queries: int = 200
    near_fraction: float = 0.5  # queries that are a stored projection plus small noise
    warmup: int = 10
    seed: int = 20240602


# where the time goes, paper part: each child also times one part of its query ("part",
# reported as part_latencies_s); the rest is the difference of the p50s
TIME_SPLITS = {
    "mlr": (
        "recognize_projected(w) on the projected queries, timed apart (scan, consensus, command)",
        "projection, residual and the Python call",
    ),
    "cv": (
        "convert + cv::PCA::project, the first part of each timed query",
        "the per-sample cv::Mat loop and the output rule",
    ),
    "sklearn": (
        "pca.transform(x[None]), timed apart",
        "kneighbors and the command lookup",
    ),
}

PAPER_QUERIES = PaperQueries(PAPER, stored_queries=150, noisy_queries=150)
QUICK_QUERIES = PaperQueries(QUICK, stored_queries=30, noisy_queries=30)
SCALE = ScaleWorkload(sizes=(10**5, 10**6))
QUICK_SCALE = ScaleWorkload(sizes=(10**4,), queries=100)


def eigenvector_bytes(workload: Workload) -> int:
    """What projecting one query must read of the eigenspace: n x d float32."""
    return workload.n_components * workload.d * 4


def projection_read_bytes(workload: Workload) -> int:
    return eigenvector_bytes(workload) + workload.d  # and the uint8 query


def count(n: int) -> str:
    """10^5 rather than 100000 or 1e+05, for the sizes of the scale part."""
    exponent = len(str(n)) - 1
    return f"10^{exponent}" if n == 10**exponent else str(n)


def workloads(quick: bool) -> tuple:
    return (QUICK_QUERIES, QUICK_SCALE) if quick else (PAPER_QUERIES, SCALE)


# --------------------------------------------------------------------------------------------
# children: each runs in its own process, prints one JSON line on stdout and exits


def timed(call, items, warmup: int) -> tuple:
    """Calls call(item) for each item, timing each call alone; the garbage collector is off
    so that its pauses are not charged to whichever engine allocates most. Returns the
    latencies (s), the results, and CPU time over wall time (about the cores kept busy;
    None for a loop under 0.1 s)."""
    import gc

    for i in range(warmup):
        call(items[i % len(items)])
    latencies = []
    results = []
    gc.collect()
    gc.disable()
    clock = time.perf_counter_ns
    wall_start, cpu_start = time.perf_counter(), time.process_time()
    try:
        for item in items:
            start = clock()
            result = call(item)
            latencies.append((clock() - start) * 1e-9)
            results.append(result)
    finally:
        gc.enable()
    wall = time.perf_counter() - wall_start
    # over a loop this short the CPU clock's granularity and stray threads dominate
    cpu_per_wall = (time.process_time() - cpu_start) / wall if wall >= 0.1 else None
    return latencies, results, cpu_per_wall


def child_generate(folder: Path, spec: PaperQueries) -> dict:
    """The stored samples (learn_bench's image model), their commands and the queries."""
    import numpy as np

    workload = spec.workload
    samples = generate_samples(str(folder / "samples.npy"), workload)
    X = np.load(folder / "samples.npy", mmap_mode="r")
    rng = np.random.default_rng(workload.seed + 1)
    commands = rng.uniform(-1.0, 1.0, size=(workload.t, spec.n_commands)).astype(np.float32)
    np.save(folder / "outputs.npy", commands)

    # distinct frames for the two kinds of query, interleaved so that neither kind is timed
    # all at once
    chosen = rng.choice(workload.t, size=spec.queries, replace=spec.queries > workload.t)
    queries = np.empty((spec.queries, workload.d), dtype=np.uint8)
    noisy = np.zeros(spec.queries, dtype=bool)
    noisy[rng.permutation(spec.queries)[: spec.noisy_queries]] = True
    for i, source in enumerate(chosen):
        frame = X[source]
        if noisy[i]:
            noise = rng.standard_normal(workload.d, dtype=np.float32) * np.float32(spec.noise_std)
            frame = np.clip(np.rint(frame + noise), 0, 255)
        queries[i] = frame
    np.save(folder / "queries.npy", queries)
    return {
        **samples,
        "sources": [int(s) for s in chosen],
        "noisy": [bool(v) for v in noisy],
        "queries_bytes": queries.nbytes,
    }


def child_learn(folder: Path, spec: PaperQueries) -> dict:
    """One eigenspace for every engine but scikit-learn: mlr's file and the seed's XML."""
    import mlr
    import numpy as np

    X = np.load(folder / "samples.npy")
    start = time.perf_counter()
    space = mlr.learn(X, n_components=spec.workload.n_components, method="exact")
    seconds = time.perf_counter() - start
    space.save(str(folder / "model.mlr"))
    space.to_opencv(str(folder / "model.xml"))
    return {
        "learn_seconds": seconds,
        "singular_values": [float(v) for v in space.singular_values],
        "opencv_xml_bytes": (folder / "model.xml").stat().st_size,
        "cpu_info": mlr.cpu_info(),
        "mlr_version": mlr.__version__,
        "mlr_threads": mlr.num_threads(),
    }


def child_mlr(folder: Path, spec: PaperQueries, max_isa: str | None) -> dict:
    import mlr
    import numpy as np

    space = mlr.Eigenspace.load(str(folder / "model.mlr"))
    X = np.load(folder / "samples.npy")
    commands = np.load(folder / "outputs.npy")
    queries = np.load(folder / "queries.npy")
    start = time.perf_counter()
    recognizer = mlr.Recognizer(space, inputs=X, outputs=commands)
    setup_s = time.perf_counter() - start
    del X
    if max_isa is not None:
        mlr._core.set_max_isa(max_isa)

    def recognize(x):
        found = recognizer.recognize(x)
        return found, found.output  # the command is what the robot needs

    latencies, results, cpu_per_wall = timed(recognize, queries, spec.warmup)
    # a diagnostic, after the timed loop: the search alone, on the queries' projections
    projected = space.project(queries)
    part_latencies, _, _ = timed(recognizer.recognize_projected, projected, spec.warmup)
    reasons: dict = {}
    for found, _ in results:
        reasons[found.reason.text] = reasons.get(found.reason.text, 0) + 1
    return {
        "latencies_s": latencies,
        "part_latencies_s": part_latencies,
        "indices": {m: [int(getattr(f, m)[0]) for f, _ in results] for m in METRICS},
        "consensus": [f.consensus for f, _ in results],
        "reasons": reasons,
        "setup_seconds": setup_s,
        "cpu_per_wall": cpu_per_wall,
        "cpu_info": mlr.cpu_info(),
        "threads": mlr.num_threads(),
    }


def child_sklearn(folder: Path, spec: PaperQueries, blas_threads: int | None) -> dict:
    import numpy as np
    import sklearn
    from sklearn.decomposition import PCA
    from sklearn.neighbors import NearestNeighbors
    from threadpoolctl import threadpool_info, threadpool_limits

    X = np.load(folder / "samples.npy")
    commands = np.load(folder / "outputs.npy")
    queries = np.load(folder / "queries.npy")
    # arpack: the fastest solver on this workload (bench/learn_bench.py)
    start = time.perf_counter()
    pca = PCA(n_components=spec.workload.n_components, svd_solver="arpack", random_state=0)
    memory = pca.fit_transform(X)
    neighbours = NearestNeighbors(n_neighbors=1).fit(memory)
    setup_s = time.perf_counter() - start
    del X

    def recognize(x):
        index = neighbours.kneighbors(pca.transform(x[None]), return_distance=False)[0, 0]
        return index, commands[index]

    # two BLAS pools (numpy's, scipy's) on few cores can contend: --child sklearn:1 limits them
    with threadpool_limits(limits=blas_threads, user_api="blas"):
        latencies, results, cpu_per_wall = timed(recognize, queries, spec.warmup)
        # a diagnostic, after the timed loop: the projection alone
        part_latencies, _, _ = timed(lambda x: pca.transform(x[None]), queries, spec.warmup)
        pools = threadpool_info()
        threads = max((i["num_threads"] for i in pools if i["user_api"] == "blas"), default=None)
    return {
        "latencies_s": latencies,
        "part_latencies_s": part_latencies,
        "indices": {"msd": [int(i) for i, _ in results]},
        "setup_seconds": setup_s,
        "cpu_per_wall": cpu_per_wall,
        "neighbours_algorithm": neighbours._fit_method,
        "threads": threads,
        "thread_pools": [
            {k: info.get(k) for k in ("user_api", "internal_api", "version", "num_threads")}
            for info in pools
        ],
        "sklearn_version": sklearn.__version__,
    }


def scale_data(size: int, spec: ScaleWorkload):
    """The same stored projections and queries in every child: seeded, generated in place."""
    import numpy as np

    rng = np.random.default_rng(spec.seed + size)
    stored = rng.standard_normal((size, spec.n_components), dtype=np.float32)
    queries = rng.standard_normal((spec.queries, spec.n_components), dtype=np.float32)
    near = int(spec.queries * spec.near_fraction)
    sources = rng.choice(size, size=near, replace=False)
    queries[:near] = stored[sources] + np.float32(0.05) * queries[:near]
    queries = queries[rng.permutation(spec.queries)]
    return stored, np.ascontiguousarray(queries)


def child_scan_mlr(size: int, spec: ScaleWorkload, threads: int | None) -> dict:
    import mlr
    import numpy as np

    if threads is not None:
        mlr.set_num_threads(threads)
    stored, queries = scale_data(size, spec)
    # any eigenspace with n components will do: it gives the Lambda that smsd and smcs scale by
    rng = np.random.default_rng(spec.seed)
    images = rng.integers(0, 256, size=(2 * spec.n_components, 256), dtype=np.uint8)
    space = mlr.learn(images, n_components=spec.n_components, method="exact")
    commands = np.zeros((size, 3), dtype=np.float32)
    start = time.perf_counter()
    recognizer = mlr.Recognizer(space, projections=stored, outputs=commands)
    setup_s = time.perf_counter() - start
    del stored
    latencies, results, cpu_per_wall = timed(recognizer.recognize_projected, queries, spec.warmup)
    return {
        "latencies_s": latencies,
        "indices": {m: [int(getattr(r, m)[0]) for r in results] for m in METRICS},
        "setup_seconds": setup_s,
        "cpu_per_wall": cpu_per_wall,
        "threads": mlr.num_threads(),
        "cpu_info": mlr.cpu_info(),
    }


def child_scan_faiss(size: int, spec: ScaleWorkload, threads: int | None) -> dict:
    import faiss
    import numpy as np

    if threads is not None:
        faiss.omp_set_num_threads(threads)
    stored, queries = scale_data(size, spec)
    start = time.perf_counter()
    l2 = faiss.IndexFlatL2(spec.n_components)
    l2.add(stored)
    ip = faiss.IndexFlatIP(spec.n_components)
    ip.add(stored)
    setup_s = time.perf_counter() - start
    # brute force on a few queries: the inner-product index answers what it should
    probe = queries[: min(10, len(queries))]
    ip_brute = [int(np.argmax(stored @ w)) for w in probe]
    del stored
    rows = [queries[i : i + 1] for i in range(len(queries))]  # (1, n) views, made untimed
    l2_lat, l2_found, l2_cpu = timed(lambda q: l2.search(q, 1)[1][0, 0], rows, spec.warmup)
    ip_lat, ip_found, ip_cpu = timed(lambda q: ip.search(q, 1)[1][0, 0], rows, spec.warmup)
    ip_agree = sum(int(a) == b for a, b in zip(ip_found, ip_brute)) / len(ip_brute)
    return {
        "l2_latencies_s": l2_lat,
        "ip_latencies_s": ip_lat,
        "indices": {"msd": [int(i) for i in l2_found]},
        "ip_indices": [int(i) for i in ip_found],
        "ip_brute_force_agreement": ip_agree,
        "setup_seconds": setup_s,
        "cpu_per_wall": {"l2": l2_cpu, "ip": ip_cpu},
        "threads": faiss.omp_get_max_threads(),
        "faiss_version": faiss.__version__,
    }


def paper_of(args: argparse.Namespace) -> PaperQueries:
    return workloads(args.quick)[0]


def scan_child(child):
    """child(size, spec, threads) as a child of the scale part: PARAMS = "N[:THREADS]"."""

    def run(args: argparse.Namespace, params: str) -> dict:
        size, *threads = params.split(":")
        return child(int(size), workloads(args.quick)[1], int(threads[0]) if threads else None)

    return run


# --child KIND[:PARAMS], the paper part's on the folder --data: "mlr[:ISA]",
# "sklearn[:BLAS_THREADS]", "scan-mlr:N[:THREADS]", "scan-faiss:N[:THREADS]"
CHILDREN = {
    "generate": lambda args, _: child_generate(Path(args.data), paper_of(args)),
    "learn": lambda args, _: child_learn(Path(args.data), paper_of(args)),
    "mlr": lambda args, isa: child_mlr(Path(args.data), paper_of(args), isa or None),
    "sklearn": lambda args, threads: child_sklearn(
        Path(args.data), paper_of(args), int(threads) if threads else None
    ),
    "scan-mlr": scan_child(child_scan_mlr),
    "scan-faiss": scan_child(child_scan_faiss),
}


# --------------------------------------------------------------------------------------------
# parent: spawns the children, pools their latencies, checks agreement, prints the tables


@dataclass
class Row(RepeatedRuns):
    """One engine configuration and its repeated runs."""

    key: str
    engine: str
    config: str
    runs: list = field(default_factory=list)  # ChildRun
    latency_key: str = "latencies_s"
    note: str = ""

    def progress(self, run) -> str:
        p50 = percentile(run.result[self.latency_key], 50) * 1e3
        p99 = percentile(run.result[self.latency_key], 99) * 1e3
        return f"p50 {p50:.3f} ms, p99 {p99:.3f} ms"

    @property
    def failed(self) -> bool:
        return not self.runs or not all(r.ok for r in self.runs)

    def latencies(self, key: str | None = None) -> list:
        """Every query's latency over every successful run, in seconds."""
        return [v for r in self.good for v in r.result.get(key or self.latency_key, [])]

    def quantile_ms(self, q: float, key: str | None = None) -> float | None:
        values = self.latencies(key)
        return percentile(values, q) * 1e3 if values else None

    def run_p50s_ms(self, key: str | None = None) -> list:
        return [
            percentile(r.result[key or self.latency_key], 50) * 1e3
            for r in self.good
            if r.result.get(key or self.latency_key)
        ]



def python_child(kind: str, folder: Path | None, quick: bool) -> list:
    return child_argv(__file__, kind, folder, quick)


def missing_module(name: str) -> str | None:
    import importlib.util

    return None if importlib.util.find_spec(name) else f"skipped: {name} is not installed"


def agreement_fraction(a: list, b: list) -> float:
    return sum(x == y for x, y in zip(a, b)) / max(len(a), 1)


def agreement(reference: Row, others: list) -> list:
    """For each engine (the reference's own later runs included) and each metric it reports:
    the smallest fraction, over its runs, of queries on which it picked the same stored
    sample as the reference's first run."""
    if not reference.good:
        return []
    ref = reference.good[0].result["indices"]
    checks = []
    for row in [reference] + others:
        runs = row.good[1:] if row is reference else row.good
        for metric in METRICS:
            picked = [r.result["indices"][metric] for r in runs if metric in r.result["indices"]]
            if metric not in ref or not picked:
                continue
            worst = min(agreement_fraction(ref[metric], p) for p in picked)
            checks.append(
                {
                    "engine": row.key if row is not reference else f"{row.key} (runs 2-)",
                    "reference": f"{reference.key} (run 1)",
                    "metric": metric,
                    "fraction": worst,
                    "passed": worst >= AGREEMENT_MIN,
                }
            )
    return checks


def paper_table(rows: list, mlr_p50: float | None) -> str:
    lines = [
        "| engine | configuration | threads (CPU/wall) | p50 ms | p99 ms | mean ms "
        + "| per-run p50 ms | queries | setup s (untimed) | p50 / mlr p50 |",
        "|---|---|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for row in rows:
        p50, p99 = row.quantile_ms(50), row.quantile_ms(99)
        values = row.latencies()
        mean = statistics.fmean(values) * 1e3 if values else None
        per_run = ", ".join(f"{v:.3f}" for v in row.run_p50s_ms()) or "—"
        config = row.config + (f"; {row.note}" if row.note else "")
        if row.failed and row.runs:
            config += f"; FAILED: {row.runs[-1].error[:100]}"
        first = row.good[0].result if row.good else {}
        threads = first.get("threads")
        cpu = row.median_of("cpu_per_wall")
        busy = f"{threads if threads else '—'}" + (f" ({cpu:.1f})" if cpu is not None else "")
        lines.append(
            f"| {row.engine} | {config} | {busy} | {fmt(p50, '.3f')} | {fmt(p99, '.3f')} | "
            f"{fmt(mean, '.3f')} | {per_run} | {len(values)} | "
            f"{fmt(row.median_of('setup_seconds'), '.2f')} | "
            f"{fmt(p50 / mlr_p50 if (p50 and mlr_p50) else None, '.1f', 'x')} |"
        )
    return "\n".join(lines)


def run_paper(
    args, engines, folder: Path, binaries: dict, seed_setups: list, bandwidth: Bandwidth
) -> dict:
    spec, _ = workloads(args.quick)
    workload = spec.workload
    log(
        f"paper: t = {workload.t} stored samples of d = {workload.height} x {workload.width} = "
        f"{workload.d} uint8 ({workload.input_bytes / MB:.1f} MB), n = {workload.n_components}, "
        f"{spec.queries} queries ({spec.stored_queries} stored frames, {spec.noisy_queries} "
        f"with noise of std {spec.noise_std:g}), {args.repeats} repeats"
    )
    gen = run_child(python_child("generate", folder, args.quick))
    if not gen.ok:
        raise SystemExit(f"recognize_bench: data generation failed: {gen.error}")
    log(f"generated in {gen.wall_seconds:.1f} s")
    learned = run_child(python_child("learn", folder, args.quick))
    if not learned.ok:
        raise SystemExit(f"recognize_bench: learning the eigenspace failed: {learned.error}")
    info = learned.result
    log(
        f"learned in {info['learn_seconds']:.2f} s; OpenCV XML {info['opencv_xml_bytes'] / MB:.0f} MB"
    )
    active = info["cpu_info"]["active"]

    rows: list = []
    mlr_row = None
    if "mlr" in engines:
        mlr_row = Row(
            "mlr", "mlr", f"recognize(x).output, {active} kernels, {info['mlr_threads']} threads"
        )
        rows.append(mlr_row.measure(python_child("mlr", folder, args.quick), args.repeats))
    if "mlr-avx2" in engines:
        if "avx2" not in info["cpu_info"]["supported"]:
            log("mlr-avx2 skipped: this CPU has no AVX2")
        else:
            row = Row("mlr-avx2", "mlr", 'recognize(x).output, set_max_isa("avx2")')
            rows.append(row.measure(python_child("mlr:avx2", folder, args.quick), args.repeats))
    for i, blas_folder in enumerate(seed_setups):
        row = Row("cv" if i == 0 else f"cv-{i + 1}", "seed: cv::PCA + cv::Mat loop (C++)", "")
        argv = [str(binaries[SEED_TARGET])]
        argv += [str(folder / name) for name in ("model.xml", "samples.npy", "outputs.npy")]
        argv += [str(folder / "queries.npy"), str(spec.warmup)]
        row.measure(argv, args.repeats, with_library_path(blas_folder))
        row.config = "pca.project of the query + per-sample cv::Mat metrics"
        if row.good:
            first = row.good[0].result
            row.config = (
                f"OpenCV {first['opencv_version']}, {row.config}, "
                f"{blas_label(first.get('blas_libraries', []), blas_folder)}"
            )
        rows.append(row)
    why = missing_module("sklearn") if {"sklearn", "sklearn-1blas"} & set(engines) else None
    if why:
        log(f"sklearn {why}")
    # its BLAS threads as they come, then limited to one (a single small product each)
    for key, suffix, threads in (("sklearn", "", "default"), ("sklearn-1blas", ":1", "1")):
        if key in engines:
            row = Row(
                key,
                "scikit-learn",
                'PCA(svd_solver="arpack").transform(x[None]) + NearestNeighbors(1).kneighbors, '
                f"BLAS threads {threads}",
            )
            if why:
                row.note = why
            else:
                row.measure(python_child(f"sklearn{suffix}", folder, args.quick), args.repeats)
                if row.good:
                    row.config += f" ({row.good[0].result['neighbours_algorithm']})"
            rows.append(row)

    mlr_p50 = mlr_row.quantile_ms(50) if mlr_row else None
    checks = agreement(mlr_row, [r for r in rows if r is not mlr_row and r.runs]) if mlr_row else []
    sources = gen.result["sources"]
    noisy = gen.result["noisy"]
    accuracy = {}
    for row in rows:
        if row.good and "msd" in row.good[0].result["indices"]:
            found = row.good[0].result["indices"]["msd"]
            for kind, want in (("stored", False), ("noisy", True)):
                picks = [f == s for f, s, n in zip(found, sources, noisy) if n == want]
                accuracy.setdefault(row.key, {})[kind] = sum(picks) / max(len(picks), 1)

    goals = []
    if mlr_p50 is not None:
        goals.append(
            {
                "goal": f"mlr p50 <= {GOAL_P50_MS:g} ms (uint8 image -> command)",
                "value": mlr_p50,
                "display": f"{mlr_p50:.3f} ms",
                "passed": mlr_p50 <= GOAL_P50_MS,
            }
        )
        seed_rows = [r for r in rows if r.key.startswith("cv") and r.good]
        if seed_rows:
            fastest = min(seed_rows, key=lambda r: r.quantile_ms(50))
            ratio = fastest.quantile_ms(50) / mlr_p50
            goals.append(
                {
                    "goal": f"mlr p50 >= {GOAL_VS_SEED:g}x faster than the seed's approach "
                    f"({fastest.key})",
                    "value": ratio,
                    "display": f"{ratio:.1f}x",
                    "passed": ratio >= GOAL_VS_SEED,
                }
            )

    print(
        f"## mlr recognition benchmark, part 1: {workload.name} workload, t = {workload.t} "
        f"stored uint8 images of d = {workload.height} x {workload.width} = {workload.d}, "
        f"n = {workload.n_components}, {spec.n_commands} commands\n"
    )
    print(
        f"Per-query latency from a uint8 image to the recorded command, over {spec.queries} "
        f"queries ({spec.stored_queries} stored frames, {spec.noisy_queries} with Gaussian noise "
        f"of std {spec.noise_std:g}) x {args.repeats} runs, each run a fresh process after "
        f"{spec.warmup} untimed queries.\n"
    )
    print(paper_table(rows, mlr_p50))
    print()
    if mlr_row and mlr_row.good:
        print(f"mlr's answers: {mlr_row.good[0].result['reasons']} (reason per query, first run)")
    projection_rates = {}
    for row in rows:
        part, total = row.quantile_ms(50, "part_latencies_s"), row.quantile_ms(50)
        if part is None or total is None:
            continue
        what, rest = TIME_SPLITS[row.key.split("-")[0]]
        print(
            f"where the time goes ({row.key}): {what}: p50 {part:.3f} ms; {rest}: "
            f"about {total - part:.3f} ms (p50 minus p50)"
        )
        if row.engine == "mlr" and total > part:
            # a lower bound on the projection's read rate: the rest also holds the Python call
            threads = row.good[0].result.get("threads")
            rate = projection_read_bytes(workload) / ((total - part) * 1e-3)
            same = bandwidth.best(eigenvector_bytes(workload), threads)
            big = bandwidth.best(GiB, threads)
            projection_rates[row.key] = rate
            print(
                f"projection read rate ({row.key}): the eigenvectors ({eigenvector_bytes(workload) / MB:.1f}"
                f" MB float32) and the image in about {total - part:.3f} ms: at least "
                f"{rate / 1e9:.1f} GB/s = {rate / same:.0%} of the same-size read bandwidth, "
                f"{rate / big:.0%} of main memory's ({bandwidth.threads_used(threads)} threads)"
            )
    for key, acc in accuracy.items():
        print(
            f"msd match is the query's source frame ({key}): stored {acc['stored']:.1%}, "
            f"noisy {acc['noisy']:.1%}"
        )
    print_checks(checks, goals, args.quick, "the paper workload")
    return {
        "workload": {
            "name": workload.name,
            "t": workload.t,
            "height": workload.height,
            "width": workload.width,
            "d": workload.d,
            "n_components": workload.n_components,
            "seed": workload.seed,
            "queries": spec.queries,
            "stored_queries": spec.stored_queries,
            "noisy_queries": spec.noisy_queries,
            "noise_std": spec.noise_std,
            "n_commands": spec.n_commands,
            "warmup": spec.warmup,
        },
        "eigenspace": info,
        "query_sources": sources,
        "query_noisy": noisy,
        "rows": [row_json(row) for row in rows],
        "accuracy": accuracy,
        "projection_read_bytes_per_s": projection_rates,
        "agreement": checks,
        "goals": goals,
        "failed": [row.key for row in rows if row.runs and row.failed],
    }


@dataclass
class ScanLine:
    """One line of the scale table: an engine's scan (or faiss's two scans) at one N."""

    size: int
    engine: str
    what: str
    threads: int | None
    cpu_per_wall: float | None
    p50_ms: float | None
    p99_ms: float | None
    scanned_bytes: int  # read per query
    working_set_bytes: int  # the stored data one scan reads, for the same-size bandwidth

    @property
    def bytes_per_s(self) -> float | None:
        return self.scanned_bytes / (self.p50_ms * 1e-3) if self.p50_ms else None


class Bandwidth:
    """The read bandwidth measured by mlr_read_bandwidth, looked up by working set and threads."""

    def __init__(self, result: dict):
        self.result = result
        self.thread_counts = sorted({r["threads"] for r in result["results"]})

    def best(self, size_bytes: int, threads: int | None) -> float | None:
        """The best rate at the working set nearest size_bytes, on the most threads measured
        that do not exceed `threads` (one where the engine's count is unknown)."""
        usable = [r for r in self.result["results"] if r["threads"] <= max(threads or 1, 1)]
        if not usable:
            return None
        nearest = min(usable, key=lambda r: abs(r["bytes"] - size_bytes))["bytes"]
        same = [r for r in usable if r["bytes"] == nearest]
        return max(same, key=lambda r: r["threads"])["best_bytes_per_s"]

    def threads_used(self, threads: int | None) -> int:
        return max(t for t in self.thread_counts if t <= max(threads or 1, 1))

    def table(self, labels: dict) -> str:
        """One line per working set measured, named by `labels` (what -> bytes)."""
        counts = self.thread_counts
        lines = [
            "| working set | "
            + " | ".join(f"{t} thread{'s' * (t > 1)}, GB/s" for t in counts)
            + " |",
            "|---|" + "---:|" * len(counts),
        ]
        for size_bytes in sorted({r["bytes"] for r in self.result["results"]}, reverse=True):
            cells = []
            for t in counts:
                found = [
                    r["best_bytes_per_s"]
                    for r in self.result["results"]
                    if r["bytes"] == size_bytes and r["threads"] == t
                ]
                cells.append(f"{found[0] / 1e9:.1f}" if found else "—")
            names = [name for name, b in labels.items() if abs(b - size_bytes) < 4096]
            names = names or (["main memory"] if size_bytes == GiB else [])
            label = "1 GiB" if size_bytes == GiB else f"{size_bytes / MB:.1f} MB"
            label += f" ({'; '.join(names)})" if names else ""
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        return "\n".join(lines)


def measure_bandwidth(binary: Path, working_sets: list) -> Bandwidth:
    """Runs mlr_read_bandwidth at 1 GiB and each working set, on 1 and 2 threads."""
    cpus = os.cpu_count() or 1
    thread_counts = sorted({1, min(2, cpus)})
    sizes = [GiB] + sorted(set(working_sets), reverse=True)
    log(
        f"read bandwidth: {', '.join(f'{s / MB:.1f} MB' for s in sizes)} on {thread_counts} threads"
    )
    argv = [str(binary), "--threads", ",".join(map(str, thread_counts))] + [str(s) for s in sizes]
    run = run_child(argv)
    if not run.ok:
        raise SystemExit(f"recognize_bench: measuring the read bandwidth failed: {run.error}")
    for r in run.result["results"]:
        log(
            f"read bandwidth {r['bytes'] / MB:.1f} MB, {r['threads']} threads: "
            f"{r['best_bytes_per_s'] / 1e9:.1f} GB/s"
        )
    return Bandwidth(run.result)


def scan_lines(size: int, rows: list, scan_bytes: int, mlr_bytes: int) -> list:
    """The table lines of one N: one per mlr row, three per faiss row (L2, IP, their sum).
    mlr's rows count what its scan really reads: the coordinates and, interleaved with
    them, three norms a sample (N x (n + 3) x 4 bytes)."""
    lines = []
    for row in rows:
        first = row.good[0].result if row.good else {}
        threads = first.get("threads")
        note = (f"; {row.note}" if row.note else "") + (
            f"; FAILED: {row.runs[-1].error[:100]}" if row.failed and row.runs else ""
        )
        if row.engine == "mlr":
            cpu = row.median_of("cpu_per_wall")
            lines.append(
                ScanLine(
                    size,
                    row.key,
                    row.config + note,
                    threads,
                    cpu,
                    row.quantile_ms(50),
                    row.quantile_ms(99),
                    mlr_bytes,
                    scan_bytes,
                )
            )
            continue
        cpu = first.get("cpu_per_wall", {})
        for key, what in (
            ("l2_latencies_s", "IndexFlatL2.search(w, k=1): msd only"),
            ("ip_latencies_s", "IndexFlatIP.search(w, k=1): dot product only"),
        ):
            lines.append(
                ScanLine(
                    size,
                    row.key,
                    what + note,
                    threads,
                    cpu.get(key[:2]),
                    row.quantile_ms(50, key),
                    row.quantile_ms(99, key),
                    scan_bytes,
                    scan_bytes,
                )
            )
        sums = [
            a + b
            for r in row.good
            for a, b in zip(r.result["l2_latencies_s"], r.result["ip_latencies_s"])
        ]
        lines.append(
            ScanLine(
                size,
                row.key,
                "L2 + IP: both scans, per-query sum" + note,
                threads,
                None,
                percentile(sums, 50) * 1e3 if sums else None,
                percentile(sums, 99) * 1e3 if sums else None,
                2 * scan_bytes,
                scan_bytes,
            )
        )
    return lines


def scale_table(lines: list, bandwidth: Bandwidth) -> str:
    out = [
        "| N | engine | one query | threads (CPU/wall) | p50 ms | p99 ms | MB read | GB/s at p50 "
        + "| of 1 GiB read bw | of same-size read bw | p50 / mlr p50 |",
        "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for line in lines:
        mlr_p50 = next(
            (x.p50_ms for x in lines if x.size == line.size and x.engine.startswith("mlr@")), None
        )
        rate = line.bytes_per_s
        big = bandwidth.best(GiB, line.threads)
        same = bandwidth.best(line.working_set_bytes, line.threads)
        busy = f" ({line.cpu_per_wall:.1f})" if line.cpu_per_wall is not None else ""
        ratio = line.p50_ms / mlr_p50 if (line.p50_ms and mlr_p50) else None
        out.append(
            f"| {count(line.size)} | {line.engine.split('@')[0]} | {line.what} | "
            f"{line.threads if line.threads else '—'}{busy} | {fmt(line.p50_ms, '.3f')} | "
            f"{fmt(line.p99_ms, '.3f')} | {line.scanned_bytes / MB:.1f} | "
            f"{fmt(rate and rate / 1e9, '.1f')} | "
            f"{fmt(rate and big and 100 * rate / big, '.0f', '%')} | "
            f"{fmt(rate and same and 100 * rate / same, '.0f', '%')} | "
            f"{fmt(ratio, '.2f', 'x')} |"
        )
    return "\n".join(out)


def scan_bytes_of(spec: ScaleWorkload) -> dict:
    return {size: size * spec.n_components * 4 for size in spec.sizes}


def mlr_scan_bytes_of(spec: ScaleWorkload) -> dict:
    """What mlr's scan streams: each block of 16 samples holds n coordinate rows and
    three norm rows (|w|^2, |w / Lambda|^2, 1 / |w|)."""
    return {size: size * (spec.n_components + 3) * 4 for size in spec.sizes}


def run_scale(args, engines, bandwidth: Bandwidth) -> dict:
    _, spec = workloads(args.quick)
    scan_bytes = scan_bytes_of(spec)
    mlr_bytes = mlr_scan_bytes_of(spec)
    faiss_missing = missing_module("faiss") if "faiss" in engines else None
    if faiss_missing:
        log(f"faiss {faiss_missing} (pip install faiss-cpu)")

    lines, checks, goals, report_rows = [], [], [], []
    for size in spec.sizes:
        log(f"scale: N = {size}, n = {spec.n_components} ({scan_bytes[size] / MB:.1f} MB)")
        rows = []
        mlr_row = None
        if "mlr" in engines:
            mlr_row = Row(f"mlr@{size}", "mlr", "recognize_projected(w): 4 metrics, one pass")
            rows.append(
                mlr_row.measure(python_child(f"scan-mlr:{size}", None, args.quick), args.repeats)
            )
        if "mlr-1thread" in engines:
            row = Row(f"mlr-1thread@{size}", "mlr", "the same, set_num_threads(1)")
            rows.append(
                row.measure(python_child(f"scan-mlr:{size}:1", None, args.quick), args.repeats)
            )
        # faiss splits its work over queries: for a single query one thread can be faster
        faiss_rows = []
        for key, suffix in (("faiss", ""), ("faiss-1thread", ":1")):
            if key not in engines:
                continue
            row = Row(f"{key}@{size}", "faiss", "", latency_key="l2_latencies_s")
            if faiss_missing:
                row.note = faiss_missing + " (pip install faiss-cpu)"
            else:
                argv = python_child(f"scan-faiss:{size}{suffix}", None, args.quick)
                row.measure(argv, args.repeats)
            faiss_rows.append(row)
        rows += faiss_rows
        these = scan_lines(size, rows, scan_bytes[size], mlr_bytes[size])
        lines += these
        report_rows += [{**row_json(row), "N": size} for row in rows]

        if mlr_row:
            checks += agreement(mlr_row, [r for r in rows if r is not mlr_row and r.good])
        for row in faiss_rows:
            if not row.good:
                continue
            worst = min(r.result["ip_brute_force_agreement"] for r in row.good)
            checks.append(
                {
                    "engine": row.key,
                    "reference": "numpy argmax(P @ w), first 10 queries",
                    "metric": "inner product",
                    "fraction": worst,
                    "passed": worst >= AGREEMENT_MIN,
                }
            )
        mlr_line = next((x for x in these if x.engine == f"mlr@{size}"), None)
        if mlr_line and mlr_line.bytes_per_s:
            big = bandwidth.best(GiB, mlr_line.threads)
            used = bandwidth.threads_used(mlr_line.threads)
            fraction = mlr_line.bytes_per_s / big
            goals.append(
                {
                    "goal": f"N = {count(size)}: mlr's scan >= {GOAL_BANDWIDTH_FRACTION:.0%} of the "
                    f"1 GiB read bandwidth ({big / 1e9:.1f} GB/s, {used} threads)",
                    "value": fraction,
                    "display": f"{mlr_line.bytes_per_s / 1e9:.1f} GB/s = {fraction:.0%}",
                    "passed": fraction >= GOAL_BANDWIDTH_FRACTION,
                }
            )
        # against faiss's faster configuration
        sums = [x for x in these if x.what.startswith("L2 + IP") and x.p50_ms]
        both = min(sums, key=lambda x: x.p50_ms) if sums else None
        if mlr_line and mlr_line.p50_ms and both:
            goals.append(
                {
                    "goal": f"N = {count(size)}: mlr (all four metrics) faster than faiss L2 + IP "
                    f"({both.engine.split('@')[0]})",
                    "value": both.p50_ms / mlr_line.p50_ms,
                    "display": f"p50 {mlr_line.p50_ms:.3f} ms vs {both.p50_ms:.3f} ms "
                    f"({both.p50_ms / mlr_line.p50_ms:.1f}x)",
                    "passed": mlr_line.p50_ms < both.p50_ms,
                }
            )

    print(
        f"## mlr recognition benchmark, part 2: scale, N stored float32 projections of "
        f"n = {spec.n_components}, N = {', '.join(count(s) for s in spec.sizes)}\n"
    )
    print(
        f"Per-query latency of one projected query against N stored samples, over "
        f"{spec.queries} queries ({spec.near_fraction:.0%} near a stored sample) x "
        f"{args.repeats} runs, each a fresh process after {spec.warmup} untimed queries. "
        "GB/s = bytes read (faiss: N x n x 4 per scan; mlr: N x (n + 3) x 4, its norms ride along) / p50, compared with the read bandwidth "
        "above on the row's own thread count (CPU/wall: cores kept busy over the timed "
        "loop).\n"
    )
    print(scale_table(lines, bandwidth))
    print()
    print_checks(checks, goals, args.quick, "N = 10^5 and 10^6")
    return {
        "workload": {
            "sizes": list(spec.sizes),
            "n_components": spec.n_components,
            "queries": spec.queries,
            "near_fraction": spec.near_fraction,
            "warmup": spec.warmup,
            "seed": spec.seed,
        },
        "lines": [{**line.__dict__, "bytes_per_s": line.bytes_per_s} for line in lines],
        "rows": report_rows,
        "agreement": checks,
        "goals": goals,
        "failed": [r["key"] for r in report_rows if r["failed"]],
    }


def print_checks(checks: list, goals: list, quick: bool, goals_for: str) -> None:
    for check in checks:
        print(
            f"agreement: {check['engine']} vs {check['reference']}, {check['metric']}: same "
            f"stored sample on {check['fraction']:.2%} of queries (>= {AGREEMENT_MIN:.0%}): "
            f"{'PASS' if check['passed'] else 'FAIL'}"
        )
    for goal in goals:
        print(f"goal: {goal['goal']}: {goal['display']}: {'PASS' if goal['passed'] else 'FAIL'}")
    if quick:
        print(f"(quick workload: the goals are set for {goals_for}; read these as a smoke run)")
    print()


def row_json(row: Row) -> dict:
    return {
        "key": row.key,
        "engine": row.engine,
        "configuration": row.config,
        "note": row.note,
        "p50_ms": row.quantile_ms(50),
        "p99_ms": row.quantile_ms(99),
        "per_run_p50_ms": row.run_p50s_ms(),
        "failed": bool(row.runs) and row.failed,
        "runs": [
            {
                "ok": r.ok,
                "wall_seconds": r.wall_seconds,
                "peak_rss_bytes": r.peak_rss_bytes,
                "error": r.error,
                **r.result,
            }
            for r in row.runs
        ],
    }


def run_benchmark(args: argparse.Namespace) -> int:
    engines, parts = args.engines, args.parts
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3
    session = Session()

    targets = []
    if "paper" in parts and "cv" in engines and not args.seed_binary:
        targets.append(SEED_TARGET)
    if not args.bandwidth_binary:
        targets.append(BANDWIDTH_TARGET)
    binaries = build_targets(args.build_dir, targets) if targets else {}
    if args.seed_binary:
        binaries[SEED_TARGET] = Path(args.seed_binary)
    if args.bandwidth_binary:
        binaries[BANDWIDTH_TARGET] = Path(args.bandwidth_binary)
    seed_setups = []
    if "paper" in parts and "cv" in engines:
        seed_setups = seed_blas_setups(
            args.seed_blas or ["auto"], args.build_dir, not args.no_fetch_openblas
        )

    # the read bandwidth at every working set the parts read, measured once, first
    paper, scale = workloads(args.quick)
    labels = {}
    if "paper" in parts:
        labels["the paper's eigenvectors, n x d float32"] = eigenvector_bytes(paper.workload)
    if "scale" in parts:
        labels.update({f"one scan of N = {count(s)}": b for s, b in scan_bytes_of(scale).items()})
    bandwidth = measure_bandwidth(binaries[BANDWIDTH_TARGET], list(labels.values()))
    print(
        "## This machine's memory read bandwidth\n\n"
        f"mlr_read_bandwidth: a sum over each working set ({bandwidth.result['kernel']} loads), its "
        f"slices split between the threads, best of {bandwidth.result['repeats']} runs "
        "(a working set that fits a cache is summed several times a run).\n"
    )
    print(bandwidth.table(labels))
    print()

    report: dict = {
        "repeats": args.repeats,
        "quick": args.quick,
        "read_bandwidth": bandwidth.result,
    }
    tmp = Path(tempfile.mkdtemp(prefix="mlr-recognize-bench-"))
    try:
        if "paper" in parts:
            report["paper"] = run_paper(args, engines, tmp, binaries, seed_setups, bandwidth)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if "scale" in parts:
        report["scale"] = run_scale(args, engines, bandwidth)

    cpu_info = None
    if "paper" in report:
        cpu_info = report["paper"]["eigenspace"]["cpu_info"]
    elif "scale" in report:
        runs = [run for row in report["scale"]["rows"] for run in row["runs"]]
        cpu_info = next((run["cpu_info"] for run in runs if "cpu_info" in run), None)
    machine = machine_info(cpu_info)
    print(
        f"machine: {machine['cpu_model']}, {machine['logical_cpus']} logical CPUs; mlr.cpu_info() = {cpu_info}"
    )
    report["machine"] = machine
    session.write_report(args.json, report)

    failed = [key for part in PARTS if part in report for key in report[part]["failed"]]
    disagree = [
        f"{c['engine']}/{c['metric']}"
        for part in PARTS
        if part in report
        for c in report[part]["agreement"]
        if not c["passed"]
    ]
    if failed:
        log(f"failed: {', '.join(failed)}")
    if disagree:
        log(f"engines disagree: {', '.join(disagree)}")
    return 1 if failed or disagree else 0


def main(argv: list | None = None) -> int:
    parser = bench_parser(
        __doc__,
        "recognize.json",
        "a small smoke run: t = 200 of 160 x 120 and 60 queries; N = 10^4",
        repeats_default=None,
        repeats_help="runs per engine (default 3; 1 with --quick)",
    )
    parser.add_argument(
        "--parts",
        type=comma_separated(PARTS),
        default=",".join(PARTS),
        help="comma-separated subset of paper,scale (default both)",
    )
    parser.add_argument(
        "--engines",
        type=comma_separated(ENGINES),
        default=",".join(ENGINES),
        help=f"comma-separated subset of {','.join(ENGINES)} (default all; mlr-avx2, cv and "
        "sklearn(-1blas) run in the paper part, mlr-1thread and faiss(-1thread) in the scale "
        "part, "
        "mlr in both)",
    )
    add_seed_options(parser, SEED_TARGET)
    parser.add_argument(
        "--bandwidth-binary",
        default=None,
        help=f"use this {BANDWIDTH_TARGET} instead of building one",
    )
    return bench_main(parser, run_benchmark, CHILDREN, argv)


if __name__ == "__main__":
    sys.exit(main())

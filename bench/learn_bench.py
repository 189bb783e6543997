#!/usr/bin/env python3
"""Learning benchmark: mlr.learn (exact, randomized, auto) against the seed's cv::PCA and
scikit-learn's PCA.

Runs the paper's workload (t = 600 uint8 samples of 900 x 700 values, 5 components) once per
engine and repeat, each in a fresh child process so that its peak memory is its own. A second
table compares the methods: passes over the data, certified bound, eigenvalues against mlr's
exact ones, and multiply-adds a second against this machine's AVX2 integer peak
(bench/cpp/madd_peak.cpp).

    python bench/learn_bench.py             # the paper's workload: about 8 minutes on 2 cores
    python bench/learn_bench.py --quick     # t = 200 samples of 160 x 120: about 20 seconds

Prints a markdown table to stdout, progress to stderr, and writes every measurement as JSON
(--json, default bench/results/learn.json). Exits 1 when a run failed or the engines disagree;
a missed speed or memory goal is printed as FAIL but is not an error (this is a benchmark).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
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
    run_child,
    seed_blas_setups,
    set_log_name,
    with_library_path,
)

set_log_name("learn_bench")
SEED_TARGET = "mlr_seed_pca_learn"
PEAK_TARGET = "mlr_madd_peak"  # AVX2 vpmaddwd + vpaddd from registers: the integer products' ceiling

# the goals this benchmark checks (bench/README.md says where they come from)
GOAL_VS_SEED = 10.0  # mlr at least this many times faster than cv::PCA
GOAL_VS_SKLEARN = 4.0  # ... and than scikit-learn's fastest solver
GOAL_MEMORY_X_INPUT = 1.5  # peak RSS <= this x the uint8 input + t^2 doubles
AGREEMENT_RTOL = 1e-3  # top singular values, relative, between any two engines

SKLEARN_SOLVERS = ("auto", "full", "randomized", "arpack", "covariance_eigh")
ENGINES = ("mlr", "mlr-avx2", "mlr-randomized", "mlr-auto", "cv", "sklearn")
GOAL_RANDOMIZED_S = 0.5  # mlr's randomized method on the paper workload, at most
GOAL_RANDOMIZED_AGREEMENT = 1e-6  # its eigenvalues against mlr's exact ones, relative, at most
RANDOMIZED_TOLERANCE = 1e-6  # what it is asked to certify


# --------------------------------------------------------------------------------------------
# children: each runs in its own process, prints one JSON line on stdout and exits


def _load(path: str):
    import numpy as np

    start = time.perf_counter()
    X = np.load(path, mmap_mode=None)  # really in memory: the "uint8 input" of the memory goal
    return X, time.perf_counter() - start


def child_load_only(path: str) -> dict:
    """The memory floor: interpreter, numpy, mlr and the data, no learning."""
    import mlr

    X, load_s = _load(path)
    return {"load_seconds": load_s, "shape": list(X.shape), "cpu_info": mlr.cpu_info()}


def child_mlr(path: str, workload: Workload, max_isa: str | None, method: str = "exact") -> dict:
    import mlr

    if max_isa is not None:
        mlr._core.set_max_isa(max_isa)
    X, load_s = _load(path)
    start = time.perf_counter()
    space, report = mlr.learn(X, n_components=workload.n_components, method=method,
                              tolerance=RANDOMIZED_TOLERANCE, return_report=True)
    seconds = time.perf_counter() - start
    return {
        "seconds": seconds,
        "load_seconds": load_s,
        "report": report,
        "eigenvalues": [float(v) for v in space.eigenvalues],
        "singular_values": [float(v) for v in space.singular_values],
        "cpu_info": mlr.cpu_info(),
        "mlr_version": mlr.__version__,
    }


def child_sklearn(path: str, workload: Workload, solver: str, blas_threads: int | None) -> dict:
    import numpy as np
    import sklearn
    from sklearn.decomposition import PCA
    from threadpoolctl import threadpool_info, threadpool_limits

    X, load_s = _load(path)
    pca = PCA(n_components=workload.n_components, svd_solver=solver, random_state=0)
    with threadpool_limits(limits=blas_threads, user_api="blas"):
        start = time.perf_counter()
        pca.fit(X)
        seconds = time.perf_counter() - start
    return {
        "seconds": seconds,
        "load_seconds": load_s,
        "singular_values": [float(v) for v in pca.singular_values_],
        "solver": solver,
        "blas_threads_limit": blas_threads,
        "resolved_solver": getattr(pca, "_fit_svd_solver", solver),
        "sklearn_version": sklearn.__version__,
        "numpy_version": np.__version__,
        "blas": [
            {k: info.get(k) for k in ("internal_api", "version", "num_threads", "architecture")}
            for info in threadpool_info()
        ],
    }


def workload_of(args: argparse.Namespace) -> Workload:
    return QUICK if args.quick else PAPER


def sklearn_child(args: argparse.Namespace, params: str) -> dict:
    solver, *threads = params.split(":")  # "SOLVER" or "SOLVER:BLAS_THREADS"
    return child_sklearn(args.data, workload_of(args), solver, int(threads[0]) if threads else None)


# --child KIND[:PARAMS]: "mlr" or "mlr:ISA", "sklearn:SOLVER[:BLAS_THREADS]"
CHILDREN = {
    "generate": lambda args, _: generate_samples(args.data, workload_of(args)),
    "load-only": lambda args, _: child_load_only(args.data),
    "mlr": lambda args, isa: child_mlr(args.data, workload_of(args), isa or None),
    "mlr-method": lambda args, method: child_mlr(args.data, workload_of(args), None, method),
    "sklearn": sklearn_child,
}


# --------------------------------------------------------------------------------------------
# parent: spawns the children and measures them; it never holds the data itself, because a
# child's ru_maxrss starts from its parent's high-water mark (fork/vfork before exec)


def python_child(kind: str, data: str, workload: Workload) -> list[str]:
    return child_argv(__file__, kind, data, quick=workload is QUICK)


@dataclass
class Row(RepeatedRuns):
    """One engine configuration and its repeated runs."""

    key: str
    engine: str
    config: str
    runs: list  # ChildRun
    timed: bool = True
    note: str = ""

    @property
    def median_s(self) -> float | None:
        return self.median_of("seconds")

    @property
    def peak_rss_bytes(self) -> int | None:
        return max((r.peak_rss_bytes for r in self.good), default=None)

    def progress(self, run) -> str:
        seconds = run.result.get("seconds")
        timing = f"{seconds:.3f} s, " if seconds is not None else ""
        return f"{timing}peak RSS {run.peak_rss_bytes / MB:.0f} MB"


def normalise_seed(workload: Workload):
    """cv::PCA reports covariance eigenvalues (Lambda^2 / t): turn them into Lambda."""

    def fix(result: dict) -> None:
        result["seconds"] = result["pca_seconds"]
        result["singular_values"] = [
            (max(v, 0.0) * workload.t) ** 0.5 for v in result["eigenvalues"]
        ]

    return fix


def relative_difference(a: list, b: list) -> float:
    return max(abs(x - y) / max(abs(x), abs(y), 1e-300) for x, y in zip(a, b))


def agreement(rows: list) -> dict:
    """The largest relative difference of the top singular values between any two runs."""
    labelled = [
        (f"{row.key}#{i + 1}", run.result["singular_values"])
        for row in rows
        for i, run in enumerate(row.good)
        if "singular_values" in run.result
    ]
    worst = (0.0, "", "")
    for i, (name_a, a) in enumerate(labelled):
        for name_b, b in labelled[i + 1 :]:
            diff = relative_difference(a, b)
            if diff >= worst[0]:
                worst = (diff, name_a, name_b)
    return {
        "max_relative_difference": worst[0],
        "between": [worst[1], worst[2]],
        "runs_compared": len(labelled),
        "tolerance": AGREEMENT_RTOL,
        "passed": len(labelled) >= 2 and worst[0] <= AGREEMENT_RTOL,
    }


def table(rows: list, workload: Workload, mlr_s: float | None) -> str:
    lines = [
        "| engine | configuration | median s | runs | peak RSS MB | RSS / input "
        "| time / mlr time |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        median = row.median_s if row.timed else None
        peak = row.peak_rss_bytes
        ratio = median / mlr_s if (median is not None and mlr_s) else None
        config = row.config + (f"; {row.note}" if row.note else "")
        if not row.good:
            config += f"; FAILED: {row.runs[-1].error[:100]}" if row.runs else "; not run"
        lines.append(
            f"| {row.engine} | {config} | {fmt(median, '.3f')} | {len(row.good)}/{len(row.runs)} | "
            f"{fmt(peak and peak / MB, '.0f')} | "
            f"{fmt(peak and peak / workload.input_bytes, '.2f')} | "
            f"{fmt(ratio, '.1f', 'x')} |"
        )
    return "\n".join(lines)


def measure_sklearn(data: str, workload: Workload, args: argparse.Namespace):
    """One trial per applicable solver, then the fastest also with one BLAS thread; the
    fastest of those gets fresh timed repeats."""
    trials: dict = {}  # configuration -> what its trial run found
    trial_rows: list[Row] = []

    def trial(name: str, kind: str) -> None:
        row = Row(f"sklearn:{name}", "", "", []).measure(python_child(kind, data, workload), 1)
        trial_rows.append(row)
        run = row.runs[0]
        if run.ok:
            trials[name] = {
                "kind": kind,
                "seconds": run.result["seconds"],
                "resolved": run.result["resolved_solver"],
                "peak_rss_bytes": run.peak_rss_bytes,
            }
        else:
            trials[name] = {"kind": kind, "failed": run.error, "peak_rss_bytes": run.peak_rss_bytes}

    for solver in args.sklearn_solvers:
        if solver == "covariance_eigh" and workload.d > workload.t:
            # it eigendecomposes the d x d feature covariance: O(d^3) work, d^2 doubles
            why = f"not applicable: needs a d x d covariance ({workload.d**2 * 8 / 1e9:.1f} GB)"
            trials[solver] = {"skipped": why}
            log(f"sklearn {solver} {why}")
        elif solver == trials.get("auto", {}).get("resolved"):
            trials[solver] = {"skipped": "what auto chose here: measured as auto"}
        else:
            trial(solver, f"sklearn:{solver}")
    timed = {name: v["seconds"] for name, v in trials.items() if "seconds" in v}
    if not timed:
        return Row("sklearn", "scikit-learn PCA", "every solver failed", []), trial_rows, trials
    # two BLAS pools (numpy's and scipy's OpenBLAS) can contend for few cores: try one thread
    best = min(timed, key=timed.get)
    trial(f"{best}, 1 BLAS thread", f"{trials[best]['kind']}:1")
    timed = {name: v["seconds"] for name, v in trials.items() if "seconds" in v}
    best = min(timed, key=timed.get)

    def shown(name: str) -> str:
        resolved = trials[name]["resolved"]
        solver = name.split(",")[0]
        return name if resolved == solver else name.replace(solver, f"{solver} -> {resolved}", 1)

    tried = ", ".join(f"{shown(n)} {t:.1f} s" for n, t in sorted(timed.items(), key=lambda i: i[1]))
    log(f"sklearn fastest: {shown(best)} ({tried})")
    row = Row(
        "sklearn", "scikit-learn PCA", f"svd_solver={shown(best)} (one trial each: {tried})", []
    )
    row.measure(
        python_child(trials[best]["kind"], data, workload), args.repeats, slow_run_s=args.slow_run_s
    )
    return row, trial_rows, trials


def measure_peak(args: argparse.Namespace) -> dict | None:
    """The AVX2 integer multiply-add peak of this machine on 1 and 2 threads (None without
    AVX2 or a compiler); mlr's products are reported as a fraction of it."""
    try:
        binary = build_targets(args.build_dir, [PEAK_TARGET])[PEAK_TARGET]
    except (OSError, subprocess.CalledProcessError) as error:
        log(f"{PEAK_TARGET} not built ({error}): no peak to compare with")
        return None
    run = run_child([str(binary), "--threads", "1,2", "--repeats", "5"])
    if not run.ok:
        log(f"{PEAK_TARGET} failed: {run.error}")
        return None
    best = {r["threads"]: r["best_macs_per_s"] for r in run.result["results"]}
    log(f"AVX2 vpmaddwd peak: {best.get(1, 0) / 1e9:.1f} G multiply-adds/s on 1 thread, "
        f"{best.get(2, 0) / 1e9:.1f} on 2")
    return {"kernel": run.result["kernel"], "macs_per_s": best}


def method_rows(rows: list, trials: list, peak: dict | None) -> list:
    """mlr's methods and scikit-learn's randomized solver: time, passes over the data, the
    eigenvalues' largest relative difference from mlr's exact ones (worst over the runs), and
    mlr's multiply-adds a second against the AVX2 peak on the cores used."""
    exact = next((row for row in rows if row.key == "mlr" and row.good), None)
    reference = [v * v for v in exact.good[0].result["singular_values"]] if exact else None
    out = []
    candidates = [row for row in rows if row.key.startswith("mlr")]
    candidates += [row for row in trials if row.key.startswith("sklearn:randomized")]
    for row in candidates:
        if not row.good:
            continue
        values = [[v * v for v in run.result["singular_values"]] for run in row.good]
        reports = [run.result.get("report") or {} for run in row.good]
        median = statistics.median(run.result["seconds"] for run in row.good)
        macs = reports[0].get("multiply_adds")
        top = (peak or {}).get("macs_per_s", {})
        top = top.get(2) or top.get("2")
        out.append({
            "key": row.key,
            "configuration": row.config or row.key,
            "median_s": median,
            "multiply_adds": macs,
            "of_peak": macs / median / top if (macs and top) else None,
            "runs": len(row.good),
            "method": reports[0].get("method", "scikit-learn randomized"),
            "passes": reports[0].get("passes"),
            "blocks": reports[0].get("blocks"),
            "bound": max((r.get("bound", 0.0) for r in reports), default=None) if reports[0] else None,
            "vs_exact": max(relative_difference(v, reference) for v in values) if reference else None,
            "peak_rss_bytes": row.peak_rss_bytes,
        })
    return out


def methods_table(methods: list, mlr_s: float | None) -> str:
    lines = [
        "| engine | method used | median s | vs exact time | passes over the data | blocks "
        "| certified bound | eigenvalues vs exact | multiply-adds | of the AVX2 peak | peak RSS MB |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m in methods:
        ratio = m["median_s"] / mlr_s if mlr_s else None
        lines.append(
            f"| {m['configuration']} | {m['method']} | {m['median_s']:.3f} | {fmt(ratio, '.2f', 'x')} | "
            f"{fmt(m['passes'], 'd')} | {fmt(m['blocks'], 'd')} | {fmt(m['bound'], '.1e')} | "
            f"{fmt(m['vs_exact'], '.1e')} | {fmt(m['multiply_adds'], '.2e')} | {fmt(m['of_peak'] and 100 * m['of_peak'], '.0f', '%')} | "
            f"{fmt(m['peak_rss_bytes'] and m['peak_rss_bytes'] / MB, '.0f')} |"
        )
    return "\n".join(lines)


def run_benchmark(args: argparse.Namespace) -> int:
    workload = workload_of(args)
    engines = args.engines
    session = Session()
    log(
        f"workload {workload.name}: t = {workload.t} samples of d = {workload.height} x "
        f"{workload.width} = {workload.d} uint8 ({workload.input_bytes / MB:.1f} MB), "
        f"n = {workload.n_components}, {args.repeats} repeats"
    )

    seed_binary = None
    seed_setups: list[Path | None] = []
    if "cv" in engines:
        seed_binary = (
            Path(args.seed_binary)
            if args.seed_binary
            else build_targets(args.build_dir, [SEED_TARGET])[SEED_TARGET]
        )
        choices = args.seed_blas or ["auto"]
        seed_setups = seed_blas_setups(choices, args.build_dir, not args.no_fetch_openblas)

    tmp = Path(tempfile.mkdtemp(prefix="mlr-learn-bench-"))
    try:
        data = str(tmp / "samples.npy")
        log(f"generating {data}")
        gen = run_child(python_child("generate", data, workload))
        if not gen.ok:
            raise SystemExit(f"learn_bench: data generation failed: {gen.error}")
        log(
            f"generated in {gen.wall_seconds:.1f} s, "
            f"{gen.result['clipped_fraction']:.2%} values clipped"
        )

        # the memory floor, so that each engine's own working memory can be read off
        floor = Row(
            "load-only", "(load only)", "python, numpy, import mlr, np.load", [], timed=False
        )
        floor.measure(python_child("load-only", data, workload), 1)
        cpu_info = floor.good[0].result["cpu_info"] if floor.good else None

        madd_peak = measure_peak(args) if any(e.startswith("mlr") for e in engines) else None

        rows: list[Row] = []
        mlr_row = None
        if "mlr" in engines:
            active = cpu_info["active"] if cpu_info else "default"
            mlr_row = Row("mlr", "mlr", f'learn(method="exact"), {active} kernels', [])
            rows.append(mlr_row.measure(python_child("mlr", data, workload), args.repeats))
        if "mlr-avx2" in engines:
            if cpu_info and "avx2" not in cpu_info["supported"]:
                log("mlr-avx2 skipped: this CPU has no AVX2")
            else:
                row = Row("mlr-avx2", "mlr", 'learn(method="exact"), set_max_isa("avx2")', [])
                rows.append(row.measure(python_child("mlr:avx2", data, workload), args.repeats))
        for method in ("randomized", "auto"):
            if f"mlr-{method}" in engines:
                row = Row(f"mlr-{method}", "mlr",
                          f'learn(method="{method}", tolerance={RANDOMIZED_TOLERANCE:g})', [])
                rows.append(row.measure(python_child(f"mlr-method:{method}", data, workload),
                                        args.repeats))

        for i, folder in enumerate(seed_setups):
            env = with_library_path(folder)
            row = Row("cv" if i == 0 else f"cv-{i + 1}", "cv::PCA (seed)", "", [])
            argv = [str(seed_binary), data, str(workload.n_components)]
            row.measure(argv, args.repeats, env, normalise=normalise_seed(workload),
                        slow_run_s=args.slow_run_s)
            row.config = "DATA_AS_COL on a d x t CV_32F"
            if row.good:
                first = row.good[0].result
                convert_s = statistics.median(r.result["convert_seconds"] for r in row.good)
                row.config = (
                    f"OpenCV {first['opencv_version']}, {row.config}, "
                    f"{blas_label(first.get('blas_libraries', []), folder)} "
                    f"(building the matrix, {convert_s:.2f} s, not timed)"
                )
            rows.append(row)

        selection: dict = {}
        trials: list[Row] = []
        if "sklearn" in engines:
            sklearn_row, trials, selection = measure_sklearn(data, workload, args)
            rows.append(sklearn_row)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    # every run that produced singular values counts, sklearn's solver trials included
    mlr_s = mlr_row.median_s if mlr_row else None
    agree = agreement(rows + trials)
    goals = []

    def speed_goal(others: list[Row], name: str, target: float) -> None:
        timed = [row for row in others if row.median_s]
        if mlr_s and timed:
            fastest = min(timed, key=lambda row: row.median_s)
            ratio = fastest.median_s / mlr_s
            goal = f"mlr >= {target:g}x faster than {name} ({fastest.key})"
            goals.append(
                {
                    "goal": goal,
                    "value": ratio,
                    "display": f"{ratio:.1f}x",
                    "passed": ratio >= target,
                }
            )

    speed_goal([row for row in rows if row.key.startswith("cv")], "cv::PCA", GOAL_VS_SEED)
    speed_goal([row for row in rows if row.key == "sklearn"], "scikit-learn", GOAL_VS_SKLEARN)
    if mlr_row and mlr_row.peak_rss_bytes:
        bound = GOAL_MEMORY_X_INPUT * workload.input_bytes + workload.t**2 * 8
        peak = mlr_row.peak_rss_bytes
        display = f"{peak / MB:.1f} MB"
        if floor.peak_rss_bytes:
            display += (
                f" (python + numpy + mlr + data alone: {floor.peak_rss_bytes / MB:.1f} MB; "
                f"learning added {(peak - floor.peak_rss_bytes) / MB:.1f} MB)"
            )
        goals.append(
            {
                "goal": f"mlr peak RSS <= {GOAL_MEMORY_X_INPUT:g} x uint8 input + t^2 doubles "
                f"= {bound / MB:.1f} MB",
                "value": peak,
                "display": display,
                "passed": peak <= bound,
            }
        )

    methods = method_rows(rows, trials, madd_peak)
    randomized = next((m for m in methods if m["key"] == "mlr-randomized"), None)
    if randomized and randomized["median_s"] is not None:
        goals.append({
            "goal": f"mlr randomized <= {GOAL_RANDOMIZED_S:g} s",
            "value": randomized["median_s"],
            "display": f"{randomized['median_s']:.3f} s",
            "passed": randomized["median_s"] <= GOAL_RANDOMIZED_S,
        })
    if randomized and randomized["vs_exact"] is not None:
        goals.append({
            "goal": f"mlr randomized eigenvalues within {GOAL_RANDOMIZED_AGREEMENT:g} of exact",
            "value": randomized["vs_exact"],
            "display": f"{randomized['vs_exact']:.1e}",
            "passed": randomized["vs_exact"] <= GOAL_RANDOMIZED_AGREEMENT,
        })

    print(
        f"## mlr learning benchmark: {workload.name} workload, t = {workload.t}, "
        f"d = {workload.height} x {workload.width} = {workload.d}, n = {workload.n_components}, "
        f"uint8 input {workload.input_bytes / MB:.1f} MB\n"
    )
    print(table([floor] + rows, workload, mlr_s))
    print()
    print(methods_table(methods, mlr_s))
    print()
    machine = machine_info(cpu_info)
    print(
        f"machine: {machine['cpu_model']}, {machine['logical_cpus']} logical CPUs; "
        f"mlr.cpu_info() = {cpu_info}"
    )
    between = " vs ".join(agree["between"]) or "fewer than 2 runs"
    print(
        f"agreement: top-{workload.n_components} singular values, max relative difference "
        f"between engines {agree['max_relative_difference']:.2e} ({between}; "
        f"tolerance {AGREEMENT_RTOL:g}): {'PASS' if agree['passed'] else 'FAIL'}"
    )
    for goal in goals:
        print(f"goal: {goal['goal']}: {goal['display']}: {'PASS' if goal['passed'] else 'FAIL'}")
    if workload is QUICK:
        print(
            "(quick workload: the goals are set for the paper workload; read these as a smoke run)"
        )

    def row_json(row: Row) -> dict:
        peak = row.peak_rss_bytes
        median = row.median_s if row.timed else None
        return {
            "key": row.key,
            "engine": row.engine,
            "configuration": row.config,
            "note": row.note,
            "median_seconds": median,
            "peak_rss_bytes": peak,
            "peak_rss_over_input": peak / workload.input_bytes if peak else None,
            "time_over_mlr": median / mlr_s if (median and mlr_s) else None,
            "runs": [
                {
                    "ok": r.ok,
                    "peak_rss_bytes": r.peak_rss_bytes,
                    "wall_seconds": r.wall_seconds,
                    "error": r.error,
                    **r.result,
                }
                for r in row.runs
            ],
        }

    report = {
        "workload": {
            "name": workload.name,
            "t": workload.t,
            "height": workload.height,
            "width": workload.width,
            "d": workload.d,
            "n_components": workload.n_components,
            "seed": workload.seed,
            "input_bytes": workload.input_bytes,
            "clipped_fraction": gen.result["clipped_fraction"],
        },
        "repeats": args.repeats,
        "machine": machine,
        "rows": [row_json(row) for row in [floor] + rows],
        "sklearn_solver_trials": selection,
        "agreement": agree,
        "methods": methods,
        "avx2_peak": madd_peak,
        "goals": goals,
    }
    session.write_report(args.json, report)

    # a solver trial that failed (say, out of memory) is reported, not an error of the benchmark
    failed = [row.key for row in [floor] + rows if not row.runs or not all(r.ok for r in row.runs)]
    if failed:
        log(f"failed: {', '.join(failed)}")
    return 1 if failed or not agree["passed"] else 0


def main(argv: list | None = None) -> int:
    parser = bench_parser(
        __doc__,
        "learn.json",
        "a small workload (t = 200, d = 160 x 120) for a smoke run",
        repeats_help="timed runs per engine (default 3)",
    )
    parser.add_argument(
        "--engines",
        type=comma_separated(ENGINES),
        default=",".join(ENGINES),
        help=f"comma-separated subset of {','.join(ENGINES)} (default all)",
    )
    parser.add_argument(
        "--slow-run-s",
        type=float,
        default=120.0,
        help="a configuration whose first run takes longer is not repeated "
        "(default 120; 0: always repeat)",
    )
    parser.add_argument(
        "--sklearn-solvers",
        type=comma_separated(SKLEARN_SOLVERS),
        default=",".join(SKLEARN_SOLVERS),
        help=f"scikit-learn svd_solver values to try (default {','.join(SKLEARN_SOLVERS)})",
    )
    add_seed_options(parser, SEED_TARGET)
    return bench_main(parser, run_benchmark, CHILDREN, argv)


if __name__ == "__main__":
    sys.exit(main())

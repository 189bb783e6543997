"""What bench/'s benchmarks share: the command line and the child processes that report
JSON, the paper's workload and its data, the CMake build of the C++ baselines, the BLAS
under OpenCV, the JSON report, small formatting.

Imported by bench/learn_bench.py, memory_bench.py, recognize_bench.py and sim_bench.py,
which run as scripts (their folder is then first on sys.path); nothing here runs on import.
A benchmark declares its own options (on bench_parser's), its children and its
measurements, and hands them to bench_main.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parent.parent
DEFAULT_BUILD_DIR = REPO / "build" / "bench"
RESULTS_DIR = REPO / "bench" / "results"
CHILD_TIMEOUT_S = 600
MB = 1e6

# the benchmark whose name prefixes progress lines and error messages (set by each script)
LOG_NAME = "bench"


def set_log_name(name: str) -> None:
    global LOG_NAME
    LOG_NAME = name


def log(message: str) -> None:
    print(f"[{LOG_NAME}] {message}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# the command line: the options every benchmark takes, and re-running itself as a child


def positive_int(text: str) -> int:
    """An argparse type: an integer of at least 1 (--repeats and such)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def comma_separated(allowed: tuple) -> Callable[[str], list]:
    """An argparse type: a non-empty comma-separated subset of allowed, as a list in the
    order given (--engines, --parts and such)."""

    def subset(text: str) -> list:
        chosen = [part.strip() for part in text.split(",") if part.strip()]
        unknown = sorted(set(chosen) - set(allowed))
        if not chosen or unknown:
            raise argparse.ArgumentTypeError(
                f"expected some of {','.join(allowed)}, got {text!r}"
                + (f" (unknown: {', '.join(unknown)})" if unknown else "")
            )
        return chosen

    return subset


def bench_parser(
    doc: str,
    results: str,
    quick_help: str,
    repeats_default: int | None = 3,
    repeats_help: str = "timed runs per configuration (default 3)",
) -> argparse.ArgumentParser:
    """The options every benchmark takes: --repeats, --quick (a small workload for a smoke
    run; quick_help says which) and --json (default bench/results/<results>). The
    description is doc's first paragraph (the module docstring's)."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--repeats", type=positive_int, default=repeats_default, help=repeats_help)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument(
        "--json",
        default=str(RESULTS_DIR / results),
        help=f"where to write the results (default bench/results/{results})",
    )
    return parser


def add_seed_options(parser: argparse.ArgumentParser, seed_target: str) -> None:
    """The options of the benchmarks with a C++ baseline built from bench/cpp: its build
    folder, a prebuilt seed binary, and the BLAS under the seed's cv::PCA."""
    parser.add_argument(
        "--build-dir",
        type=Path,
        default=DEFAULT_BUILD_DIR,
        help="CMake build folder for the C++ programs (default build/bench)",
    )
    parser.add_argument(
        "--seed-binary", default=None, help=f"use this {seed_target} instead of building one"
    )
    parser.add_argument(
        "--seed-blas",
        action="append",
        metavar="auto|system|DIR",
        help="BLAS under the seed's cv::PCA, one row each (repeatable): auto = an OpenBLAS "
        "libblas.so.3 (Debian's openblas-* folders, else BUILD_DIR/openblas, fetched there if "
        "missing), else the system's; system = whatever libblas.so.3 resolves to; DIR = a "
        "folder holding libblas.so.3 (default auto)",
    )
    parser.add_argument(
        "--no-fetch-openblas",
        action="store_true",
        help="where auto finds no OpenBLAS, do not unpack Debian's libopenblas0-pthread into "
        "BUILD_DIR/openblas (apt-get download + dpkg-deb -x; installs nothing)",
    )


def child_argv(script: str, kind: str, data=None, quick: bool = False, extra=()) -> list:
    """The command that re-runs script as the child kind ("KIND" or "KIND:PARAMS"), on the
    data at data (a path, or None), with extra hidden options."""
    argv = [sys.executable, str(Path(script).resolve()), "--child", kind]
    argv += ["--data", str(data)] if data is not None else []
    return argv + list(extra) + (["--quick"] if quick else [])


# a child: (the parsed options, the PARAMS of --child KIND:PARAMS) -> its JSON result
Child = Callable[[argparse.Namespace, str], dict]


def bench_main(
    parser: argparse.ArgumentParser,
    run_benchmark: Callable[[argparse.Namespace], int],
    children: dict[str, Child] | None = None,
    argv: list | None = None,
) -> int:
    """Parses argv (default sys.argv). As a child (the hidden --child KIND[:PARAMS] and
    --data PATH that child_argv passes) runs children[KIND] and prints its result as the
    one JSON line run_child reads; otherwise runs the benchmark. Returns the exit status."""
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--data", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not args.child:
        return run_benchmark(args)
    kind, _, params = args.child.partition(":")
    if kind not in (children or {}):
        raise ValueError(
            f"{LOG_NAME}: unknown child {args.child!r}, expected one of {sorted(children or {})}"
        )
    print(json.dumps(children[kind](args, params)), flush=True)
    return 0


class Session:
    """One benchmark invocation in the parent: SIGTERM unwinds like Ctrl-C (so that a running
    child is killed and temporary folders are removed), the clock and the load average at
    the start, and the JSON report that records both."""

    def __init__(self) -> None:
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
        self.started = time.perf_counter()
        self.load_before = warn_if_busy()

    def write_report(self, path: str | Path, report: dict) -> None:
        """Adds the total time and the load averages before and after, writes report."""
        report["total_seconds"] = time.perf_counter() - self.started
        report["load_average_before_after"] = [self.load_before[0], os.getloadavg()[0]]
        json_path = Path(path)
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=2) + "\n")
        log(f"wrote {json_path} after {report['total_seconds']:.0f} s")


# --------------------------------------------------------------------------------------------
# the paper's workload and its synthetic data


@dataclass(frozen=True)
class Workload:
    name: str
    t: int
    height: int
    width: int
    n_components: int = 5
    seed: int = 20240601

    @property
    def d(self) -> int:
        return self.height * self.width

    @property
    def input_bytes(self) -> int:
        return self.t * self.d


PAPER = Workload("paper", t=600, height=900, width=700)
QUICK = Workload("quick", t=200, height=120, width=160)


def generate_samples(path: str, workload: Workload) -> dict:
    """Writes a (t, d) uint8 .npy: a smooth low-rank image model plus noise, quantised."""
    import numpy as np

    rng = np.random.default_rng(workload.seed)
    h, w = workload.height, workload.width
    y = np.arange(h, dtype=np.float64) / h
    x = np.arange(w, dtype=np.float64) / w

    # a smooth mean image (a lit blob on a gradient) and 8 smooth separable patterns;
    # the first 5 carry well separated variances, the other 3 stay far below them
    mean_image = (
        100.0
        + 30.0 * y[:, None]
        + 25.0 * np.exp(-((y[:, None] - 0.45) ** 2 + (x[None, :] - 0.55) ** 2) / 0.05)
    )
    stds = np.array([32.0, 24.0, 18.0, 13.0, 10.0, 4.0, 3.0, 2.0])
    basis = np.empty((len(stds), h * w), dtype=np.float32)
    for k in range(len(stds)):
        fy, fx = rng.uniform(0.5, 3.5, size=2)
        py, px = rng.uniform(0.0, 2.0 * np.pi, size=2)
        pattern = (
            np.cos(2 * np.pi * fy * y + py)[:, None] * np.cos(2 * np.pi * fx * x + px)[None, :]
        )
        basis[k] = pattern.ravel()
    coefficients = (rng.standard_normal((workload.t, len(stds))) * stds).astype(np.float32)
    mean_flat = mean_image.ravel().astype(np.float32)

    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(workload.t, workload.d))
    rows_per_chunk = 32
    for start in range(0, workload.t, rows_per_chunk):
        stop = min(start + rows_per_chunk, workload.t)
        chunk = coefficients[start:stop] @ basis
        chunk += mean_flat
        chunk += rng.standard_normal(chunk.shape, dtype=np.float32) * np.float32(3.0)
        np.rint(chunk, out=chunk)
        np.clip(chunk, 0, 255, out=chunk)
        out[start:stop] = chunk
    clipped = int(np.count_nonzero((out == 0) | (out == 255)))
    out.flush()
    del out
    return {"path": path, "clipped_fraction": clipped / workload.input_bytes}


# --------------------------------------------------------------------------------------------
# child processes


@dataclass
class ChildRun:
    ok: bool
    result: dict
    peak_rss_bytes: int
    wall_seconds: float
    error: str = ""


class RepeatedRuns:
    """What every benchmark's table row shares: its repeated child runs (`self.runs`),
    how they are run, the successful ones, and the median of a result value over them.
    A row names itself (`self.key`), keeps a `note`, and says what a run's progress line
    shows (`progress`)."""

    key: str
    runs: list  # ChildRun
    note: str

    def progress(self, run: ChildRun) -> str:
        return f"{run.wall_seconds:.3f} s"

    def measure(
        self,
        argv: list,
        repeats: int,
        env: dict | None = None,
        before: Callable[[], None] | None = None,
        normalise: Callable[[dict], None] | None = None,
        slow_run_s: float = 0.0,
    ):
        """Runs argv repeats times, each in a fresh child with env, after before(); the
        successful results pass through normalise. Stops at the first failure (a failing
        configuration fails every time: no budget is spent on it) and, when slow_run_s is
        set, after a run slower than that (with a note). Returns self."""
        for i in range(repeats):
            if before is not None:
                before()
            run = run_child(argv, env=env)
            if run.ok and normalise is not None:
                normalise(run.result)
            self.runs.append(run)
            if not run.ok:
                log(f"{self.key} run {i + 1}/{repeats} FAILED: {run.error}")
                break
            log(f"{self.key} run {i + 1}/{repeats}: {self.progress(run)}")
            if slow_run_s and run.wall_seconds > slow_run_s and i + 1 < repeats:
                self.note = (
                    f"not repeated: {run.wall_seconds:.0f} s a run > --slow-run-s {slow_run_s:g}"
                )
                log(f"{self.key}: {self.note}")
                break
        return self

    @property
    def good(self) -> list:
        return [r for r in self.runs if r.ok]

    def median_of(self, name: str) -> float | None:
        values = [r.result[name] for r in self.good if isinstance(r.result.get(name), (int, float))]
        return statistics.median(values) if values else None


def run_child(
    argv: list[str], env: dict | None = None, timeout_s: int = CHILD_TIMEOUT_S
) -> ChildRun:
    """Runs argv, returns its JSON (last stdout line) and peak RSS from os.wait4."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env)
        timer = threading.Timer(timeout_s, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        except BaseException:
            # interrupted (Ctrl-C, SIGTERM): do not leave a 10 GB child behind
            proc.kill()
            proc.wait()
            raise
        finally:
            timer.cancel()
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)  # so Popen does not wait again
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors="replace")
        stderr = err.read().decode(errors="replace")
    peak = usage.ru_maxrss * 1024  # KiB on Linux
    if proc.returncode != 0:
        why = f"killed after {timeout_s} s" if wall >= timeout_s else f"exit {proc.returncode}"
        tail = " | ".join(stderr.strip().splitlines()[-3:])
        return ChildRun(False, {}, peak, wall, f"{why}: {tail}")
    try:
        result = json.loads(stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return ChildRun(False, {}, peak, wall, f"no JSON on stdout: {stdout[-300:]!r}")
    return ChildRun(True, result, peak, wall)


# --------------------------------------------------------------------------------------------
# the C++ baselines and the BLAS under OpenCV


def build_targets(build_dir: Path, targets: list[str]) -> dict[str, Path]:
    """Configures build_dir (once) and builds the bench/cpp targets; make skips what is up to
    date. Returns each target's binary."""
    if not (build_dir / "CMakeCache.txt").exists():
        log(f"configuring {build_dir}")
        configure = ["cmake", "-S", str(REPO), "-B", str(build_dir)]
        configure += ["-DMLR_BUILD_TESTS=OFF", "-DMLR_BUILD_BENCH=ON"]
        subprocess.run(configure, check=True, stdout=subprocess.DEVNULL)
    log(f"building {', '.join(targets)}")
    build = ["cmake", "--build", str(build_dir), "--parallel", "2", "--target", *targets]
    subprocess.run(build, check=True, stdout=subprocess.DEVNULL)
    binaries = {}
    for target in targets:
        binary = build_dir / "bench" / "cpp" / target
        if not binary.exists():
            raise FileNotFoundError(f"{LOG_NAME}: built {target} but found no {binary}")
        binaries[target] = binary
    return binaries


def with_library_path(folder: Path | None) -> dict | None:
    """The environment for a child that should load its libblas.so.3 from folder."""
    if folder is None:
        return None
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        p for p in (str(folder), env.get("LD_LIBRARY_PATH", "")) if p
    )
    return env


# defaults to the reference BLAS, about 20x slower than OpenBLAS; a libopenblas0-pthread
# folder can stand in for it through LD_LIBRARY_PATH without changing the system.
OPENBLAS_DIRS = ("openblas-pthread", "openblas-openmp", "openblas-serial")


def find_openblas(build_dir: Path) -> Path | None:
    roots = [Path("/usr/lib"), build_dir / "openblas" / "usr" / "lib"]
    for root in roots:
        for name in OPENBLAS_DIRS:
            for folder in sorted(root.glob(f"*/{name}")):
                if (folder / "libblas.so.3").exists():
                    return folder
    return None


def fetch_openblas(build_dir: Path) -> Path:
    """Unpacks Debian's libopenblas0-pthread under build_dir/openblas (no install, no root)."""
    found = find_openblas(build_dir)
    if found is not None:
        return found
    dest = build_dir / "openblas"
    with tempfile.TemporaryDirectory() as tmp:
        log("fetching libopenblas0-pthread with apt-get download")
        subprocess.run(
            ["apt-get", "download", "libopenblas0-pthread"], cwd=tmp, check=True, stdout=sys.stderr
        )
        deb = next(Path(tmp).glob("libopenblas0-pthread_*.deb"))
        subprocess.run(["dpkg-deb", "-x", str(deb), str(dest)], check=True)
    found = find_openblas(build_dir)
    if found is None:
        raise FileNotFoundError(
            f"{LOG_NAME}: unpacked libopenblas0-pthread, no libblas.so.3 in {dest}"
        )
    return found


def seed_blas_setups(choices: list[str], build_dir: Path, fetch: bool) -> list[Path | None]:
    """Each --seed-blas choice as the LD_LIBRARY_PATH folder to use (None: the system's)."""
    setups: list[Path | None] = []
    for choice in choices:
        if choice == "system":
            folder = None
        elif choice == "auto":
            folder = find_openblas(build_dir)
            if folder is None and fetch:
                try:
                    folder = fetch_openblas(build_dir)
                except (OSError, subprocess.CalledProcessError, StopIteration) as error:
                    log(f"no OpenBLAS ({error}): cv::PCA runs on the system's BLAS")
        else:
            folder = Path(choice).resolve()
            if not (folder / "libblas.so.3").exists():
                raise SystemExit(
                    f"{LOG_NAME}: --seed-blas {choice}: expected a folder with libblas.so.3"
                )
        if folder not in setups:
            setups.append(folder)
    return setups


def blas_label(libraries: list[str], folder: Path | None) -> str:
    names = " ".join(libraries)
    if "openblas" in names:
        label = "OpenBLAS"
    elif "/blas/libblas" in names:
        label = "reference BLAS (Debian libblas3)"
    else:
        label = ", ".join(Path(p).name for p in libraries) or "no BLAS"
    return label + (" via LD_LIBRARY_PATH" if folder is not None else ", the system's")


# --------------------------------------------------------------------------------------------
# reporting


def machine_info(cpu_info: dict | None) -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu_model": model,
        "logical_cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "mlr_cpu_info": cpu_info,
    }


def rate(successes: int, episodes: int) -> str:
    """A success rate as "k/n (lo-hi%)" with its 95% Wilson interval (the closed-loop
    benchmarks' tables)."""
    from mlr.evaluate import wilson_interval

    lo, hi = wilson_interval(successes, episodes)
    return f"{successes}/{episodes} ({100 * lo:.0f}-{100 * hi:.0f}%)"


def forklift_demonstrations(root: Path, episodes: int, seeds=None, rate_hz: float | None = None,
                            **env_kwargs) -> list:
    """The scripted expert's demonstrations of mlr/Forklift-v0 (env_kwargs: task, preset,
    time_limit, ...) recorded into root as `mlr collect` records them (the task's
    demonstration noise, failed episodes set aside); returns the summaries."""
    import warnings

    import gymnasium

    import mlr
    import mlr.envs  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mlr.collect(gymnasium.make("mlr/Forklift-v0", **env_kwargs), None, episodes, root, seeds=seeds,
                           rate_hz=rate_hz, progress=False)


def fmt(value: float | None, spec: str, suffix: str = "") -> str:
    return "—" if value is None else f"{value:{spec}}{suffix}"


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (0..100) with linear interpolation, as numpy's default."""
    if not values:
        raise ValueError(f"{LOG_NAME}: percentile of no values")
    ordered = sorted(values)
    position = (len(ordered) - 1) * q / 100.0
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def warn_if_busy() -> tuple:
    """Warns when the machine is already busy; returns the load averages."""
    load = os.getloadavg()
    if load[0] > 0.5 * (os.cpu_count() or 1):
        log(f"warning: load average {load[0]:.1f} on {os.cpu_count()} CPUs: timings will be noisy")
    return load

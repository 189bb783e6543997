#!/usr/bin/env python3
"""Memory benchmark: how fast mlr records samples under each durability policy, and how fast
it builds the gray (t, d) matrix from a recording's PNGs, cold and cached, against a plain
Python loop over cv2.imread.

Two parts, in one invocation, on one recording of t = 600 rendered frames of 900 x 700 RGB
(width x height, the forklift schema); every engine and repeat runs in a fresh child process:

- record: samples/s of Recording.append for durability "every", 10 and "close";
- inputs: seconds from the recording's folder to the (t, d) uint8 gray matrix, with mlr
  (Memory.inputs without a cache, writing its cache, from its cache) and with cv2 in a
  separate process, files in the page cache and evicted from it, against the floors: zlib
  inflate of the PNGs' data, and a read of the same bytes already in memory.

    python bench/memory_bench.py            # both parts: about 6-7 minutes on 2 cores
    python bench/memory_bench.py --quick    # t = 40 frames of 160 x 120: about 10-15 seconds

Prints markdown tables to stdout, progress to stderr, and writes every measurement as JSON
(--json, default bench/results/memory.json). Exits 1 when a run failed or a matrix differs
from mlr's; there are no goals to miss (this is a benchmark, not a test).
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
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
    RepeatedRuns,
    Session,
    Workload,
    bench_main,
    bench_parser,
    child_argv,
    comma_separated,
    fmt,
    log,
    machine_info,
    percentile,
    positive_int,
    run_child,
    set_log_name,
)

set_log_name("memory_bench")

# the forklift camera: Schema.forklift(height, width)
PAPER = Workload("paper", t=600, height=700, width=900)
QUICK = Workload("quick", t=40, height=120, width=160)
PARTS = ("record", "inputs")
POLICIES = ("every", "10", "close")  # durability as Recording.create takes it (10: every 10)
CHANNEL = "camera"
LABEL = "drive"  # the recording's folder under the memory root
FSYNC_PROBES = 100
STAGE_FRAMES = 100  # frames timed stage by stage on one thread

# cv2's matrix may differ from mlr's by rounding: IMREAD_GRAYSCALE converts inside libpng
# with its own fixed-point weights, and another OpenCV build may round cvtColor differently.
# mlr's own rows must match its cache exactly.
CV2_MAX_ABS_DIFF = 1
EVICTED_MAX_RESIDENT = 0.05  # below this resident fraction a file counts as evicted

# (key, row label, what the timed call is)
MLR_ROWS = {
    "mlr-nocache": ("mlr, no cache", "`Memory.open(root).inputs(gray, cache=False)`"),
    "mlr-cache-write": (
        "mlr, first call with cache",
        "`inputs(gray, cache=True)`, no cache yet: decodes, writes `ROOT/.mlr-cache/*.npy`",
    ),
    "mlr-cached-open": (
        "mlr, cached: open only",
        "`inputs(gray, cache=True)` again, in a fresh process: maps the .npy, reads nothing",
    ),
    "mlr-cached-read": (
        "mlr, cached: open + read all",
        "the same, then every byte read (a sum over it as uint64 words)",
    ),
}
CV2_ROWS = {
    "cv2-bgr2gray": (
        "cv2 loop (baseline)",
        "`for f in files: X[i] = cv2.cvtColor(cv2.imread(f), cv2.COLOR_BGR2GRAY).ravel()`",
    ),
    "cv2-grayscale": (
        "cv2 loop, IMREAD_GRAYSCALE",
        "`X[i] = cv2.imread(f, cv2.IMREAD_GRAYSCALE).ravel()`",
    ),
    "cv2-threads": (
        "cv2 loop on threads",
        "the baseline's body in a `ThreadPoolExecutor` of `os.cpu_count()` threads",
    ),
}
EVICTED_ROWS = {
    "mlr-nocache-evicted": ("mlr, no cache, PNGs evicted", "as mlr, no cache"),
    "cv2-bgr2gray-evicted": ("cv2 loop, PNGs evicted", "as the cv2 loop (baseline)"),
    "mlr-cached-evicted": ("mlr, cached, .npy evicted: open + read all", "as mlr, cached"),
}


# --------------------------------------------------------------------------------------------
# children: each runs in its own process, prints one JSON line on stdout and exits. A child
# that imports cv2 never imports mlr (PyPI's OpenCV and the system's one in one process can
# clash), and the other way round.


def _files(directory: Path) -> list:
    return (directory / "files.txt").read_text().split("\n")


def _libc():
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mmap.restype = ctypes.c_void_p
    libc.mmap.argtypes = [
        ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_long
    ]
    libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    libc.mincore.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    return libc


def resident_fraction(paths: list) -> float:
    """The fraction of the files' pages in the page cache (mincore on a read-only map)."""
    import mmap

    libc = _libc()
    page = mmap.PAGESIZE
    resident = total = 0
    for path in paths:
        size = os.path.getsize(path)
        if size == 0:
            continue
        pages = (size + page - 1) // page
        fd = os.open(path, os.O_RDONLY)
        try:
            address = libc.mmap(None, size, mmap.PROT_READ, mmap.MAP_SHARED, fd, 0)
            if address in (None, ctypes.c_void_p(-1).value):
                raise OSError(ctypes.get_errno(), f"mmap {path}")
            try:
                vector = (ctypes.c_ubyte * pages)()
                if libc.mincore(address, size, vector) != 0:
                    raise OSError(ctypes.get_errno(), f"mincore {path}")
                resident += sum(b & 1 for b in bytes(vector))
            finally:
                libc.munmap(address, size)
        finally:
            os.close(fd)
        total += pages
    return resident / total if total else 1.0


def evict(paths: list) -> None:
    """Drops the files' clean pages from the page cache: no root needed, and no other
    process's files are touched (unlike /proc/sys/vm/drop_caches)."""
    for path in paths:
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fdatasync(fd)  # a dirty page would stay
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(fd)


def warm(paths: list) -> None:
    """Reads the files through, so that they sit in the page cache."""
    buffer = bytearray(1 << 20)
    for path in paths:
        with open(path, "rb", buffering=0) as f:
            while f.readinto(buffer):
                pass


def prepare_page_cache(paths: list, evicted: bool) -> float:
    if evicted:
        evict(paths)
    else:
        warm(paths)
    return resident_fraction(paths)


def compare(X, reference_path: str | None) -> dict:
    """X against the reference matrix (mlr's cache), in slices to keep memory low."""
    import numpy as np

    if not reference_path:
        return {}
    reference = np.load(reference_path, mmap_mode="r", allow_pickle=False)
    if reference.shape != X.shape or reference.dtype != X.dtype:
        return {
            "matches": False,
            "max_abs_diff": None,
            "differing_values": None,
            "why": f"shape {X.shape} {X.dtype}, reference {reference.shape} {reference.dtype}",
        }
    worst = differing = 0
    for start in range(0, X.shape[0], 16):
        a = X[start : start + 16].astype(np.int16)
        a -= reference[start : start + 16]
        np.abs(a, out=a)
        worst = max(worst, int(a.max()))
        differing += int(np.count_nonzero(a))
    return {"matches": differing == 0, "max_abs_diff": worst, "differing_values": differing}


def read_through(X) -> int:
    """Reads every byte of X once (a sum of its bytes as uint64 words, which numpy runs at
    several GB/s; a uint8 sum would measure numpy's widening, not the reads)."""
    import numpy as np

    flat = X.reshape(-1)
    if flat.size % 8 == 0 and flat.ctypes.data % 8 == 0:
        return int(flat.view(np.uint64).sum())
    return int(flat.sum(dtype=np.uint64))


def child_render(directory: Path, workload: Workload) -> dict:
    """The frames a recording child appends, rendered once: mlr's corridor drive (a floor,
    a ceiling, coloured panels at their distance, sensor noise of 3 gray levels)."""
    import numpy as np
    from mlr.examples import corridor_drive

    start = time.perf_counter()
    images, commands = corridor_drive(
        workload.t, workload.height, workload.width, seed=workload.seed
    )
    # the other forklift channels: the pose integrated from the commands, ir distances that
    # follow it, the fork still
    dt = 0.1
    yaw = np.cumsum(commands[:, 1] * dt)
    x = np.cumsum(commands[:, 0] * dt * np.cos(yaw))
    y = np.cumsum(commands[:, 0] * dt * np.sin(yaw))
    ir = 1.5 + 0.3 * np.sin(yaw[:, None] * np.arange(1, 9)[None, :] + np.arange(8)[None, :])
    command = np.concatenate([commands, np.zeros((workload.t, 1), np.float32)], axis=1)
    extras = np.concatenate([ir, np.stack([x, y, yaw], axis=1), command], axis=1)
    np.save(directory / "frames.npy", images)
    np.save(directory / "extras.npy", extras.astype(np.float32))
    return {"seconds": time.perf_counter() - start, "frame_shape": list(images.shape[1:])}


def child_record(directory: Path, workload: Workload, policy: str, root: str, samples: int,
                 list_files: bool) -> dict:
    import mlr
    import numpy as np

    frames = np.load(directory / "frames.npy")  # in memory: only the appends are timed
    extras = np.load(directory / "extras.npy")
    durability = int(policy) if policy.isdigit() else policy
    schema = mlr.Schema.forklift(workload.height, workload.width)
    recording = mlr.Recording.create(
        root, schema, label=LABEL, rate_hz=10.0, source="memory_bench", durability=durability
    )
    append_seconds = []
    start = time.perf_counter()
    for i in range(samples):
        begin = time.perf_counter()
        recording.append(
            time_stamp=0.1 * i,
            camera=frames[i],
            ir=extras[i, :8],
            pose=extras[i, 8:11],
            action=extras[i, 11:14],
        )
        append_seconds.append(time.perf_counter() - begin)
    appended = time.perf_counter()
    recording.close()
    end = time.perf_counter()

    path = recording.path
    reader = mlr._core.RecordingReader(str(path))
    files = [reader.image_path(CHANNEL, i) for i in range(reader.size)]
    png_bytes = sum(os.path.getsize(f) for f in files)
    if list_files:
        (directory / "files.txt").write_text("\n".join(files))
    return {
        "seconds": end - start,
        "append_seconds": append_seconds,
        "appends_seconds": appended - start,
        "close_seconds": end - appended,
        "samples": samples,
        "samples_readable": int(reader.size),
        "png_bytes": png_bytes,
        "bytes_on_disk": sum(p.stat().st_size for p in path.rglob("*") if p.is_file()),
        "mlr_version": mlr.__version__,
    }


def child_mlr(directory: Path, workload: Workload, mode: str, reference: str | None) -> dict:
    import mlr
    import numpy as np

    root = directory / "memory"
    evicted = mode.endswith("-evicted")
    cached = mode.startswith("cached")
    caches = sorted((root / ".mlr-cache").glob("*.npy"))
    if cached and len(caches) != 1:
        raise RuntimeError(f"memory_bench: expected one cache file, found {len(caches)}")
    # what the call reads: the PNGs, or the cache
    inputs = [str(p) for p in caches] if cached else _files(directory)
    resident = prepare_page_cache(inputs, evicted)
    gray = mlr.Preprocess.image(workload.height, workload.width, 3, gray=True, channel=CHANNEL)

    start = time.perf_counter()
    memory = mlr.Memory.open(root)
    opened = time.perf_counter()
    X = memory.inputs(gray, cache=not mode.startswith("nocache"))
    built = time.perf_counter()
    result = {
        "seconds": built - start,
        "open_seconds": opened - start,
        "resident_before": resident,
        "shape": list(X.shape),
        "threads": mlr.num_threads(),
        "mlr_version": mlr.__version__,
        "cpu_info": mlr.cpu_info(),
    }
    if cached:
        total = read_through(X)
        result["open_only_seconds"] = result["seconds"]
        result["seconds"] = time.perf_counter() - start
        result["read_sum"] = total
        # from the cache, not decoded again: a memory map of the one cache file
        result["from_cache"] = isinstance(X, np.memmap) and Path(X.filename) == caches[0]
        # the same read on the same bytes already in this process's memory, best of 3
        copy = np.array(X)
        passes = []
        for _ in range(3):
            begin = time.perf_counter()
            read_through(copy)
            passes.append(time.perf_counter() - begin)
        result["in_memory_read_seconds"] = min(passes)
    else:
        caches = sorted((root / ".mlr-cache").glob("*.npy"))
        result["cache_file"] = str(caches[0]) if caches else None
        result["agreement"] = compare(X, reference)
    return result


def child_stages(directory: Path, workload: Workload) -> dict:
    """Where one frame's time goes in mlr, on one thread: reading the file, decoding it to
    RGB (mlr.read_image: inflate, unfilter, BGR to RGB, copies) and the gray conversion."""
    import zlib

    import mlr

    files = _files(directory)[:STAGE_FRAMES]
    gray = mlr.Preprocess.image(workload.height, workload.width, 3, gray=True, channel=CHANNEL)
    warm(files)
    read, inflate, decode, convert = [], [], [], []
    for f in files:
        begin = time.perf_counter()
        png = Path(f).read_bytes()
        read.append(time.perf_counter() - begin)
        stream, _ = idat_stream(png)
        begin = time.perf_counter()
        zlib.decompress(stream)
        inflate.append(time.perf_counter() - begin)
        begin = time.perf_counter()
        image = mlr.read_image(f)
        decode.append(time.perf_counter() - begin)
        begin = time.perf_counter()
        gray.apply(image)
        convert.append(time.perf_counter() - begin)
    median = statistics.median
    return {
        "frames": len(files),
        "read_seconds": median(read),
        "inflate_seconds": median(inflate),
        "read_image_seconds": median(decode),
        "gray_seconds": median(convert),
    }


def child_cv2(directory: Path, workload: Workload, variant: str, reference: str | None) -> dict:
    from concurrent.futures import ThreadPoolExecutor

    import cv2
    import numpy as np

    files = _files(directory)
    evicted = variant.endswith("-evicted")
    variant = variant.removesuffix("-evicted")
    resident = prepare_page_cache(files, evicted)
    d = workload.height * workload.width
    threads = os.cpu_count() or 1

    start = time.perf_counter()
    X = np.empty((len(files), d), np.uint8)
    if variant == "bgr2gray":
        for i, f in enumerate(files):
            X[i] = cv2.cvtColor(cv2.imread(f), cv2.COLOR_BGR2GRAY).ravel()
    elif variant == "grayscale":
        for i, f in enumerate(files):
            X[i] = cv2.imread(f, cv2.IMREAD_GRAYSCALE).ravel()
    elif variant == "threads":

        def one(i: int) -> None:
            X[i] = cv2.cvtColor(cv2.imread(files[i]), cv2.COLOR_BGR2GRAY).ravel()

        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(one, range(len(files))))
    else:
        raise ValueError(f"memory_bench: unknown cv2 variant {variant!r}")
    seconds = time.perf_counter() - start
    return {
        "seconds": seconds,
        "resident_before": resident,
        "shape": list(X.shape),
        "agreement": compare(X, reference),
        "cv2_version": cv2.__version__,
        "cv2_threads": cv2.getNumThreads(),
        "cv2_codecs": [line.strip() for line in cv2.getBuildInformation().splitlines()
                       if line.strip().startswith(("ZLib:", "PNG:"))],
        "pool_threads": threads if variant == "threads" else 1,
    }


def idat_stream(png: bytes) -> tuple:
    """A PNG's concatenated IDAT data and its (width, height, bit depth, colour type)."""
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("memory_bench: expected a PNG signature")
    at, parts, header = 8, [], None
    while at < len(png):
        length = int.from_bytes(png[at : at + 4], "big")
        kind = png[at + 4 : at + 8]
        data = png[at + 8 : at + 8 + length]
        if kind == b"IHDR":
            header = (int.from_bytes(data[0:4], "big"), int.from_bytes(data[4:8], "big"),
                      data[8], data[9])
        elif kind == b"IDAT":
            parts.append(data)
        at += 12 + length
    return b"".join(parts), header


def child_inflate(directory: Path) -> dict:
    """The decoding floor: zlib inflate of every PNG's data on one thread, best of 3 passes,
    the files already in memory. A decoder also unfilters and copies; nothing does less."""
    import zlib
    from collections import Counter

    streams, headers = [], []
    for f in _files(directory):
        stream, header = idat_stream(Path(f).read_bytes())
        streams.append(stream)
        headers.append(header)
    passes = []
    for _ in range(3):
        begin = time.perf_counter()
        for stream in streams:
            zlib.decompress(stream)
        passes.append(time.perf_counter() - begin)
    # the filter each row was written with (its first byte): Paeth costs most to undo
    filters: Counter = Counter()
    raw_bytes = 0
    names = {0: "none", 1: "sub", 2: "up", 3: "average", 4: "paeth"}
    for stream, (_, height, _, _) in zip(streams, headers):
        raw = zlib.decompress(stream)
        raw_bytes += len(raw)
        stride = len(raw) // height
        filters.update(names.get(b, str(b)) for b in raw[::stride])
    return {
        "seconds": min(passes),
        "passes": passes,
        "compressed_bytes": sum(len(s) for s in streams),
        "inflated_bytes": raw_bytes,
        "png_headers": sorted({tuple(h) for h in headers}),
        "row_filters": dict(filters),
        "zlib_runtime_version": zlib.ZLIB_RUNTIME_VERSION,
    }


def workload_of(args: argparse.Namespace) -> Workload:
    return QUICK if args.quick else PAPER


def record_child(args: argparse.Namespace, params: str) -> dict:
    policy, root, samples, list_files = params.split("|")
    return child_record(
        Path(args.data), workload_of(args), policy, root, int(samples), list_files == "1"
    )


# --child KIND[:PARAMS], each on the folder --data: "record:POLICY|ROOT|SAMPLES|LIST_FILES",
# "mlr:MODE", "cv2:VARIANT"
CHILDREN = {
    "render": lambda args, _: child_render(Path(args.data), workload_of(args)),
    "record": record_child,
    "mlr": lambda args, mode: child_mlr(Path(args.data), workload_of(args), mode, args.reference),
    "cv2": lambda args, variant: child_cv2(
        Path(args.data), workload_of(args), variant, args.reference
    ),
    "inflate": lambda args, _: child_inflate(Path(args.data)),
    "stages": lambda args, _: child_stages(Path(args.data), workload_of(args)),
}


# --------------------------------------------------------------------------------------------
# parent: spawns the children and reports; it never holds the data itself


def python_child(kind: str, data: Path, workload: Workload, reference: str | None = None) -> list:
    extra = ["--reference", reference] if reference else []
    return child_argv(__file__, kind, data, quick=workload is QUICK, extra=extra)


@dataclass
class Row(RepeatedRuns):
    """One configuration and its repeated runs; `value` names the result key it reports."""

    key: str
    label: str
    config: str
    runs: list = field(default_factory=list)  # ChildRun
    value: str = "seconds"
    note: str = ""

    @property
    def median_s(self) -> float | None:
        return self.median_of(self.value)

    def progress(self, run) -> str:
        return f"{run.result.get('seconds'):.3f} s"


def filesystem_of(path: Path) -> dict:
    """The mount holding path (device, type), from /proc/self/mounts."""
    best = {"mount_point": "", "device": "?", "type": "?"}
    try:
        resolved = str(path.resolve())
        for line in Path("/proc/self/mounts").read_text().splitlines():
            device, mount_point, kind = line.split()[:3]
            inside = resolved == mount_point or resolved.startswith(mount_point.rstrip("/") + "/")
            if inside and len(mount_point) >= len(best["mount_point"]):
                best = {"mount_point": mount_point, "device": device, "type": kind}
    except OSError:
        pass
    return best


def fsync_probe(folder: Path) -> dict:
    """The latency of one fsync after a 4 KiB write in folder, the unit `every` pays for."""
    path = folder / "fsync-probe"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    latencies = []
    try:
        for i in range(FSYNC_PROBES):
            os.pwrite(fd, b"\0" * 4096, i * 4096)
            begin = time.perf_counter()
            os.fsync(fd)
            latencies.append(time.perf_counter() - begin)
    finally:
        os.close(fd)
        path.unlink()
    return {"median_seconds": statistics.median(latencies), "p99_seconds": percentile(
        latencies, 99), "probes": FSYNC_PROBES}


def policy_text(policy: str) -> str:
    if policy == "every":
        return "the disk, every sample (3 fsyncs: image, its folder, journal)"
    if policy == "close":
        return "nothing: the disk on close() (its fsyncs are in the time)"
    return f"the disk every {policy} samples"


def run_record(args, workload: Workload, folder: Path, parts: list) -> tuple:
    """Recording throughput per policy; leaves the recording the inputs part reads in
    folder/memory (the first "close" run's, or one made untimed)."""
    rows: list[Row] = []
    memory = folder / "memory"
    every_samples = min(args.every_samples or workload.t, workload.t)
    if "record" not in parts:
        log("writing the recording the inputs part reads")
        run = run_child(python_child(f"record:close|{memory}|{workload.t}|1", folder, workload))
        if not run.ok:
            raise SystemExit(f"memory_bench: writing the recording failed: {run.error}")
        return rows, None
    for policy in ("close", "10", "every"):
        samples = every_samples if policy == "every" else workload.t
        row = Row(f"record-{policy}", f'durability="{policy}"' if policy != "10" else
                  "durability=10", policy_text(policy))
        for i in range(args.repeats):
            keep = policy == "close" and i == 0
            root = memory if keep else folder / "scratch"
            run = run_child(python_child(
                f"record:{policy}|{root}|{samples}|{int(keep)}", folder, workload
            ))
            if not keep:
                shutil.rmtree(root, ignore_errors=True)
            row.runs.append(run)
            if not run.ok:
                log(f"{row.key} run {i + 1}/{args.repeats} FAILED: {run.error}")
                break
            r = run.result
            log(f"{row.key} run {i + 1}/{args.repeats}: {r['samples']} samples in "
                f"{r['seconds']:.2f} s ({r['samples'] / r['seconds']:.1f} samples/s)")
        rows.append(row)
        if policy == "close" and not row.good:
            raise SystemExit("memory_bench: the recording the inputs part reads failed")
    return rows, fsync_probe(folder)


def record_table(rows: list, workload: Workload) -> str:
    lines = [
        (
            "| durability | append waits for | samples | runs | median s | samples/s | PNG MB/s "
            "| append p50 ms | append p99 ms | close s |"
        ),
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        good = row.good
        median = row.median_s
        samples = good[0].result["samples"] if good else None
        appends = [s for r in good for s in r.result["append_seconds"]]
        png = row.median_of("png_bytes")
        config = row.config
        if len(good) < len(row.runs):
            config += f"; FAILED: {row.runs[-1].error[:100]}"
        lines.append(
            f"| {row.label} | {config} | {fmt(samples, 'd')} | {len(good)}/{len(row.runs)} | "
            f"{fmt(median, '.2f')} | {fmt(median and samples / median, '.1f')} | "
            f"{fmt(median and png / median / MB, '.1f')} | "
            f"{fmt(appends and percentile(appends, 50) * 1e3, '.1f')} | "
            f"{fmt(appends and percentile(appends, 99) * 1e3, '.1f')} | "
            f"{fmt(row.median_of('close_seconds'), '.2f')} |"
        )
    return "\n".join(lines)


def run_inputs(args, workload: Workload, folder: Path) -> tuple:
    cache_dir = folder / "memory" / ".mlr-cache"
    rows: dict[str, Row] = {}

    def drop_cache() -> None:
        shutil.rmtree(cache_dir, ignore_errors=True)

    # first the cache mlr writes: its matrix is the reference every other row must match
    row = Row("mlr-cache-write", *MLR_ROWS["mlr-cache-write"])
    rows[row.key] = row.measure(python_child("mlr:cache-write", folder, workload),
                                args.repeats, before=drop_cache)
    if not row.good or not row.good[-1].result.get("cache_file"):
        raise SystemExit("memory_bench: mlr wrote no cache, nothing to compare with")
    reference = row.good[-1].result["cache_file"]

    row = Row("mlr-nocache", *MLR_ROWS["mlr-nocache"])
    rows[row.key] = row.measure(python_child("mlr:nocache", folder, workload, reference),
                                args.repeats)
    cached = Row("mlr-cached-read", *MLR_ROWS["mlr-cached-read"])
    cached.measure(python_child("mlr:cached", folder, workload), args.repeats)
    rows["mlr-cached-open"] = Row("mlr-cached-open", *MLR_ROWS["mlr-cached-open"],
                                  runs=cached.runs, value="open_only_seconds")
    rows[cached.key] = cached

    missing_cv2 = importlib.util.find_spec("cv2") is None
    for key, (label, config) in CV2_ROWS.items():
        row = Row(key, label, config)
        if missing_cv2:
            row.note = "skipped: cv2 is not installed (pip install opencv-python-headless)"
        else:
            variant = key.removeprefix("cv2-")
            row.measure(python_child(f"cv2:{variant}", folder, workload, reference), args.repeats)
        rows[key] = row

    # then from the disk: the files evicted from the page cache before each run
    if not args.no_evict:
        for key, (label, config) in EVICTED_ROWS.items():
            row = Row(key, label, config)
            if key.startswith("cv2") and missing_cv2:
                row.note = "skipped: cv2 is not installed"
            else:
                engine, _, mode = key.partition("-")
                row.measure(python_child(f"{engine}:{mode}", folder, workload, reference),
                            args.repeats)
            rows[key] = row

    inflate = run_child(python_child("inflate", folder, workload))
    if not inflate.ok:
        log(f"inflate floor FAILED: {inflate.error}")
    stages = run_child(python_child("stages", folder, workload))
    if not stages.ok:
        log(f"mlr's stages FAILED: {stages.error}")
    return rows, inflate, stages


def agreement_of(rows: dict) -> dict:
    """Every decoding run's matrix against mlr's cache; every cached run from the cache."""
    checks = []
    for row in rows.values():
        for i, run in enumerate(row.good):
            name = f"{row.key}#{i + 1}"
            if run.result.get("agreement"):
                a = run.result["agreement"]
                limit = CV2_MAX_ABS_DIFF if row.key.startswith("cv2") else 0
                passed = a.get("max_abs_diff") is not None and a["max_abs_diff"] <= limit
                checks.append({"run": name, **a, "max_abs_diff_allowed": limit, "passed": passed})
            elif "from_cache" in run.result and row.value == "seconds":
                checks.append({"run": name, "from_cache": run.result["from_cache"],
                               "passed": bool(run.result["from_cache"])})
    return {"checks": checks, "passed": bool(checks) and all(c["passed"] for c in checks)}


def matrix_cell(row: Row) -> str:
    if row.key == "mlr-cache-write":
        return "the reference"
    if row.key.startswith("mlr-cached"):
        ok = [r.result.get("from_cache") for r in row.good]
        return "from the cache" if ok and all(ok) else "REBUILT, not from the cache"
    found = [r.result["agreement"] for r in row.good if r.result.get("agreement")]
    if not found:
        return "—"
    worst = max(found, key=lambda a: (a["max_abs_diff"] is None, a["max_abs_diff"] or 0))
    if worst["max_abs_diff"] is None:
        return f"DIFFERS: {worst.get('why', '')}"
    if worst["max_abs_diff"] == 0:
        return "identical"
    share = worst["differing_values"] / max(1, row.good[0].result["shape"][0] *
                                            row.good[0].result["shape"][1])
    return f"max abs diff {worst['max_abs_diff']} ({share:.2%} of values)"


def inputs_table(rows: dict, workload: Workload, inflate, threads: int) -> tuple:
    matrix_bytes = workload.input_bytes
    decoded_bytes = workload.input_bytes * 3
    baseline = rows.get("cv2-bgr2gray")
    baseline_evicted = rows.get("cv2-bgr2gray-evicted")
    lines = [
        (
            "| row | what is timed | page cache at start | median s | runs | frames/s "
            "| decoded MB/s | matrix MB/s | speed-up vs cv2 loop | matrix |"
        ),
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    order = ["mlr-nocache", "mlr-cache-write", "mlr-cached-open", "mlr-cached-read",
             "cv2-bgr2gray", "cv2-grayscale", "cv2-threads",
             "mlr-nocache-evicted", "cv2-bgr2gray-evicted", "mlr-cached-evicted"]
    for key in order:
        row = rows.get(key)
        if row is None:
            continue
        median = row.median_s
        decodes = not key.startswith("mlr-cached")
        reference = baseline_evicted if key.endswith("-evicted") else baseline
        base = reference.median_s if reference else None
        resident = row.median_of("resident_before")
        what = ".npy" if not decodes else "PNGs"
        cache_state = "—" if resident is None else f"{what} {resident:.0%}"
        config = row.config
        if row.note:
            config += f"; {row.note}"
        if row.runs and len(row.good) < len(row.runs):
            config += f"; FAILED: {row.runs[-1].error[:100]}"
        lines.append(
            f"| {row.label} | {config} | {cache_state} | {fmt(median, '.3f')} | "
            f"{len(row.good)}/{len(row.runs)} | "
            f"{fmt(median and (workload.t / median if decodes else None), '.0f')} | "
            f"{fmt(median and (decoded_bytes / median / MB if decodes else None), '.0f')} | "
            f"{fmt(median and matrix_bytes / median / MB, '.0f')} | "
            f"{fmt(base and median and base / median, '.1f', 'x')} | {matrix_cell(row)} |"
        )
    floors = {}
    if inflate is not None and inflate.ok:
        s = inflate.result["seconds"]
        floors["inflate_1_thread_seconds"] = s
        floors["inflate_threads"] = threads
        floors["inflate_n_threads_seconds"] = s / threads
        lines.append(
            f"| (floor) zlib inflate, 1 thread | `zlib.decompress` of each PNG's IDAT data, in "
            f"memory (best of 3) | — | {s:.3f} | 1/1 | {workload.t / s:.0f} | "
            f"{decoded_bytes / s / MB:.0f} | {matrix_bytes / s / MB:.0f} | "
            f"{fmt(baseline and baseline.median_s and baseline.median_s / s, '.1f', 'x')} | — |"
        )
        lines.append(
            f"| (floor) zlib inflate, {threads} threads | the same split perfectly over "
            f"{threads} cores | — | {s / threads:.3f} | — | {workload.t / s * threads:.0f} | "
            f"{decoded_bytes / s * threads / MB:.0f} | {matrix_bytes / s * threads / MB:.0f} | "
            f"{fmt(baseline and baseline.median_s and baseline.median_s / s * threads, '.1f', 'x')}"
            " | — |"
        )
    cached = rows.get("mlr-cached-read")
    in_memory = cached.median_of("in_memory_read_seconds") if cached else None
    if in_memory:
        floors["in_memory_read_seconds"] = in_memory
        lines.append(
            f"| (floor) the read alone, in memory | the same uint64 sum over a copy already in "
            f"memory (best of 3) | — | {in_memory:.3f} | — | — | — | "
            f"{matrix_bytes / in_memory / MB:.0f} | — | — |"
        )
    return "\n".join(lines), floors


def where_time_goes(rows: dict, workload: Workload, floors: dict, inflate, stages) -> list:
    notes = []
    nocache = rows.get("mlr-nocache")
    threads = nocache.good[0].result["threads"] if nocache and nocache.good else None
    if nocache and nocache.median_s and "inflate_n_threads_seconds" in floors:
        bound = floors["inflate_n_threads_seconds"]
        opened = nocache.median_of("open_seconds") or 0.0
        notes.append(
            f"decoding: mlr without a cache takes {nocache.median_s:.3f} s on {threads} threads "
            f"(Memory.open {opened * 1e3:.1f} ms of it); inflating the PNGs' data alone takes "
            f"{floors['inflate_1_thread_seconds']:.3f} s on 1 thread, so at best "
            f"{bound:.3f} s on {floors['inflate_threads']}: mlr takes "
            f"{nocache.median_s / bound:.1f}x that floor; the rest is PNG unfiltering, the "
            "BGR-to-RGB and gray conversions, copies and each file's checksum"
        )
    if stages is not None and stages.ok:
        r = stages.result
        per_frame = r["read_image_seconds"] + r["gray_seconds"]
        cv2_loop = rows.get("cv2-bgr2gray")
        cv2_ms = cv2_loop.median_s / workload.t * 1e3 if cv2_loop and cv2_loop.median_s else None
        notes.append(
            f"one frame on one thread (median of {r['frames']}): reading the file "
            f"{r['read_seconds'] * 1e3:.2f} ms, inflating its data {r['inflate_seconds'] * 1e3:.1f}"
            f" ms, `mlr.read_image` (read, inflate, unfilter, BGR to RGB, copies) "
            f"{r['read_image_seconds'] * 1e3:.1f} ms, the gray conversion "
            f"{r['gray_seconds'] * 1e3:.2f} ms; t frames of that over {threads} threads: "
            f"{workload.t * per_frame / threads:.3f} s"
            + (f"; the cv2 loop spends {cv2_ms:.1f} ms a frame" if cv2_ms else "")
        )
    write = rows.get("mlr-cache-write")
    if write and write.median_s and nocache and nocache.median_s:
        notes.append(
            f"writing the cache: {write.median_s:.3f} s against {nocache.median_s:.3f} s without "
            f"({workload.input_bytes / MB:.0f} MB written through a memory map and msync'd; "
            "the decoding is the same)"
        )
    cached = rows.get("mlr-cached-read")
    opened = rows.get("mlr-cached-open")
    if cached and cached.median_s and floors.get("in_memory_read_seconds"):
        read = cached.median_s - (opened.median_s or 0.0)
        in_memory = floors["in_memory_read_seconds"]
        pages = workload.input_bytes / 4096
        notes.append(
            f"cached: opening maps the file in {(opened.median_s or 0) * 1e3:.1f} ms; reading it "
            f"through then takes {read:.3f} s ({workload.input_bytes / read / 1e9:.1f} GB/s), "
            f"the same sum over memory {in_memory:.3f} s "
            f"({workload.input_bytes / in_memory / 1e9:.1f} GB/s): the difference, "
            f"{(read - in_memory) / pages * 1e6:.2f} us per 4 KiB page, is the memory map's page "
            "faults on pages that sit in the page cache"
        )
    evicted = rows.get("mlr-cached-evicted")
    if evicted and evicted.median_s:
        notes.append(
            f"cached, from the disk: {evicted.median_s:.3f} s, "
            f"{workload.input_bytes / evicted.median_s / MB:.0f} MB/s read"
        )
    if inflate is not None and inflate.ok:
        r = inflate.result
        filters = ", ".join(f"{k} {v / sum(r['row_filters'].values()):.0%}"
                            for k, v in sorted(r["row_filters"].items(), key=lambda i: -i[1]))
        notes.append(
            f"PNGs: {r['compressed_bytes'] / workload.t / 1e3:.0f} kB of compressed data a frame "
            f"({r['inflated_bytes'] / r['compressed_bytes']:.1f}:1); row filters {filters}; "
            f"zlib {r['zlib_runtime_version']} (Python's)"
        )
    return notes


def run_benchmark(args: argparse.Namespace) -> int:
    workload = workload_of(args)
    parts = args.parts
    session = Session()
    frame_bytes = workload.d * 3
    log(
        f"workload {workload.name}: t = {workload.t} frames of {workload.width} x "
        f"{workload.height} RGB ({workload.t * frame_bytes / MB:.0f} MB raw), gray matrix "
        f"({workload.t}, {workload.d}) uint8 ({workload.input_bytes / MB:.1f} MB), "
        f"{args.repeats} repeats"
    )
    folder = Path(tempfile.mkdtemp(prefix="mlr-memory-bench-", dir=args.dir))
    filesystem = filesystem_of(folder)
    log(f"recordings in {folder} ({filesystem['device']}, {filesystem['type']})")
    record_rows: list = []
    fsync = None
    input_rows: dict = {}
    inflate = stages = None
    try:
        log("rendering the frames")
        render = run_child(python_child("render", folder, workload))
        if not render.ok:
            raise SystemExit(f"memory_bench: rendering failed: {render.error}")
        log(f"rendered in {render.result['seconds']:.1f} s")
        record_rows, fsync = run_record(args, workload, folder, parts)
        if "inputs" in parts:
            input_rows, inflate, stages = run_inputs(args, workload, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    threads = os.cpu_count() or 1
    nocache = input_rows.get("mlr-nocache")
    if nocache and nocache.good:
        threads = nocache.good[0].result["threads"]
    machine = machine_info(nocache.good[0].result["cpu_info"] if nocache and nocache.good else None)
    print(
        f"## mlr memory benchmark: {workload.name} workload, t = {workload.t} frames of "
        f"{workload.width} x {workload.height} RGB, gray matrix ({workload.t}, {workload.d}) "
        f"uint8 = {workload.input_bytes / MB:.1f} MB\n"
    )
    print(
        f"machine: {machine['cpu_model']}, {machine['logical_cpus']} logical CPUs; recordings "
        f"on {filesystem['device']} ({filesystem['type']}, mounted at "
        f"{filesystem['mount_point']}); medians of {args.repeats} "
        f"run{'s' if args.repeats != 1 else ''}, each in a fresh process\n"
    )
    if record_rows:
        print("### Recording: Recording.append, one sample at a time\n")
        print(record_table(record_rows, workload))
        print()
        good = [r for row in record_rows for r in row.good]
        if good:
            png = statistics.median(r["png_bytes"] / r["samples"] for r in (g.result for g in good))
            print(
                f"PNG: {png / 1e3:.0f} kB a frame (raw RGB {frame_bytes / 1e3:.0f} kB, "
                f"{frame_bytes / png:.1f}:1). fsync after a 4 KiB write here: median "
                f"{fsync['median_seconds'] * 1e3:.2f} ms, p99 {fsync['p99_seconds'] * 1e3:.2f} ms "
                f"({fsync['probes']} probes)."
            )
            close = next((row for row in record_rows if row.key == "record-close"), None)
            if close and close.median_of("appends_seconds"):
                rate = workload.t / close.median_of("appends_seconds")
                print(
                    f"Appends alone under \"close\" (PNG encoding and writing into the page "
                    f"cache, no disk wait): {rate:.1f} samples/s, the ceiling of every policy."
                )
        print()
    floors: dict = {}
    if input_rows:
        print("### Inputs: from the recording's folder to the gray (t, d) uint8 matrix\n")
        text, floors = inputs_table(input_rows, workload, inflate, threads)
        print(text)
        print()
        print(
            "decoded MB/s: RGB pixels decoded per second (t x h x w x 3 bytes); matrix MB/s: "
            "gray bytes delivered per second (t x d). Page cache: the share of the files read "
            "that sat in the page cache at the start (mincore), after reading them through or "
            "evicting them (posix_fadvise DONTNEED). Speed-up: the cv2 loop's median (from "
            "the disk for evicted rows) over the row's."
        )
        for note in where_time_goes(input_rows, workload, floors, inflate, stages):
            print(f"- {note}")
        print()
    agree = agreement_of(input_rows)
    if input_rows:
        print(
            f"agreement: every decoded matrix against mlr's cache (mlr exact, cv2 within "
            f"{CV2_MAX_ABS_DIFF} gray level), every cached run from the cache: "
            f"{'PASS' if agree['passed'] else 'FAIL'}"
        )

    def row_json(row: Row) -> dict:
        return {
            "key": row.key,
            "label": row.label,
            "configuration": row.config,
            "note": row.note,
            "value": row.value,
            "median_seconds": row.median_s,
            "runs": [
                {"ok": r.ok, "wall_seconds": r.wall_seconds, "peak_rss_bytes": r.peak_rss_bytes,
                 "error": r.error, **r.result}
                for r in row.runs
            ],
        }

    report = {
        "workload": {"name": workload.name, "t": workload.t, "height": workload.height,
                     "width": workload.width, "d": workload.d, "seed": workload.seed,
                     "matrix_bytes": workload.input_bytes},
        "repeats": args.repeats,
        "machine": machine,
        "filesystem": filesystem,
        "render_seconds": render.result["seconds"],
        "record": [row_json(row) for row in record_rows],
        "fsync_probe": fsync,
        "inputs": [row_json(row) for row in input_rows.values()],
        "inflate_floor": inflate.result if inflate is not None and inflate.ok else None,
        "mlr_stages": stages.result if stages is not None and stages.ok else None,
        "floors": floors,
        "agreement": agree,
    }
    session.write_report(args.json, report)

    every_row = list(input_rows.values()) + record_rows
    failed = [row.key for row in every_row if not row.note and
              (not row.runs or not all(r.ok for r in row.runs))]
    for name, run in (("inflate", inflate), ("stages", stages)):
        if run is not None and not run.ok:
            failed.append(name)
    if failed:
        log(f"failed: {', '.join(failed)}")
    return 1 if failed or (input_rows and not agree["passed"]) else 0


def main(argv: list | None = None) -> int:
    parser = bench_parser(
        __doc__, "memory.json", "a small workload (t = 40 frames of 160 x 120) for a smoke run"
    )
    parser.add_argument("--parts", type=comma_separated(PARTS), default=",".join(PARTS),
                        help=f"comma-separated subset of {','.join(PARTS)} (default both)")
    parser.add_argument("--dir", default=None,
                        help="where to make the temporary folder of recordings: the disk "
                        "being measured (default the system's temporary folder)")
    parser.add_argument("--every-samples", type=positive_int, default=None,
                        help='samples per run for durability "every" (default t: all of them)')
    parser.add_argument("--no-evict", action="store_true",
                        help="leave out the rows that evict the files from the page cache")
    parser.add_argument("--reference", help=argparse.SUPPRESS)  # a child's matrix to compare with
    return bench_main(parser, run_benchmark, CHILDREN, argv)


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Learning on a Dask cluster: mlr.distributed.learn on a LocalCluster against
mlr.Model.learn(method="exact") on one machine, in the same run.

Writes a memory of --recordings synthetic camera recordings (images made of a few
patterns and noise, stored as the recorder stores them) and learns two models from it,
each engine in a fresh child process and repeated:

* wide: the images at 48 x 64 (d = 3,072 > t): blocks of pixels;
* tall: the images at 24 x 32 (d = 768 < t): partitions of samples;

each on the cluster by both methods: exact (the Gram of the smaller side summed over the
pieces, min(t, d)^2 float64 values a piece) and randomized (each block's product A U
mapped over the pieces, s x l values a piece, certified to 1e-6).

Both engines decode the images (the single machine's input cache is removed before
each of its runs). The table gives the median wall time of learning (reading the
recordings included; the cluster's start apart), the peak resident memory of the
client and of the largest worker, the passes over the data, and the models'
agreement: eigenvalues and components against the single machine's.

    python bench/distributed_bench.py            # 8 recordings of 300 images, 2 workers
    python bench/distributed_bench.py --quick    # 4 recordings of 250 images

Prints a markdown table to stdout, progress to stderr, and writes the results as JSON
(--json, default bench/results/distributed.json). Exits 1 when a run failed or the
models disagree by more than 1e-6 in an eigenvalue.
"""

from __future__ import annotations

import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import (
    MB,
    RepeatedRuns,
    Session,
    bench_main,
    bench_parser,
    child_argv,
    log,
    machine_info,
    positive_int,
    set_log_name,
)

set_log_name("distributed_bench")
HEIGHT, WIDTH = 96, 128
SHAPES = {"wide": (48, 64), "tall": (24, 32)}
COMPONENTS = 20


def write_memory(root: Path, recordings: int, samples: int) -> None:
    import numpy as np

    import mlr

    rng = np.random.default_rng(0)
    patterns = rng.normal(0, 1, (12, HEIGHT, WIDTH, 3))
    weights = 40.0 * 0.8 ** np.arange(12)
    schema = mlr.Schema([mlr.Channel.image("camera", HEIGHT, WIDTH, 3), mlr.Channel.numeric("action", [2])])
    for r in range(recordings):
        with mlr.Recording.create(root, schema, label=f"run-{r:03d}", durability="close") as rec:
            for i in range(samples):
                z = rng.normal(0, 1, 12) * weights
                image = 120 + np.tensordot(z, patterns, 1) + rng.normal(0, 3, (HEIGHT, WIDTH, 3))
                rec.append(camera=np.clip(image, 0, 255).astype(np.uint8), action=[r, i])


def _peak_rss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def child_single(args, params: str) -> dict:
    import mlr

    shape = SHAPES[params]
    start = time.perf_counter()
    model = mlr.Model.learn(args.data, resize=shape, n_components=COMPONENTS, method="exact")
    seconds = time.perf_counter() - start
    out = Path(args.data).parent / f"single-{params}.mlr"
    model.save(out)
    report = model.card["learned"]["report"]
    return {"seconds": seconds, "client_peak": _peak_rss(), "worker_peak": 0, "passes": report["passes"] + 2,
            "model": str(out)}


def child_cluster(args, params: str) -> dict:
    from dask.distributed import Client, LocalCluster

    import mlr
    import mlr.distributed

    workload, method = params.split("-")
    shape = SHAPES[workload]
    start = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=40) as cluster, Client(cluster) as client:
        up = time.perf_counter() - start
        start = time.perf_counter()
        model = mlr.distributed.learn(args.data, client, resize=shape, n_components=COMPONENTS, method=method)
        seconds = time.perf_counter() - start
        workers = client.run(_peak_rss)
    out = Path(args.data).parent / f"cluster-{params}.mlr"
    model.save(out)
    report = model.card["learned"]["report"]
    return {"seconds": seconds, "startup": up, "client_peak": _peak_rss(), "worker_peak": max(workers.values()),
            "passes": report["passes"] + 2, "model": str(out), "side": model.card["learned"]["distributed"]["side"],
            "pieces": model.card["learned"]["distributed"]["pieces"], "method": report["method"],
            "blocks": report["blocks"], "bound": report["bound"], "certified": report["certified"]}


class Row(RepeatedRuns):
    def __init__(self, key: str):
        self.key, self.runs, self.note = key, [], ""


def run(args) -> int:
    import numpy as np

    import mlr

    session = Session()
    recordings, samples = (4, 250) if args.quick else (args.recordings, args.samples)
    rows, failed = [], False
    with tempfile.TemporaryDirectory(prefix="mlr-distributed-") as work:
        root = Path(work) / "memory"
        log(f"writing {recordings} recordings of {samples} images of {HEIGHT} x {WIDTH}")
        write_memory(root, recordings, samples)
        extra = ["--workers", str(args.workers)]
        for workload in SHAPES:
            def drop_cache():
                shutil.rmtree(root / ".mlr-cache", ignore_errors=True)

            single = Row(f"{workload}, one machine").measure(
                child_argv(__file__, f"single:{workload}", root, args.quick, extra), args.repeats, before=drop_cache)
            t = recordings * samples
            d = SHAPES[workload][0] * SHAPES[workload][1]
            rows.append((workload, t, d, single, {}))
            for method in ("exact", "randomized"):
                cluster = Row(f"{workload}, {args.workers} Dask workers, {method}").measure(
                    child_argv(__file__, f"cluster:{workload}-{method}", root, args.quick, extra), args.repeats)
                agreement = {}
                if single.good and cluster.good:
                    a = mlr.Model.load(single.good[-1].result["model"]).eigenspace
                    b = mlr.Model.load(cluster.good[-1].result["model"]).eigenspace
                    agreement = {
                        "eigenvalues": float(np.max(np.abs(b.eigenvalues - a.eigenvalues) / a.eigenvalues)),
                        "components": float(np.max(np.abs(b.components - a.components))),
                    }
                    failed |= agreement["eigenvalues"] > 1e-6
                else:
                    failed = True
                rows.append((workload, t, d, cluster, agreement))

    lines = ["| workload | engine | learning s (median) | cluster start s | client peak MB | largest worker "
             "peak MB | passes over the data | eigenvalues vs one machine | components vs one machine |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    results = []
    for workload, t, d, row, agreement in rows:
        is_cluster = "Dask" in row.key
        if not row.good:
            lines.append(f"| {workload} (t {t}, d {d}) | {row.key} | FAILED: {row.runs[-1].error} | | | | | | |")
            continue
        res = row.good[-1].result
        where = "exact"
        if is_cluster:
            where = f"{res['side']} side, {res['pieces']} pieces"
            if res["method"] == "randomized":
                where += f", {res['blocks']} blocks, certified {res['bound']:.1e}"
        lines.append(
            f"| {workload} (t {t}, d {d}) | {row.key} ({where}) | {row.median_of('seconds'):.2f} | "
            f"{row.median_of('startup') or 0:.2f} | {row.median_of('client_peak') / MB:.0f} | "
            f"{(row.median_of('worker_peak') or 0) / MB:.0f} | {res['passes']} | "
            + (f"{agreement.get('eigenvalues', float('nan')):.1e} | {agreement.get('components', float('nan')):.1e} |"
               if is_cluster else "— | — |"))
        results.append({"workload": workload, "t": t, "d": d, "engine": row.key,
                        "runs": [r.result for r in row.good], "agreement": agreement if is_cluster else None})
    text = "\n".join(lines)
    print(text)
    session.write_report(args.json, {"benchmark": "distributed", "machine": machine_info(mlr.cpu_info()),
                                     "recordings": recordings, "samples": samples, "workers": args.workers,
                                     "results": results, "table": text})
    return 1 if failed else 0


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "distributed.json", "4 recordings of 250 images")
    parser.add_argument("--recordings", type=positive_int, default=8, help="recordings in the memory (default 8)")
    parser.add_argument("--samples", type=positive_int, default=300, help="images per recording (default 300)")
    parser.add_argument("--workers", type=positive_int, default=2, help="Dask worker processes (default 2)")
    return bench_main(parser, run, {"single": child_single, "cluster": child_cluster}, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

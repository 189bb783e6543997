#!/usr/bin/env python3
"""Import and export throughput: samples a second of mlr's importers (LeRobot v3.0, a
ROS 1 bag, a ROS 2 MCAP bag, a robomimic HDF5 file) and of the LeRobot export, each
against a plain loop over the same library that reads (or encodes) the same values and
writes nothing, and against mlr's own recording speed for the same samples.

The workload: --samples frames of the forklift's 160 x 120 camera with its command
(the scripted expert's tours, recorded once), written in each format by the format's
own library. In one invocation, each measurement --repeats times, medians reported:

- mlr: the importer into a fresh memory (decode, check, PNG-encode, journal, staging
  and rename), or the export of the memory;
- plain loop: the same library reading every value (pyarrow and PyAV decoding every
  frame; rosbags deserialising every message and reshaping each image; h5py reading
  every array), or PyAV encoding every frame;
- record only: mlr.Recording.append of the decoded samples (durability "close"), the
  part of an import that is mlr's own writing.

    python bench/interop_bench.py             # 2000 samples, 3 repeats: about 3 minutes on 2 cores
    python bench/interop_bench.py --quick     # 100 samples, 1 repeat: about 15 seconds

Prints a markdown table to stdout, progress to stderr, and writes every timing to --json
(default bench/results/interop.json).
"""

from __future__ import annotations

import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import Session, bench_main, bench_parser, log, machine_info, positive_int, set_log_name

os.environ.setdefault("SVT_LOG", "1")


def timed(fn, repeats: int, fresh=None) -> list:
    out = []
    for _ in range(repeats):
        if fresh is not None:
            fresh()
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return out


def forklift_memory(root: Path, samples: int) -> Path:
    import gymnasium

    import mlr
    import mlr.envs  # noqa: F401

    seconds = max(2.0, samples / 10 / 4)  # four tours at 10 Hz
    mlr.collect(gymnasium.make("mlr/Forklift-v0", task="tour", time_limit=seconds), None, 4, root, progress=False)
    return root


def write_bags(memory: Path, work: Path) -> dict:
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    import mlr

    recordings = mlr.Memory.open(memory).recordings
    out = {}
    for kind in ("ros1", "mcap"):
        ros1 = kind == "ros1"
        ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        T = ts.types
        path = work / ("drive.bag" if ros1 else "drive_mcap")
        writer = Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
        with writer as w:
            image = w.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=ts)
            twist = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts)
            serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
            t = 1_700_000_000 * 10 ** 9
            for r in recordings:
                actions = r.numeric("action")
                for i in range(len(r)):
                    rgb = r.image("camera", i)
                    stamp = T["builtin_interfaces/msg/Time"](sec=t // 10 ** 9, nanosec=t % 10 ** 9)
                    header = T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="cam") if ros1 else \
                        T["std_msgs/msg/Header"](stamp=stamp, frame_id="cam")
                    msg = T["sensor_msgs/msg/Image"](header=header, height=rgb.shape[0], width=rgb.shape[1],
                                                     encoding="rgb8", is_bigendian=0, step=rgb.shape[1] * 3,
                                                     data=rgb.reshape(-1))
                    w.write(image, t, serialize(msg, "sensor_msgs/msg/Image"))
                    V3 = T["geometry_msgs/msg/Vector3"]
                    cmd = T["geometry_msgs/msg/Twist"](linear=V3(x=float(actions[i, 0]), y=0.0, z=0.0),
                                                       angular=V3(x=0.0, y=0.0, z=float(actions[i, 1])))
                    w.write(twist, t + 1_000_000, serialize(cmd, "geometry_msgs/msg/Twist"))
                    t += 100_000_000
        out[kind] = path
    return out


def write_robomimic(memory: Path, path: Path) -> Path:
    import h5py
    import numpy as np

    import mlr

    with h5py.File(path, "w") as f:
        for d, r in enumerate(mlr.Memory.open(memory).recordings):
            g = f.create_group(f"data/demo_{d}")
            g.attrs["num_samples"] = len(r)
            g.create_dataset("obs/camera", data=np.stack([r.image("camera", i) for i in range(len(r))]))
            g.create_dataset("obs/ir", data=r.numeric("ir"))
            g.create_dataset("actions", data=r.numeric("action"))
    return path


# ---- the plain loops ----

def plain_lerobot(dataset: Path) -> int:
    import av
    import pyarrow.parquet as pq

    n = 0
    for path in sorted((dataset / "data").glob("*/*.parquet")):
        table = pq.read_table(path)
        for key in ("observation.ir", "action"):
            table.column(key).combine_chunks().flatten().to_numpy()
        n += table.num_rows
    frames = 0
    for path in sorted((dataset / "videos").glob("*/*/*.mp4")):
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            for frame in container.decode(stream):
                frame.to_ndarray(format="rgb24")
                frames += 1
    assert frames == n, (frames, n)
    return n


def plain_rosbag(bag: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    n = 0
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/camera/image_raw":
                msg.data.reshape(msg.height, msg.width, 3).copy()
                n += 1
    return n


def plain_hdf5(path: Path) -> int:
    import h5py

    n = 0
    with h5py.File(path, "r") as f:
        for name in f["data"]:
            g = f["data"][name]
            for key in ("obs/camera", "obs/ir", "actions"):
                g[key][()]
            n += int(g.attrs["num_samples"])
    return n


def plain_encode(memory: Path, work: Path) -> int:
    import av

    import mlr

    n = 0
    for k, r in enumerate(mlr.Memory.open(memory).recordings):
        with av.open(str(work / f"plain-{k}.mp4"), "w") as out:
            stream = out.add_stream("libsvtav1", 10, options={"g": "2", "crf": "30", "preset": "12"})
            stream.pix_fmt = "yuv420p"
            stream.height, stream.width = r.schema.channel("camera").shape[:2]
            for i in range(len(r)):
                for packet in stream.encode(av.VideoFrame.from_ndarray(r.image("camera", i), format="rgb24")):
                    out.mux(packet)
                n += 1
            for packet in stream.encode():
                out.mux(packet)
    return n


def record_only(memory: Path, root: Path):
    """A function that records the memory's decoded samples afresh under root."""
    import mlr

    recordings = mlr.Memory.open(memory).recordings
    decoded = [(r.schema, [{c.name: (r.image(c.name, i) if c.kind == "image" else r.numeric(c.name)[i])
                            for c in r.schema.channels} for i in range(len(r))], r.time_stamps)
               for r in recordings]

    def write():
        for k, (schema, samples, stamps) in enumerate(decoded):
            with mlr.Recording.create(root, schema, label=f"r{k}", durability="close") as rec:
                for values, t in zip(samples, stamps):
                    rec.append(time_stamp=float(t), **values)
    return write


def run(args) -> int:
    import mlr
    from mlr.interop import export_lerobot, import_lerobot, import_robomimic, import_rosbag

    set_log_name("interop")
    session = Session()
    samples, repeats = (100, 1) if args.quick else (args.samples, args.repeats)
    rows, report = [], {}
    with tempfile.TemporaryDirectory(prefix="mlr-interop-") as tmp:
        work = Path(tmp)
        log(f"recording {samples} samples of the forklift")
        memory = forklift_memory(work / "memory", samples)
        n = len(mlr.Memory.open(memory))
        log(f"{n} samples; writing them as LeRobot v3.0, ROS bags and robomimic HDF5")
        dataset = export_lerobot(memory, work / "dataset")
        bags = write_bags(memory, work)
        hdf5 = write_robomimic(memory, work / "demo.hdf5")
        target = work / "target"

        def fresh():
            shutil.rmtree(target, ignore_errors=True)

        floor = timed(record_only(memory, target), repeats, fresh)
        cases = [
            ("LeRobot v3.0 import (AV1 video)", lambda: import_lerobot(dataset, target),
             lambda: plain_lerobot(dataset), "pyarrow + PyAV decode"),
            ("ROS 1 bag import", lambda: import_rosbag(bags["ros1"], target, image="/camera/image_raw",
                                                       command="/cmd_vel"),
             lambda: plain_rosbag(bags["ros1"]), "rosbags AnyReader + deserialize"),
            ("ROS 2 MCAP import", lambda: import_rosbag(bags["mcap"], target, image="/camera/image_raw",
                                                        command="/cmd_vel"),
             lambda: plain_rosbag(bags["mcap"]), "rosbags AnyReader + deserialize"),
            ("robomimic HDF5 import", lambda: import_robomimic(hdf5, target), lambda: plain_hdf5(hdf5),
             "h5py read"),
            ("LeRobot v3.0 export (AV1)", lambda: export_lerobot(memory, target),
             lambda: plain_encode(memory, work), "PyAV encode (SVT-AV1)"),
        ]
        for name, ours, plain, plain_name in cases:
            log(name)
            mine = timed(ours, repeats, fresh)
            theirs = timed(plain, repeats)
            m, p, f = statistics.median(mine), statistics.median(theirs), statistics.median(floor)
            report[name] = {"mlr_s": mine, "plain_s": theirs, "record_only_s": floor, "samples": n}
            rows.append(f"| {name} | {n / m:,.0f} | {n / p:,.0f} ({plain_name}) | {p / m:.2f} | {n / f:,.0f} |")
    table = "\n".join(["| workload | mlr, samples/s | plain loop, samples/s | plain / mlr time | "
                       "mlr recording alone, samples/s |", "|---|---:|---:|---:|---:|"] + rows)
    print(f"{n} samples of 160 x 120 RGB with their commands; median of {repeats}\n")
    print(table)
    session.write_report(args.json, {"benchmark": "interop", "machine": machine_info(mlr.cpu_info()),
                                     "samples": n, "repeats": repeats, "results": report, "table": table})
    return 0 if all(math.isfinite(v["mlr_s"][0]) for v in report.values()) else 1


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "interop.json", "100 samples, 1 repeat")
    parser.add_argument("--samples", type=positive_int, default=2000, help="samples in the workload (default 2000)")
    return bench_main(parser, run, argv=argv)


if __name__ == "__main__":
    sys.exit(main())

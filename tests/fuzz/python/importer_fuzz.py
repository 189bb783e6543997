#!/usr/bin/env python3
"""Fuzz targets for the Python importers (mlr.interop), with atheris (libFuzzer for
Python). Each target takes a valid source the tests' own writers make (a ROS 1 bag, a
ROS 2 bag in MCAP and in sqlite3, a LeRobot v3.0 dataset with image columns, a robomimic
HDF5 file), replaces one of its files by the fuzzer's input, and imports it into a new
memory.

What an importer may answer bad input with: mlr.FormatError, FileNotFoundError (a
missing part), and a RequestError (a ValueError) for something asked for that is not
there. Anything else escaping is a finding, a library's bare
ValueError or OSError included, as
is a recording in the memory after an import that failed (imports are all or nothing),
or a recording that does not pass its own check after one that succeeded.

    python tests/fuzz/python/importer_fuzz.py --list
    python tests/fuzz/python/importer_fuzz.py --corpus DIR [--prefix P]  # seeds, DIR/<P><target>/
    python tests/fuzz/python/importer_fuzz.py TARGET [libFuzzer options] [corpus dirs or files]

scripts/fuzz.sh runs them as its py_<target> targets, beside the C++ ones.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Callable, Dict, NamedTuple

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "python"))  # the tests' writers


class Target(NamedTuple):
    make: Callable[[Path], Path]  # writes a valid source under a folder; returns the path to import
    fuzzed: str  # the file, relative to the folder, that the fuzzer's input replaces
    run: Callable[[Path, Path], object]  # imports the source into the memory


def _bag(kind: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        from test_interop_rosbag import bag_path, write_bag

        return write_bag(bag_path(folder, kind), kind)

    return make


def _import_bag(source: Path, memory: Path):
    from mlr.interop import import_rosbag

    return import_rosbag(source, memory, image="/camera/image_raw", command="/cmd_vel",
                         topics=["range=/range", "odom=/odom"])


def _lerobot(folder: Path) -> Path:
    import numpy as np
    from lerobot_format import write_dataset

    rng = np.random.default_rng(7)
    episodes = []
    for e in range(2):
        n = 4 + e
        episodes.append({"images": {"observation.images.front": [np.full((6, 8, 3), 10 * k, np.uint8) for k in range(n)]},
                         "numbers": {"observation.state": rng.normal(size=(n, 3)).astype(np.float32),
                                     "action": rng.normal(size=(n, 2)).astype(np.float64)},
                         "dtypes": {"observation.state": "float32", "action": "float64"}, "task": e % 2})
    return write_dataset(folder / "ds", episodes, fps=10, version="v3.0", images_as="image", tasks=["pick", "place"])


def _import_lerobot(source: Path, memory: Path):
    from mlr.interop import import_lerobot

    return import_lerobot(source, memory)


def _robomimic(folder: Path) -> Path:
    import h5py
    import numpy as np

    path = folder / "demos.hdf5"
    rng = np.random.default_rng(3)
    with h5py.File(path, "w") as f:
        for i, n in enumerate([3, 4]):
            g = f.create_group(f"data/demo_{i}")
            g.attrs["num_samples"] = n
            g["actions"] = rng.uniform(-1, 1, (n, 2))
            g["obs/agentview_image"] = rng.integers(0, 256, (n, 4, 6, 3), dtype=np.uint8)
            g["obs/eef_pos"] = rng.normal(size=(n, 3)).astype(np.float32)
        f["data"].attrs["env_args"] = '{"env_name": "Lift", "env_kwargs": {"control_freq": 20}}'
        f["mask/train"] = np.array(["demo_0"], dtype="S")
    return path


def _import_robomimic(source: Path, memory: Path):
    from mlr.interop import hdf5

    hdf5.PROBE_TIMEOUT_S = 3.0  # a file libhdf5 hangs on is answered well inside the fuzzer's -timeout
    return hdf5.import_robomimic(source, memory)


TARGETS: Dict[str, Target] = {
    "rosbag1": Target(_bag("ros1"), "drive.bag", _import_bag),
    "rosbag2_mcap": Target(_bag("mcap"), "drive_mcap/drive_mcap.mcap", _import_bag),
    "rosbag2_sqlite3": Target(_bag("sqlite3"), "drive_sqlite3/drive_sqlite3.db3", _import_bag),
    "rosbag2_metadata": Target(_bag("mcap"), "drive_mcap/metadata.yaml", _import_bag),
    "lerobot_info": Target(_lerobot, "ds/meta/info.json", _import_lerobot),
    "lerobot_tasks": Target(_lerobot, "ds/meta/tasks.parquet", _import_lerobot),
    "lerobot_episodes": Target(_lerobot, "ds/meta/episodes/chunk-000/file-000.parquet", _import_lerobot),
    "lerobot_data": Target(_lerobot, "ds/data/chunk-000/file-000.parquet", _import_lerobot),
    "robomimic": Target(_robomimic, "demos.hdf5", _import_robomimic),
}


def write_corpus(out: Path, prefix: str = "") -> None:
    """Each target's seeds, in out/<prefix><target>/: its valid file whole, and cut to a
    half and to a tenth."""
    for name, target in TARGETS.items():
        with tempfile.TemporaryDirectory() as tmp:
            target.make(Path(tmp))
            data = (Path(tmp) / target.fuzzed).read_bytes()
        seeds = out / (prefix + name)
        seeds.mkdir(parents=True, exist_ok=True)
        for keep, suffix in ((1.0, "whole"), (0.5, "half"), (0.1, "tenth")):
            (seeds / f"{name}-{suffix}").write_bytes(data[: max(1, int(len(data) * keep))])
        print(f"{name}: {len(data)} bytes, 3 seeds in {seeds}")


class Finding(AssertionError):
    """What the fuzzer reports: an import that broke its contract."""


def answers_bad_input(e: BaseException) -> bool:
    """Whether e is what an importer documents for bad input: a FormatError (naming the
    file), a missing part (FileNotFoundError), or a RequestError for something asked for
    that is not there ("import rosbag: ... has no topic '/cmd_vel'"). A bare
    ValueError or OSError from a library underneath is not."""
    import mlr
    from mlr.interop.staging import RequestError

    return isinstance(e, (mlr.FormatError, RequestError, FileNotFoundError))


def main(argv) -> None:
    if len(argv) >= 2 and argv[1] == "--list":
        print("\n".join(TARGETS))
        return
    if len(argv) in (3, 5) and argv[1] == "--corpus":
        write_corpus(Path(argv[2]), argv[4] if len(argv) == 5 and argv[3] == "--prefix" else "")
        return
    if len(argv) < 2 or argv[1] not in TARGETS:
        sys.exit(f"usage: {argv[0]} --list | --corpus DIR [--prefix P] | TARGET [libFuzzer options]; targets: {', '.join(TARGETS)}")
    import atheris

    name = argv[1]
    # instrumented for coverage: mlr's importers and the pure-Python readers under them
    # (rosbags, and ruamel.yaml for a bag's metadata); pyarrow and h5py are compiled
    with atheris.instrument_imports(include=["mlr", "rosbags", "ruamel"]):
        import mlr.interop  # noqa: F401
        import rosbags.highlevel  # noqa: F401
        import rosbags.rosbag1  # noqa: F401
        import rosbags.rosbag2  # noqa: F401
        import rosbags.typesys  # noqa: F401
    target = TARGETS[name]
    base = Path(tempfile.mkdtemp(prefix=f"mlr-pyfuzz-{name}-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None))
    template = base / "template"
    template.mkdir()
    source = target.make(template)
    relative = source.relative_to(template)
    scratch = base / "scratch"

    def test_one_input(data: bytes) -> None:
        shutil.rmtree(scratch, ignore_errors=True)
        shutil.copytree(template, scratch / "source")
        (scratch / "source" / target.fuzzed).write_bytes(data)
        memory = scratch / "memory"
        try:
            target.run(scratch / "source" / relative, memory)
        except (ValueError, OSError) as e:
            if not answers_bad_input(e):
                raise
            if memory.exists() and len(mlr.Memory.open(memory).recordings) > 0:
                raise Finding("an import that failed left recordings in the memory") from None
            return
        for recording in mlr.Memory.open(memory).recordings:
            problems = recording.check()
            if problems:
                raise Finding(f"an imported recording fails its check: {problems}")

    import mlr

    try:
        atheris.Setup([argv[0], *argv[2:]], test_one_input)
        atheris.Fuzz()
    finally:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv)

"""The seed author's recording layout, read and written.

A seed-layout recording is a folder named by its time-stamp label holding one
cv::FileStorage XML file per sample, ``data_%04d.xml``, beside
``camera_images/camera_image_%04d.png``. Each file has the keys of ``SEED_KEYS``.
Every file is checked by mlr's own strict reader before anything is written; none is
handed to OpenCV's FileStorage, which can crash on truncated input.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, List, Union

from mlr import _core
from mlr._progress import ProgressBar

SEED_KEYS = tuple(_core.seed_keys())
_PathLike = Union[str, "os.PathLike[str]"]


def is_seed_recording(folder: _PathLike) -> bool:
    """Whether folder holds seed-layout sample files (data_<digits>.xml)."""
    return bool(_core.is_seed_recording(str(folder)))


def seed_recordings(source: _PathLike) -> List[Path]:
    """The seed-layout recordings at source: source itself if it is one, else the
    folders directly under it that are (sorted by name)."""
    source = Path(source)
    if not source.is_dir():
        raise FileNotFoundError(f"{source}: expected a folder of seed-layout recordings")
    if is_seed_recording(source):
        return [source]
    return sorted(p for p in source.iterdir() if p.is_dir() and not p.name.startswith(".") and is_seed_recording(p))


def import_seed(
    source: _PathLike,
    root: _PathLike,
    *,
    skip_bad: bool = False,
    dtype: str = "float64",
    rate_hz: float = 1.0,
    label: str = "",
    progress: bool = False,
) -> Dict[str, object]:
    """Imports one seed-layout recording folder as a native recording ROOT/<label>.

    The recording gets the forklift schema (``Schema.forklift``, the image size taken
    from the first image) plus an int64 channel ``data_index``; samples go in
    data_index order, and a sample's time stamp is data_index / rate_hz seconds (the
    layout keeps no clock; the paper recorded at 1 Hz). PNG images are stored byte for
    byte. With skip_bad, a sample whose file or image is bad is left out and listed in
    the result's "skipped"; otherwise the first one raises mlr.FormatError and nothing
    is written. The recording appears under its label only once complete.

    Returns {"recording": path, "samples": count, "skipped": ["file: reason", ...]}.
    """
    bar = ProgressBar(f"importing {Path(source).name}") if progress else None
    try:
        return _core.import_seed(str(source), str(root), skip_bad, dtype, float(rate_hz), label,
                                 bar.update if bar else None)
    finally:
        if bar:
            bar.close()


def export_seed(recording: _PathLike, dest: _PathLike, *, progress: bool = False) -> Path:
    """Writes a native recording in the seed layout as DEST/<label>/ and returns it.

    The recording needs the forklift's channels: camera (an image), ir (8 values),
    pose (3) and action (3, the command; "command" in older recordings). data_index is the recording's data_index channel if it
    has one, else the sample index. Values are written as doubles (exact); images are
    copied byte for byte after their checksums are verified. The files go through
    OpenCV's own FileStorage writer, so the seed's code reads them.
    """
    bar = ProgressBar(f"exporting {Path(recording).name}") if progress else None
    try:
        return Path(_core.export_seed(str(recording), str(dest), bar.update if bar else None))
    finally:
        if bar:
            bar.close()

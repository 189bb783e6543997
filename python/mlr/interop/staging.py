"""Imported episodes written into a memory all at once, or not at all.

Every importer (LeRobot, ROS bags, HDF5) reads its source as a sequence of
``Episode``s and hands them to ``write_episodes``. The recordings are built in a hidden
staging folder inside the memory's root (``.mlr-staging-*``, which the memory does not
read), each closed and flushed to disk; only when every episode has been read without
error are they moved under their labels, one rename each. An error anywhere (a
truncated file, a bad value, an interrupt) removes the staging folder: the memory holds
what it held before.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Tuple, Union

import numpy as np

from mlr import _core
from mlr._progress import ProgressBar
from mlr.memory import Recording

_PathLike = Union[str, "os.PathLike[str]"]
_counter = itertools.count()

Sample = Tuple[float, Dict[str, np.ndarray]]  # (time stamp in seconds, {channel: values})


@dataclass
class Episode:
    """One recording to be: its label, channels, rate, provenance and samples.

    ``samples`` is iterated once, lazily, so that a large source is never held whole;
    ``length`` (if known) drives the progress bar. ``source`` is stored as the
    recording's source (JSON): the format, the file and the position in it that each
    recording came from.
    """

    label: str
    channels: List[_core.Channel]
    samples: Iterable[Sample]
    source: dict
    rate_hz: float = 0.0
    length: Optional[int] = None
    dropped: Dict[str, int] = field(default_factory=dict)  # messages left out, by reason


def _fsync_folder(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_tree(path: Path) -> None:
    """Forces every file and folder under path (and path) to disk."""
    for folder, _, files in os.walk(path):
        for name in files:
            fd = os.open(os.path.join(folder, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_folder(Path(folder))


_STAGING = re.compile(r"\.mlr-staging-(\d+)-")


def staging_folder(parent: Path, name: str = "") -> Path:
    """A new hidden staging folder in parent, after removing those that processes no
    longer running left there (an import or export killed half-way)."""
    for old in parent.glob(".mlr-staging-*"):
        match = _STAGING.match(old.name)
        if match and int(match.group(1)) != os.getpid():
            try:
                os.kill(int(match.group(1)), 0)
            except ProcessLookupError:
                shutil.rmtree(old, ignore_errors=True)
            except PermissionError:  # another user's live process
                pass
    folder = parent / f".mlr-staging-{os.getpid()}-{next(_counter)}{'-' + name if name else ''}"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    return folder


# Array dtypes and the channel dtype each is stored as: the values kept exactly (wider
# where mlr has no such dtype; bool as uint8).
DTYPES = {"float32": "float32", "float64": "float64", "float16": "float32", "int64": "int64", "int32": "int32",
          "int16": "int32", "int8": "int32", "uint8": "uint8", "uint16": "int32", "uint32": "int64", "bool": "uint8"}


def channel_dtype(dtype, where: str) -> str:
    """The channel dtype that holds values of dtype exactly; FormatError for any other."""
    try:
        name = np.dtype(dtype).name
    except TypeError:
        name = str(dtype)
    if name not in DTYPES:
        raise _core.FormatError(f"{where}: values of dtype {name} are not numbers mlr stores "
                                f"(it stores {', '.join(sorted(DTYPES))})")
    return DTYPES[name]


def _position(at) -> str:
    """(sample, value, ...) as words."""
    at = [int(i) for i in at]
    return f"sample {at[0]}" + (f", value {at[1]}" if len(at) == 2 else f", value {tuple(at[1:])}" if len(at) > 2 else "")


def convert(values, dtype: str, where: str) -> np.ndarray:
    """values as dtype, refusing any change of value: a float that is not whole (or out
    of range, or not finite) into an integer, an integer out of the range, a string. A
    float narrowed to float32 keeps its nearest value, as the formats themselves cast."""
    array = np.asarray(values)
    target = np.dtype(dtype)
    if array.dtype == target:
        out = array
    elif array.dtype.kind in "biuf" and np.can_cast(array.dtype, target, "safe"):
        out = array.astype(target)
    elif array.dtype.kind == "f" and target.kind == "f":
        out = array.astype(target)
    elif array.dtype.kind in "biuf" and target.kind in "iu":
        info = np.iinfo(target)
        wide = array.astype(np.float64) if array.dtype.kind == "f" else array
        bad = ~np.isfinite(wide) if array.dtype.kind == "f" else np.zeros(array.shape, bool)
        with np.errstate(invalid="ignore"):
            bad |= (wide < info.min) | (wide > info.max)
            if array.dtype.kind == "f":
                bad |= wide != np.round(wide)
        if bad.any():
            at = np.unravel_index(int(np.flatnonzero(bad.reshape(-1))[0]), array.shape)
            raise _core.FormatError(f"{where}: {array[at]!r} at {_position(at)} is not a {target.name}")
        out = array.astype(target)
    else:
        raise _core.FormatError(f"{where}: values of dtype {array.dtype} where {target.name} numbers were expected")
    if out.dtype.kind == "f" and not np.all(np.isfinite(out)):
        at = np.unravel_index(int(np.flatnonzero(~np.isfinite(out).reshape(-1))[0]), out.shape)
        raise _core.FormatError(f"{where}: a value that is not finite at {_position(at)}")
    return out


class RequestError(ValueError):
    """An import asked for what its source does not have (a topic, field, demo, episode
    or key) or gave an option out of range: the caller's to change, where a FormatError
    is the file's fault. A ValueError, as before."""


def positive_rate(rate_hz, what: str) -> float:
    """rate_hz as a float > 0 and finite, or a ValueError naming what."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise RequestError(f"{what}: expected a rate in Hz, got {rate_hz!r}") from None
    if not (rate > 0 and math.isfinite(rate)):
        raise RequestError(f"{what}: expected a rate > 0 Hz, got {rate_hz!r}")
    return rate


# the errors a source's reader may raise on input it did not expect; each becomes a
# FormatError naming the episode and sample (the reader names its file and row where it can)
_MALFORMED = (TypeError, KeyError, AttributeError, IndexError, ZeroDivisionError, OverflowError, RecursionError,
              UnicodeDecodeError, ValueError)


def write_episodes(root: _PathLike, episodes: Iterable[Episode], *, what: str, total: Optional[int] = None,
                   labels: Optional[List[str]] = None,
                   progress: Union[bool, Callable[[float], None]] = False) -> dict:
    """Writes the episodes as recordings ROOT/<label>, all of them or none.

    what: the source's name for messages and the progress bar. total: the number of
    samples to come, for the progress bar. labels: the episodes' labels, where known
    before reading them (checked first). Raises FileExistsError if a label is taken in
    the memory or repeated, mlr.FormatError naming the episode and sample for anything
    the source's reader or the recording refuses, and for an episode with no sample;
    any error leaves the memory as it was. Returns {"recordings": [paths], "samples":
    count, "dropped": {reason: count}}.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)

    def check(label: str, seen) -> None:
        if label in seen:
            raise FileExistsError(f"{what}: two episodes would both be recording {label!r}")
        if (root / label).exists():
            raise FileExistsError(f"{what}: {root / label} exists already; import into another memory or give "
                                  "another --label")

    for k, label in enumerate(labels or []):
        check(label, labels[:k])
    staging = staging_folder(root)
    bar = ProgressBar(f"importing {what}") if progress is True else None
    report_progress = bar.update if bar is not None else (progress if callable(progress) else None)
    done: List[str] = []
    dropped: Dict[str, int] = {}
    written = 0
    moved: List[str] = []
    iterator = iter(episodes)
    try:
        while True:
            try:
                episode = next(iterator)
            except StopIteration:
                break
            except (_core.FormatError, FileNotFoundError, FileExistsError, ImportError):
                raise
            except _MALFORMED as e:
                raise _core.FormatError(f"{what}: malformed input ({type(e).__name__}: {e})") from None
            check(episode.label, done)
            done.append(episode.label)
            schema = _core.Schema(episode.channels)
            try:
                recording = Recording.create(staging, schema, label=episode.label, rate_hz=float(episode.rate_hz),
                                             source=json.dumps(episode.source, sort_keys=True), durability="close")
            except ValueError as e:  # a source or a schema from the input that a recording cannot hold
                raise _core.FormatError(f"{what}: {episode.label}: {e}") from None
            samples = iter(episode.samples)
            count = 0
            try:
                for time_stamp, values in samples:
                    try:
                        recording.append(time_stamp=float(time_stamp), **values)
                    except ValueError as e:
                        raise _core.FormatError(f"{what}: {episode.label} sample {count}: {e}") from None
                    count += 1
                    written += 1
                    if report_progress is not None and total:
                        report_progress(written / total)
            except (_core.FormatError, FileNotFoundError, FileExistsError, ImportError):
                raise
            except _MALFORMED as e:
                raise _core.FormatError(f"{what}: {episode.label} sample {count}: malformed input "
                                        f"({type(e).__name__}: {e})") from None
            finally:
                close = getattr(samples, "close", None)  # a generator's files, closed now rather than later
                if close is not None:
                    close()
                recording.close()
            for reason, n in episode.dropped.items():
                dropped[reason] = dropped.get(reason, 0) + n
            if count == 0:
                reasons = "; ".join(f"{n} {reason}" for reason, n in episode.dropped.items()) or "it holds none"
                raise _core.FormatError(f"{what}: {episode.label}: no sample to record ({reasons})")
        for label in done:  # checked again: another writer may have taken a label meanwhile
            check(label, [])
        try:
            for label in done:  # each recording appears whole, under its label
                os.rename(staging / label, root / label)
                moved.append(label)
        except OSError as e:
            for label in moved:  # put back what had moved: the memory as it was
                os.rename(root / label, staging / label)
            raise FileExistsError(f"{what}: could not move {label} into {root} ({e}); nothing was imported") from None
        _fsync_folder(root)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if bar is not None:
            bar.close()
    return {"recordings": [root / label for label in done], "samples": written, "dropped": dropped}


def safe_label(text: str) -> str:
    """A recording label from free text: ASCII letters and digits, '-', '_', '.' and '+'
    kept, anything else '_' (at most 120 characters)."""
    label = "".join(c if (c.isascii() and c.isalnum()) or c in "-_.+" else "_" for c in text).strip("._")
    return label[:120] or "episode"

"""Memory: crash-safe recordings of what a robot sensed and was told, and the
matrices learning and recognition take from them."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Union

import numpy as np

from mlr import _core
from mlr._learn import npy_header, parse_bytes
from mlr._progress import reporting

Channel = _core.Channel
Schema = _core.Schema
RecordingIssue = _core.RecordingIssue

_CACHE_FORMAT = 1
#: Bytes of rows a cache is built from at a time, without a memory_limit.
_CACHE_CHUNK_BYTES = 64 << 20


def _holds(path: Path, shape, dtype) -> bool:
    """Whether path is a whole .npy of this shape and dtype (its header and size; a
    damaged or partial file is not)."""
    try:
        got_shape, fortran, got_dtype, offset, size = npy_header(os.fspath(path))
    except (OSError, ValueError, EOFError):
        return False
    return (got_shape == tuple(shape) and got_dtype == dtype and not fortran and
            size == offset + int(np.prod(shape)) * dtype.itemsize)


_PathLike = Union[str, "os.PathLike[str]"]


class Recording:
    """One recording: a folder named by its time-stamp label holding recording.json,
    an append-only journal with a checksum per sample, and PNG images.

    Write with ``Recording.create`` (also a context manager); read with
    ``Recording.open``. A writer killed at any moment loses no sample whose
    ``append`` returned; see ``docs/recording-format.md`` for what each durability
    policy guarantees against power loss.
    """

    def __init__(self, writer=None, reader=None):
        self._writer = writer
        self._reader = reader

    # ---- writing ----

    @classmethod
    def create(
        cls,
        root: _PathLike,
        schema: Schema,
        *,
        label: str = "",
        rate_hz: float = 0.0,
        source: str = "",
        durability: Union[str, int] = "every",
    ) -> "Recording":
        """Starts a recording in ROOT/label (label empty: the current local time).

        durability: "every" (each append waits for the disk: nothing acknowledged is
        lost even on power loss), an integer N (the disk every N samples: at most the
        last N - 1 lost on power loss) or "close" (the disk on flush() and close()).
        Against a crash of the recording process no policy loses an acknowledged
        sample.
        """
        policy = f"every:{durability}" if isinstance(durability, int) else str(durability)
        writer = _core.RecordingWriter(str(root), schema, label, float(rate_hz), source, policy)
        return cls(writer=writer)

    def append(self, time_stamp: Optional[float] = None, **channels) -> int:
        """Appends one sample, every channel of the schema given by name, and returns
        its index once it is as durable as the policy says. Values are converted to the
        channel's dtype (integers must be whole and in range, floats finite); shapes must
        match. time_stamp: seconds (default: now). Raises ValueError naming the channel,
        what it expected and what came; nothing is written then."""
        if self._writer is None:
            raise ValueError("Recording.append: this recording was opened for reading")
        # every check and conversion is the C++ writer's (RecordingWriter::append)
        return self._writer.append_sample(channels, float("nan") if time_stamp is None else float(time_stamp))

    def flush(self) -> None:
        """Forces everything appended so far to disk."""
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> None:
        """Flushes and closes the recording (idempotent)."""
        if self._writer is not None:
            self._writer.close()

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- reading ----

    @classmethod
    def open(cls, path: _PathLike) -> "Recording":
        """Opens a recording for reading. Its journal is checked record by record; a
        corrupt record is reported in ``issues`` and skipped, never dropped silently.
        Raises mlr.FormatError for a folder that is not a recording."""
        return cls(reader=_core.RecordingReader(str(path)))

    def _read(self):
        if self._reader is None:
            # a writer's own recording: read what has been appended so far
            return _core.RecordingReader(self._writer.path)
        return self._reader

    @property
    def path(self) -> Path:
        return Path(self._writer.path if self._writer is not None else self._reader.path)

    @property
    def label(self) -> str:
        return self._writer.label if self._writer is not None else self._reader.label

    @property
    def schema(self) -> Schema:
        return self._writer.schema if self._writer is not None else self._reader.schema

    def __len__(self) -> int:
        return int(self._writer.size if self._writer is not None else self._reader.size)

    @property
    def info(self) -> dict:
        r = self._read()
        return {"label": r.label, "created": r.created, "rate_hz": r.rate_hz, "source": r.source,
                "samples": r.size, "channels": [c.name for c in r.schema.channels]}

    @property
    def issues(self) -> List[RecordingIssue]:
        return list(self._read().issues)

    @property
    def indices(self) -> np.ndarray:
        return self._read().indices

    @property
    def time_stamps(self) -> np.ndarray:
        return self._read().time_stamps

    def numeric(self, channel: str) -> np.ndarray:
        """A numeric channel for every readable sample: (samples, *shape) of its dtype."""
        return self._read().numeric(channel)

    def image(self, channel: str, i: int) -> np.ndarray:
        """The i-th readable sample's image, verified against its recorded checksum."""
        return self._read().image(channel, int(i))

    def check(self) -> List[RecordingIssue]:
        """Everything wrong: the journal (torn tail, corrupt records) and every image."""
        return list(self._read().check())

    def repair(self) -> List[RecordingIssue]:
        """Removes a torn journal tail, orphan images and temporary files; returns what
        it removed. Corrupt records and damaged images are reported by check(), not
        removed."""
        try:
            removed = list(_core.repair_recording(str(self.path)))
        except BlockingIOError as e:
            raise BlockingIOError(e.errno, f"{e.strerror} (the recording is still being written: its writer holds "
                                  "the journal's lock)", e.filename) from None
        if self._reader is not None:
            self._reader = _core.RecordingReader(str(self.path))
        return removed

    def __repr__(self) -> str:
        return f"mlr.Recording({self.label!r}, {len(self)} samples, {self.schema!r})"


class Memory:
    """All recordings under one root, as rows with provenance (recording, index, time
    stamp), and the matrices learning and recognition take.

    ``inputs(preprocess)`` decodes images on all threads and caches the matrix in
    ROOT/.mlr-cache (memory-mapped), keyed by the recordings' checksums and the
    transform, so that learning again reads at disk speed.
    """

    def __init__(self, core, skip_damaged: bool = False):
        self._core = core
        #: whether damaged samples were verified and left out (open(skip_damaged=True))
        self.skip_damaged = bool(skip_damaged)

    @classmethod
    def open(cls, root: _PathLike, *, skip_damaged: bool = False) -> "Memory":
        """Opens every recording under root. Folders that are not recordings are
        listed in ``skipped``. With skip_damaged, every image is verified now and
        samples whose image is missing or damaged are left out (listed in ``issues``);
        otherwise ``inputs`` raises mlr.FormatError naming the first such sample."""
        return cls(_core.Memory(str(root), skip_damaged), skip_damaged)

    @classmethod
    def of(cls, recordings: Sequence[_PathLike], *, skip_damaged: bool = False) -> "Memory":
        """The given recording folders, in the order given, wherever they lie: a memory
        with no root, whose inputs are not cached. A folder that is not a readable
        recording is listed in ``skipped``; skip_damaged as in open()."""
        if isinstance(recordings, (str, os.PathLike)):
            raise TypeError("Memory.of: expected a list of recording folders, got one path (use Memory.open for a root)")
        return cls(_core.Memory.of([os.fspath(r) for r in recordings], skip_damaged), skip_damaged)

    @property
    def root(self) -> Optional[Path]:
        """The folder the recordings were found under (None for Memory.of)."""
        return Path(self._core.root) if self._core.root else None

    @property
    def recordings(self) -> List[Recording]:
        return [Recording(reader=r) for r in self._core.recordings]

    @property
    def skipped(self) -> List[str]:
        return list(self._core.skipped)

    @property
    def issues(self) -> List[RecordingIssue]:
        return list(self._core.issues)

    def __len__(self) -> int:
        return int(self._core.size)

    @property
    def provenance(self) -> List[_core.Provenance]:
        """Where each row came from: recording label, sample index, time stamp."""
        return list(self._core.provenance)

    def inputs(self, preprocess: _core.Preprocess, *, cache: bool = True,
               progress: Union[bool, Callable[[float], None]] = False) -> np.ndarray:
        """Each row's feature vector under `preprocess`: (rows, d), uint8 for image
        transforms and uint8 channels, float32 otherwise. Cached (read-only, memory
        mapped; see input_file) unless cache=False or the memory has no root
        (Memory.of). progress: True draws a bar on stderr; a callable receives the
        fraction done."""
        floats = self._core.inputs_are_float(preprocess)
        shape = (len(self), preprocess.n_features)
        if not cache or self.root is None:
            with reporting("loading", progress) as report:
                out = np.empty(shape, np.float32 if floats else np.uint8)
                self._core.fill_inputs(preprocess, out, report)
            return out
        return np.load(self.input_file(preprocess, progress=progress), mmap_mode="r", allow_pickle=False)

    def input_file(self, preprocess: _core.Preprocess, *, memory_limit: Union[int, str, None] = None,
                   progress: Union[bool, Callable[[float], None]] = False) -> Path:
        """The .npy file of inputs(preprocess) in the memory's cache (root/.mlr-cache),
        keyed by the rows' checksums and the transform. Built where it is missing or
        damaged a chunk of rows at a time, written with plain writes (the file is never
        mapped), each chunk within a quarter of memory_limit bytes ("1GB"; default
        64 MiB), so a cache larger than memory builds within a bound; mlr.learn and
        Model.learn(memory_limit=) read it the same way."""
        if self.root is None:
            raise ValueError("Memory.input_file: a Memory.of(...) has no root to keep a cache in; use inputs()")
        budget = parse_bytes(memory_limit, "Memory.input_file: memory_limit") // 4 if memory_limit is not None \
            else _CACHE_CHUNK_BYTES
        dtype = np.dtype(np.float32 if self._core.inputs_are_float(preprocess) else np.uint8)
        shape = (len(self), preprocess.n_features)
        path = self._cache_path(preprocess)
        if _holds(path, shape, dtype):
            return path
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        rows = max(1, min(shape[0], budget // max(shape[1] * dtype.itemsize, 1)))
        try:
            with reporting("loading", progress) as report, open(tmp, "wb") as f:
                np.lib.format.write_array_header_1_0(
                    f, {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": shape})
                buffer = np.empty((rows, shape[1]), dtype)
                for first in range(0, shape[0], rows):
                    chunk = buffer[:min(rows, shape[0] - first)]
                    part = None if report is None else \
                        (lambda f, a=first, n=len(chunk): report((a + f * n) / shape[0]))
                    self._core.fill_inputs(preprocess, chunk, part, first)
                    f.write(memoryview(chunk).cast("B"))
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return path

    def outputs(self, channels: Union[str, Sequence[str]]) -> np.ndarray:
        """The named numeric channels of each row, concatenated: (rows, m) float32."""
        if isinstance(channels, str):
            channels = [channels]
        return self._core.outputs(list(channels))

    def _cache_path(self, preprocess: _core.Preprocess) -> Path:
        key = hashlib.sha256(
            f"{_CACHE_FORMAT}|{self._core.checksum}|{len(self)}|{preprocess.to_json()}|"
            f"{'|'.join(r.label for r in self._core.recordings)}".encode()
        ).hexdigest()[:24]
        return self.root / ".mlr-cache" / f"inputs-{key}.npy"

    def __repr__(self) -> str:
        where = repr(str(self.root)) if self.root is not None else "of"
        return f"mlr.Memory({where}, {len(self._core.recordings)} recordings, {len(self)} samples)"

"""LeRobot datasets (codebase versions v3.0 and v2.1), read into a memory and written
from one, with pyarrow and PyAV.

The layout (docs/interop.md has the details and sources):

    meta/info.json              fps, features (dtype, shape, names), path templates, totals
    meta/tasks.parquet          v3.0: task strings and their task_index (v2.1: tasks.jsonl)
    meta/episodes/*/*.parquet   v3.0: one row per episode: length, its data file, its video
                                file and from/to time stamps per camera (v2.1: episodes.jsonl)
    data/*/*.parquet            one row per frame: index, episode_index, frame_index,
                                timestamp, task_index and the non-video features (v2.1: one
                                file per episode)
    videos/<key>/*/*.mp4        v3.0: the camera's frames, episodes back to back (v2.1:
                                videos/chunk-*/<key>/episode_*.mp4, one per episode)

Import: each episode becomes a recording named <dataset>-ep<episode>; features become
channels with the prefixes "observation.images." and "observation." left off
("observation.images.top" -> "top", "observation.state" -> "state"; "action" stays);
the recording's source names the dataset, its version, the episode and its files, and
each sample keeps its frame_index and task_index as channels and its timestamp as its
time stamp. Video frames are decoded and matched by time stamp within ``tolerance_s``
(LeRobot's 1e-4 s); image features (PNG or JPEG bytes in the parquet) are decoded with
Pillow. Export writes v3.0 as LeRobot does: image channels as AV1 video (or H.264),
numbers exactly, meta/stats.json, and an ``mlr.time_stamp`` feature so that a round trip
keeps each sample's own time stamp.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from mlr import _core
from mlr.interop.staging import (DTYPES, Episode, RequestError, convert, fsync_tree, safe_label,
                                 staging_folder, write_episodes)
from mlr.interop.video import DEFAULT_CODEC, DEFAULT_CRF, VideoReader, VideoWriter
from mlr.memory import Memory

_PathLike = Union[str, "os.PathLike[str]"]

STANDARD = ("index", "episode_index", "frame_index", "timestamp", "task_index")
TIME_STAMP = "mlr.time_stamp"  # export: each sample's own time stamp (LeRobot's timestamp is frame / fps)
TOLERANCE_S = 1e-4  # LeRobot's default: a frame's time stamp must be this close to the asked one
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200
CHUNK_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
# v2.1: a file per episode
V2_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
V2_VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
VERSIONS = ("v3.0", "v2.1")
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise ImportError("mlr: LeRobot datasets need pyarrow: pip install 'mlr[lerobot]'") from None
    return pyarrow


def _bad(where, what: str) -> _core.FormatError:
    return _core.FormatError(f"{where}: {what}")


# ---- reading ----

class _Dataset:
    """A LeRobot dataset's metadata, checked: its features, tasks and episodes."""

    def __init__(self, root: Path):
        try:
            self._read(root)
        except (_core.FormatError, FileNotFoundError):
            raise
        except (TypeError, KeyError, AttributeError, IndexError, ValueError, OverflowError, RecursionError) as e:
            raise _bad(root / "meta", f"malformed metadata ({type(e).__name__}: {e})") from None

    def _read(self, root: Path) -> None:
        pa = _pyarrow()
        self.root = root
        info_path = root / "meta" / "info.json"
        if not info_path.is_file():
            raise FileNotFoundError(f"{root}: expected a LeRobot dataset (meta/info.json), found none")
        try:
            self.info = json.loads(info_path.read_text())
        except (ValueError, UnicodeDecodeError) as e:
            raise _bad(info_path, f"not JSON ({e})") from None
        if not isinstance(self.info, dict):
            raise _bad(info_path, "expected a JSON object")
        version = str(self.info.get("codebase_version", ""))
        match = re.fullmatch(r"v(\d+)\.(\d+)", version)
        if not match or match.group(1) not in ("2", "3"):
            raise _bad(info_path, f"expected codebase_version v3.x or v2.x, got {version!r}")
        self.version = version
        self.v3 = match.group(1) == "3"
        try:
            fps = self.info["fps"]
            features = self.info["features"]
        except KeyError as e:
            raise _bad(info_path, f"no {e.args[0]!r}") from None
        if not isinstance(fps, (int, float)) or isinstance(fps, bool):
            raise _bad(info_path, f"expected fps a number, got {fps!r}")
        self.fps = float(fps)
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise _bad(info_path, f"expected fps > 0, got {self.info['fps']!r}")
        if not isinstance(features, dict):
            raise _bad(info_path, "expected features as an object")
        self.features = features
        self.videos = [k for k, f in features.items() if isinstance(f, dict) and f.get("dtype") == "video"]
        self.images = [k for k, f in features.items() if isinstance(f, dict) and f.get("dtype") == "image"]
        self.numeric = [k for k, f in features.items() if isinstance(f, dict) and str(f.get("dtype")) in DTYPES
                        and k not in STANDARD and k != TIME_STAMP]
        self.skipped = sorted(k for k in features if k not in self.videos + self.images + self.numeric
                              and k not in STANDARD and k != TIME_STAMP)
        chunks = self.info.get("chunks_size", CHUNK_SIZE)
        if not (isinstance(chunks, int) and chunks > 0):
            raise _bad(info_path, f"expected chunks_size a whole number > 0, got {chunks!r}")
        self.chunks = chunks
        for key in ("data_path", "video_path"):
            if self.info.get(key) is not None and not isinstance(self.info[key], str):
                raise _bad(info_path, f"expected {key} as text, got {self.info[key]!r}")
        for key, f in features.items():
            if not isinstance(f, dict) or not isinstance(f.get("dtype"), str):
                raise _bad(info_path, f"feature {key!r}: expected an object with a dtype, got {f!r}")
            shape = f.get("shape", [1])
            if not (isinstance(shape, list) and shape and all(isinstance(v, int) and v >= 1 for v in shape)):
                raise _bad(info_path, f"feature {key!r}: expected a shape of whole numbers >= 1, got {shape!r}")
        self.tasks = self._tasks(pa)
        self.episodes = self._episodes(pa)

    # the shape (height, width, channels) of an image or video feature
    def image_shape(self, key: str) -> Tuple[int, int, int]:
        f = self.features[key]
        shape, names = list(f.get("shape") or []), f.get("names")
        if len(shape) != 3:
            raise _bad(self.root / "meta" / "info.json", f"feature {key!r}: expected an image shape of 3, got {shape}")
        if isinstance(names, list) and len(names) == 3 and names[0] in ("channels", "channel", "c"):
            shape = [shape[1], shape[2], shape[0]]
        elif shape[0] in (1, 3) and shape[2] not in (1, 3):
            shape = [shape[1], shape[2], shape[0]]
        h, w, c = (int(v) for v in shape)
        if c not in (1, 3):
            raise _bad(self.root / "meta" / "info.json", f"feature {key!r}: expected 1 or 3 colour channels, got {c}")
        return h, w, c

    def _tasks(self, pa) -> Dict[int, str]:
        meta = self.root / "meta"
        if self.v3:
            path = meta / "tasks.parquet"
            if not path.is_file():
                return {}
            table = _read_parquet(path)
            names = table.column_names
            text = next((n for n in ("task", "__index_level_0__") if n in names), None)
            if "task_index" not in names or text is None:
                raise _bad(path, f"expected columns task_index and task, got {', '.join(names)}")
            pairs = list(zip(table.column("task_index").to_pylist(), table.column(text).to_pylist()))
            where = path
        else:
            where = meta / "tasks.jsonl"
            pairs = [(line.get("task_index"), line.get("task")) for line in _jsonl(where, required=False)]
        for index, task in pairs:
            if not (isinstance(index, int) and index >= 0 and isinstance(task, str)):
                raise _bad(where, f"expected each task_index a whole number >= 0 and each task text, got "
                                  f"{index!r}: {task!r}")
        return dict(pairs)

    def _episodes(self, pa) -> List[dict]:
        meta = self.root / "meta"
        if self.v3:
            files = sorted((meta / "episodes").glob("*/*.parquet"))
            if not files:
                raise FileNotFoundError(f"{meta / 'episodes'}: expected the episodes' parquet files, found none")
            rows: List[dict] = []
            for path in files:
                table = _read_parquet(path)
                keep = [n for n in table.column_names if not n.startswith("stats/")]
                for row in table.select(keep).to_pylist():
                    row["_file"] = path
                    rows.append(row)
        else:
            path = meta / "episodes.jsonl"
            rows = [dict(line, _file=path) for line in _jsonl(path, required=True)]
        out = []
        for position, row in enumerate(rows):
            where = row["_file"]
            for key in ("episode_index", "length"):
                value = row.get(key)
                if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                    raise _bad(where, f"episode row {position}: expected {key} a whole number >= 0, got {value!r}")
            out.append(row)
        out.sort(key=lambda r: r["episode_index"])
        for a, b in zip(out, out[1:]):
            if a["episode_index"] == b["episode_index"]:
                raise _bad(b["_file"], f"episode {a['episode_index']} is listed twice")
        return out

    def data_files(self) -> List[Path]:
        files = sorted((self.root / "data").glob("*/*.parquet"))
        if not files:
            raise FileNotFoundError(f"{self.root / 'data'}: expected the dataset's parquet files, found none")
        return files

    def video_path(self, key: str, episode: dict) -> Tuple[Path, float]:
        """The mp4 of a camera for an episode, and the episode's first frame's time in it."""
        template = self.info.get("video_path")
        if not template:
            raise _bad(self.root / "meta" / "info.json", f"video feature {key!r} but no video_path")
        try:
            if self.v3:
                name = template.format(video_key=key, chunk_index=int(episode[f"videos/{key}/chunk_index"]),
                                       file_index=int(episode[f"videos/{key}/file_index"]))
                start = float(episode[f"videos/{key}/from_timestamp"])
            else:
                name = template.format(episode_chunk=episode["episode_index"] // self.chunks, video_key=key,
                                       episode_index=episode["episode_index"])
                start = 0.0
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise _bad(episode["_file"], f"episode {episode['episode_index']}: no video location for {key!r} ({e})") from None
        if not (math.isfinite(start) and 0 <= start < 1e7):
            raise _bad(episode["_file"], f"episode {episode['episode_index']}: {key} from_timestamp {start!r}")
        path = self.root / name
        if not path.is_file():
            raise FileNotFoundError(f"{path}: the video of {key!r} for episode {episode['episode_index']} is missing")
        return path, start


def _read_parquet(path: Path):
    pa = _pyarrow()
    try:
        return pa.parquet.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise _bad(path, f"not a readable parquet file ({e})") from None


def _jsonl(path: Path, required: bool) -> List[dict]:
    if not path.is_file():
        if required:
            raise FileNotFoundError(f"{path}: expected it in a v2 LeRobot dataset, found none")
        return []
    out = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            value = json.loads(line)
        except ValueError as e:
            raise _bad(f"{path}:{number}", f"not JSON ({e})") from None
        if not isinstance(value, dict):
            raise _bad(f"{path}:{number}", "expected a JSON object")
        out.append(value)
    return out


def _channel_names(dataset: _Dataset) -> Dict[str, str]:
    """Feature -> channel name: the prefixes left off where that names no other."""
    wanted = {}
    for key in dataset.videos + dataset.images + dataset.numeric:
        short = key
        for prefix in ("observation.images.", "observation."):
            if key.startswith(prefix) and len(key) > len(prefix):
                short = key[len(prefix):]
                break
        wanted[key] = short
    counts: Dict[str, int] = {}
    for short in list(wanted.values()) + ["frame_index", "task_index"]:
        counts[short] = counts.get(short, 0) + 1
    return {key: (short if counts[short] == 1 else key) for key, short in wanted.items()}


def _decode_image(cell, where: str, shape: Tuple[int, int, int], root: Path) -> np.ndarray:
    from PIL import Image

    data = cell.get("bytes") if isinstance(cell, dict) else cell
    if data is None and isinstance(cell, dict) and isinstance(cell.get("path"), str) and cell["path"]:
        path = Path(cell["path"])
        try:
            data = (path if path.is_absolute() else root / path).read_bytes()
        except OSError as e:
            raise _core.FormatError(f"{where}: cannot read the image file {cell['path']!r} ({e})") from None
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise _core.FormatError(f"{where}: expected an image's bytes (or a path), got {type(data).__name__}")
    try:
        with Image.open(io.BytesIO(data)) as picture:
            image = np.asarray(picture.convert("L" if shape[2] == 1 else "RGB"))
    except Exception as e:  # Pillow's errors, its decompression-bomb guard included
        raise _core.FormatError(f"{where}: not a readable image ({type(e).__name__}: {e})") from None
    image = image[:, :, None] if image.ndim == 2 else image
    if image.shape != shape:
        raise _core.FormatError(f"{where}: expected an image of {shape}, got {image.shape}")
    return image


def _episode_rows(dataset: _Dataset) -> Iterator[Tuple[int, Path, int, dict]]:
    """(episode_index, file, first row in the file, {column: values}) for each episode's rows, in file order."""
    if dataset.v3:
        paths = dataset.data_files()
    else:
        template = dataset.info.get("data_path")
        if not template:
            raise _bad(dataset.root / "meta" / "info.json", "no data_path")
        paths = []
        for e in dataset.episodes:
            try:
                name = template.format(episode_chunk=e["episode_index"] // dataset.chunks,
                                       episode_index=e["episode_index"])
            except (KeyError, IndexError, ValueError) as error:
                raise _bad(dataset.root / "meta" / "info.json", f"data_path {template!r}: {error!r}") from None
            path = dataset.root / name
            if not path.is_file():
                raise FileNotFoundError(f"{path}: the data of episode {e['episode_index']} is missing")
            paths.append(path)
    for path in paths:
        table = _read_parquet(path)
        if "episode_index" not in table.column_names:
            raise _bad(path, f"no episode_index column (it has {', '.join(table.column_names)})")
        episodes = _numeric_column(table, "episode_index", path, 0, 1, "int64")[:, 0]
        if len(episodes) == 0:
            continue
        cuts = np.flatnonzero(np.diff(episodes)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [len(episodes)]])
        for a, b in zip(starts, ends):
            yield int(episodes[a]), path, int(a), table.slice(int(a), int(b - a))


def _numeric_column(table, key: str, where: Path, first: int, size: int, dtype: str) -> np.ndarray:
    pa = _pyarrow()
    if key not in table.column_names:
        raise _bad(where, f"no column {key!r} (the features name it)")
    column = table.column(key).combine_chunks()
    if column.null_count:
        at = int(np.flatnonzero(column.is_null().to_numpy(zero_copy_only=False))[0])
        raise _bad(where, f"column {key!r}: a missing value at row {first + at}")
    try:
        if pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type) or pa.types.is_large_list(column.type):
            lengths = column.value_lengths().to_numpy(zero_copy_only=False) if hasattr(column, "value_lengths") else None
            values = column.flatten().to_numpy(zero_copy_only=False)
            if lengths is not None and np.any(lengths != size) or values.size != size * len(column):
                raise _bad(where, f"column {key!r}: expected {size} values per row from row {first}")
            out = values.reshape(len(column), size)
        else:
            if size != 1:
                raise _bad(where, f"column {key!r}: expected {size} values per row, got scalars")
            out = column.to_numpy(zero_copy_only=False).reshape(-1, 1)
    except pa.ArrowException as e:
        raise _bad(where, f"column {key!r} from row {first}: {e}") from None
    if out.dtype == object or out.dtype.kind not in "biuf":
        raise _bad(where, f"column {key!r} from row {first}: {column.type} values, not numbers")
    return convert(out, dtype, f"{where}: column {key!r} (its rows from {first}, the episode's sample 0)")


def read_lerobot(source: _PathLike, *, episodes: Optional[Sequence[int]] = None, label: Optional[str] = None,
                 tolerance_s: float = TOLERANCE_S) -> Tuple[Iterator[Episode], int, List[str], List[str]]:
    """The episodes of a LeRobot dataset as mlr Episodes (lazy: nothing is decoded until
    their samples are iterated), with the number of samples, the features left out and
    the recordings' labels."""
    root = Path(source)
    if not (isinstance(tolerance_s, (int, float)) and 0 <= tolerance_s < 1):
        raise RequestError(f"import lerobot: expected a tolerance in [0, 1) s, got {tolerance_s!r}")
    dataset = _Dataset(root)
    names = _channel_names(dataset)
    shapes = {k: dataset.image_shape(k) for k in dataset.videos + dataset.images}
    channels = []
    sizes = {}
    key = None
    try:  # a feature's name, shape or labels that a channel cannot have: info.json is wrong
        for key in dataset.videos + dataset.images:
            h, w, c = shapes[key]
            channels.append(_core.Channel.image(names[key], h, w, c))
        for key in dataset.numeric:
            f = dataset.features[key]
            shape = [int(v) for v in (f.get("shape") or [1])]
            sizes[key] = int(np.prod(shape))
            labels = f.get("names")
            labels = [str(n) for n in labels] if isinstance(labels, list) and len(labels) == sizes[key] \
                and all(isinstance(n, (str, int)) for n in labels) else []
            channels.append(_core.Channel.numeric(names[key], [sizes[key]], DTYPES[f["dtype"]], labels=labels))
    except (ValueError, TypeError, OverflowError) as e:
        raise _bad(dataset.root / "meta" / "info.json", f"feature {key!r}: {e}") from None
    channels.append(_core.Channel.numeric("frame_index", [1], "int64"))
    channels.append(_core.Channel.numeric("task_index", [1], "int64"))
    by_index = {e["episode_index"]: e for e in dataset.episodes}
    wanted = None if episodes is None else {int(e) for e in episodes}
    if wanted is not None and not wanted <= set(by_index):
        raise RequestError(f"import lerobot: {root} has no episode {sorted(wanted - set(by_index))[0]} "
                         f"(it has {len(by_index)}: {min(by_index, default=0)}..{max(by_index, default=-1)})")
    base = safe_label(label or root.resolve().name)
    has_time = TIME_STAMP in dataset.features
    readers: Dict[str, VideoReader] = {}

    def video(key: str, episode: dict) -> Tuple[VideoReader, float]:
        path, start = dataset.video_path(key, episode)
        reader = readers.get(key)
        if reader is None or reader.path != path:
            if reader is not None:
                reader.close()
            reader = readers[key] = VideoReader(path, shapes[key][2], tolerance_s)
            if start > 0:
                reader.seek(start)
        elif start < reader.position:  # an episode stored before the last one read
            reader.seek(start)
        return reader, start

    def samples(index: int, path: Path, first: int, table) -> Iterator[Tuple[float, dict]]:
        episode = by_index[index]
        n = table.num_rows
        if n != episode["length"]:
            raise _bad(path, f"episode {index}: {n} rows from row {first}, but its length is {episode['length']}")
        frames = _numeric_column(table, "frame_index", path, first, 1, "int64")[:, 0] \
            if "frame_index" in table.column_names else np.arange(n)
        if not np.array_equal(frames, np.arange(n)):
            at = int(np.flatnonzero(frames != np.arange(n))[0])
            raise _bad(path, f"episode {index}: frame_index {frames[at]} at row {first + at}, expected {at}")
        times = _numeric_column(table, "timestamp", path, first, 1, "float64")[:, 0] \
            if "timestamp" in table.column_names else frames / dataset.fps
        own = _numeric_column(table, TIME_STAMP, path, first, 1, "float64")[:, 0] if has_time else times
        tasks = _numeric_column(table, "task_index", path, first, 1, "int64")[:, 0] \
            if "task_index" in table.column_names else np.zeros(n, np.int64)
        numbers = {key: _numeric_column(table, key, path, first, sizes[key], DTYPES[dataset.features[key]["dtype"]])
                   for key in dataset.numeric}
        missing = [key for key in dataset.images if key not in table.column_names]
        if missing:
            raise _bad(path, f"no column {missing[0]!r} (the features name it)")
        pictures = {key: table.column(key).to_pylist() for key in dataset.images}
        cameras = {key: video(key, episode) for key in dataset.videos}
        for i in range(n):
            values = {names[key]: numbers[key][i] for key in dataset.numeric}
            for key in dataset.images:
                values[names[key]] = _decode_image(pictures[key][i], f"{path} row {first + i} {key!r}", shapes[key],
                                                   root)
            for key, (reader, start) in cameras.items():
                values[names[key]] = reader.frame_at(start + float(times[i]))
            values["frame_index"] = frames[i:i + 1]
            values["task_index"] = tasks[i:i + 1]
            yield float(own[i]), values

    def all_episodes() -> Iterator[Episode]:
        seen = set()
        try:
            for index, path, first, table in _episode_rows(dataset):
                if index not in by_index:
                    raise _bad(path, f"rows of episode {index} from row {first}, which meta/episodes does not list")
                if index in seen:
                    raise _bad(path, f"episode {index}: its rows are split (again from row {first})")
                seen.add(index)
                if wanted is not None and index not in wanted:
                    continue
                task_indices = sorted(set(_numeric_column(table, "task_index", path, first, 1, "int64")[:, 0].tolist())) \
                    if "task_index" in table.column_names else []
                unknown = [t for t in task_indices if t not in dataset.tasks]
                if unknown and dataset.tasks:
                    raise _bad(path, f"episode {index}: task_index {unknown[0]}, which the tasks do not list")
                source = {"format": "lerobot", "codebase_version": dataset.version, "dataset": str(root.resolve()),
                          "episode": index, "data_file": str(path.relative_to(root)),
                          "data_rows": [first, first + table.num_rows], "fps": dataset.fps,
                          "task_indices": task_indices, "tasks": [dataset.tasks.get(t, str(t)) for t in task_indices],
                          "robot_type": dataset.info.get("robot_type")}
                yield Episode(f"{base}-ep{index:06d}", channels, samples(index, path, first, table), source,
                              rate_hz=dataset.fps, length=table.num_rows)
            missing = (wanted if wanted is not None else set(by_index)) - seen
            if missing:
                raise _bad(root / "data", f"no rows of episode {sorted(missing)[0]}, which meta/episodes lists")
        finally:
            for reader in readers.values():
                reader.close()

    chosen = [e for e in dataset.episodes if wanted is None or e["episode_index"] in wanted]
    labels = [f"{base}-ep{e['episode_index']:06d}" for e in chosen]
    return all_episodes(), sum(e["length"] for e in chosen), dataset.skipped, labels


def import_lerobot(source: _PathLike, root: _PathLike, *, episodes: Optional[Sequence[int]] = None,
                   label: Optional[str] = None, tolerance_s: float = TOLERANCE_S, progress: bool = False) -> dict:
    """Imports a LeRobot dataset (a local folder, v3.0 or v2.1) into the memory at root,
    one recording per episode (``episodes``: only those), all of them or none.

    Raises FileNotFoundError for a missing part, mlr.FormatError naming the file and row
    (or time) of anything unreadable, and FileExistsError if a recording's label is taken
    in the memory (``label``: the recordings' prefix, default the dataset folder's name);
    the memory is left as it was. Returns {"recordings": [paths], "samples": count,
    "skipped_features": [...], "dropped": {}}.
    """
    chosen, total, skipped, labels = read_lerobot(source, episodes=episodes, label=label, tolerance_s=tolerance_s)
    report = write_episodes(root, chosen, what=Path(source).name, total=total, labels=labels, progress=progress)
    report["skipped_features"] = skipped
    return report


# ---- writing ----

def _feature_of(channel: _core.Channel, action: str) -> Tuple[str, dict]:
    if channel.kind == "image":  # 3 channels even for gray: LeRobot decodes video as RGB
        h, w, _ = channel.shape
        return f"observation.images.{channel.name}", {"dtype": "video", "shape": [h, w, 3],
                                                      "names": ["height", "width", "channels"]}
    if len(channel.shape) != 1:
        raise ValueError(f"export lerobot: channel {channel.name!r} has shape {tuple(channel.shape)}; LeRobot "
                         "features here are vectors")
    name = "action" if channel.name == action else (
        channel.name if channel.name.startswith("observation.") or channel.name.startswith("next.")
        else f"observation.{channel.name}")
    labels = list(channel.labels)
    return name, {"dtype": channel.dtype, "shape": [int(channel.shape[0])], "names": labels or None}


class _Stats:
    """Running min, max, mean, std and count of one feature, and its quantiles from a
    bounded, evenly thinned sample of its rows (images: per colour channel, over [0, 1],
    about 256 pixels of each frame, as LeRobot keeps them). Memory: at most 2 x KEEP rows."""

    KEEP = 100_000

    def __init__(self, image: bool):
        self.image = image
        self.n = 0
        self.total = self.squares = self.low = self.high = None
        self.kept: List[np.ndarray] = []
        self.kept_rows = 0
        self.stride = 1  # every stride-th row is kept
        self.seen = 0

    def add(self, values: np.ndarray) -> None:
        """An image (h, w, c), or rows of values (n, k)."""
        if self.image:
            v = values.reshape(-1, values.shape[-1]).astype(np.float64) / 255.0
            v = v[:: max(1, len(v) // 256)]
        else:
            v = np.asarray(values, np.float64).reshape(len(values), -1)
        if self.total is None:
            self.total, self.squares = v.sum(0), (v * v).sum(0)
            self.low, self.high = v.min(0), v.max(0)
        else:
            self.total, self.squares = self.total + v.sum(0), self.squares + (v * v).sum(0)
            self.low, self.high = np.minimum(self.low, v.min(0)), np.maximum(self.high, v.max(0))
        self.n += len(v)
        start = (-self.seen) % self.stride
        self.kept.append(v[start::self.stride])
        self.kept_rows += len(self.kept[-1])
        self.seen += len(v)
        if self.kept_rows > 2 * self.KEEP:  # thin by two: still evenly spread over what came
            merged = np.concatenate(self.kept)[::2]
            self.kept, self.kept_rows, self.stride = [merged], len(merged), self.stride * 2

    def result(self, count: int) -> dict:
        if self.total is None:
            return {"count": [int(count)]}
        mean = self.total / self.n
        out = {"min": self.low, "max": self.high, "mean": mean,
               "std": np.sqrt(np.maximum(self.squares / self.n - mean * mean, 0))}
        sample = np.concatenate(self.kept)
        for q in QUANTILES:
            out[f"q{int(round(q * 100)):02d}"] = np.quantile(sample, q, axis=0)
        shaped = {k: (a.reshape(-1, 1, 1) if self.image else a).tolist() for k, a in out.items()}
        shaped["count"] = [int(count)]
        return shaped


def _arrow_type(dtype: str, size: int):
    pa = _pyarrow()
    scalar = {"float32": pa.float32(), "float64": pa.float64(), "int32": pa.int32(), "int64": pa.int64(),
              "uint8": pa.uint8()}[dtype]
    return scalar if size == 1 else pa.list_(scalar, size)


def _hf_feature(dtype: str, size: int) -> dict:
    value = {"dtype": {"float32": "float32", "float64": "float64", "int32": "int32", "int64": "int64",
                       "uint8": "uint8"}[dtype], "_type": "Value"}
    # "Sequence", which datasets 3 (lerobot 0.3, v2.1) and datasets 4 (lerobot 0.4, v3.0) both read
    return value if size == 1 else {"feature": value, "length": size, "_type": "Sequence"}


def _tasks_table(tasks: List[str]):
    pa = _pyarrow()
    pandas = {"index_columns": ["task"], "column_indexes": [], "columns": [
        {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
         "metadata": None}]}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()})


def _write_jsonl(path: Path, lines: List[dict]) -> None:
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))


def _export_tasks(recordings, has_channel: bool, default: str, given: bool):
    """The dataset's task strings and, per recording, the map from its task_index
    channel's values to their index among them (None: every frame task 0). Recordings
    imported from LeRobot keep their tasks: their sources name each task_index's string."""
    if given or not has_channel:
        return [default], [None] * len(recordings)
    names: List[str] = []
    maps = []
    for r in recordings:
        try:
            source = json.loads(r.info["source"] or "{}")
            pairs = dict(zip(source["task_indices"], source["tasks"]))
        except (ValueError, KeyError, TypeError):
            return [default], [None] * len(recordings)  # not LeRobot's: one task
        used = sorted(set(r.numeric("task_index").reshape(-1).tolist())) if len(r) else []
        if any(t not in pairs for t in used):
            return [default], [None] * len(recordings)
        table = np.zeros(max(used, default=0) + 1, np.int64)
        for t in used:
            if pairs[t] not in names:
                names.append(pairs[t])
            table[t] = names.index(pairs[t])
        maps.append(table)
    return names or [default], maps


def export_lerobot(memory: _PathLike, dest: _PathLike, *, fps: Optional[float] = None, action: Optional[str] = None,
                   task: str = "", robot_type: Optional[str] = None, codec: str = DEFAULT_CODEC,
                   crf: int = DEFAULT_CRF, version: str = "v3.0", progress: bool = False) -> Path:
    """Writes the recordings of a memory as a LeRobot dataset at dest (a new folder):
    ``version`` "v3.0" (lerobot >= 0.4: episodes back to back in shared files) or "v2.1"
    (lerobot <= 0.3.3: a parquet and an mp4 per episode, jsonl metadata, per-episode stats).

    Channels become features: an image "camera" -> the video "observation.images.camera"
    (``codec`` "av1", LeRobot's default, or "h264"; ``crf``), the output (``action``:
    default "action", else "command") -> "action", any other numeric channel "x" ->
    "observation.x" (names already "observation.*" are kept). The recordings must share
    one schema; ``fps`` defaults to their rate (which must be a whole number of frames a
    second). frame_index and task_index channels (an imported dataset's) become the
    dataset's own columns; each sample's time stamp goes to ``mlr.time_stamp``. ``task``:
    the task string of every frame (default: the memory's folder name). The dataset
    appears at dest only when complete.
    """
    pa = _pyarrow()
    from mlr._progress import ProgressBar

    if version not in VERSIONS:
        raise ValueError(f"export lerobot: expected a version of {', '.join(VERSIONS)}, got {version!r}")
    v2 = version == "v2.1"
    mem = Memory.open(memory)
    recordings = mem.recordings
    if not recordings:
        raise ValueError(f"export lerobot: {mem.root} holds no readable recordings")
    schema = recordings[0].schema
    for r in recordings[1:]:
        if r.schema != schema:
            raise ValueError(f"export lerobot: recording {r.label!r} has other channels than {recordings[0].label!r} "
                             f"({r.schema!r} against {schema!r}); a dataset has one set of features")
    names = [c.name for c in schema.channels]
    if action is None:
        action = next((n for n in ("action", "command") if n in names), None)
    elif action not in names:
        raise ValueError(f"export lerobot: no channel {action!r} to be the action (channels: {', '.join(names)})")
    if fps is None:
        rates = {float(r.info["rate_hz"]) for r in recordings}
        if len(rates) != 1 or not next(iter(rates)) > 0:
            raise ValueError(f"export lerobot: the recordings' rates are {sorted(rates)}; give fps")
        fps = rates.pop()
    if not (fps > 0 and abs(fps - round(fps)) < 1e-6):
        raise ValueError(f"export lerobot: LeRobot needs a whole number of frames a second, got fps {fps!r}")
    fps = int(round(fps))
    dest = Path(dest)
    if dest.exists():
        raise FileExistsError(f"export lerobot: {dest} exists already")
    dest.parent.mkdir(parents=True, exist_ok=True)
    provenance = {"frame_index", "task_index"}
    channels = [c for c in schema.channels if c.name not in provenance]
    features: Dict[str, dict] = {}
    channel_of: Dict[str, _core.Channel] = {}
    for c in channels:
        key, feature = _feature_of(c, action)
        if key in features or key in STANDARD or key == TIME_STAMP:
            raise ValueError(f"export lerobot: channel {c.name!r} would be feature {key!r} twice")
        features[key] = feature
        channel_of[key] = c
    videos = [k for k, f in features.items() if f["dtype"] == "video"]
    for key in videos:
        h, w, _ = features[key]["shape"]
        if h % 2 or w % 2:
            raise ValueError(f"export lerobot: video needs an even height and width; {channel_of[key].name!r} is "
                             f"{h} x {w}")
    numeric = [k for k in features if k not in videos]
    features[TIME_STAMP] = {"dtype": "float64", "shape": [1], "names": None}
    for key, dtype in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                       ("index", "int64"), ("task_index", "int64")):
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    task_names, task_maps = _export_tasks(recordings, "task_index" in names, task or mem.root.resolve().name,
                                          bool(task))
    stats = {k: _Stats(k in videos) for k in features}
    total = sum(len(r) for r in recordings)
    bar = ProgressBar(f"exporting {mem.root.name}") if progress else None
    staging = staging_folder(dest.parent, safe_label(dest.name))
    writers: Dict[str, VideoWriter] = {}
    try:
        (staging / "meta").mkdir(parents=True)
        video_file: Dict[str, int] = {k: 0 for k in videos}
        data_file, data_rows, data_bytes = 0, [], 0
        episode_rows: List[dict] = []
        index = 0
        done = 0

        v2_lines: List[dict] = []

        def write_table(tables, path: Path) -> None:
            table = pa.concat_tables(tables)
            hf = {"info": {"features": {k: _hf_feature(features[k]["dtype"], features[k]["shape"][0])
                                        for k in table.column_names}}}
            table = table.replace_schema_metadata({b"huggingface": json.dumps(hf).encode()})
            path.parent.mkdir(parents=True, exist_ok=True)
            pa.parquet.write_table(table, path, compression="snappy")

        def flush_data():
            nonlocal data_file, data_rows, data_bytes
            if not data_rows:
                return
            write_table(data_rows, staging / DATA_PATH.format(chunk_index=data_file // CHUNK_SIZE,
                                                              file_index=data_file % CHUNK_SIZE))
            data_file, data_rows, data_bytes = data_file + 1, [], 0

        for recording, task_map in zip(recordings, task_maps):
            n = len(recording)
            if n == 0:  # LeRobot's episodes are numbered 0.. without a gap
                continue
            number = len(episode_rows)
            chunk = number // CHUNK_SIZE
            episode_stats = {k: _Stats(k in videos) for k in features}
            tasks = task_map[recording.numeric("task_index").reshape(-1)] if task_map is not None \
                else np.zeros(n, np.int64)
            row = {"episode_index": number, "tasks": [task_names[t] for t in sorted(set(tasks.tolist()))], "length": n,
                   "data/chunk_index": data_file // CHUNK_SIZE, "data/file_index": data_file % CHUNK_SIZE,
                   "dataset_from_index": index, "dataset_to_index": index + n}
            columns = {}
            for key in numeric:
                values = recording.numeric(channel_of[key].name).reshape(n, -1)
                stats[key].add(values)
                episode_stats[key].add(values)
                size = features[key]["shape"][0]
                arrow = _arrow_type(features[key]["dtype"], size)
                flat = pa.array(values.reshape(-1).astype(features[key]["dtype"]), arrow.value_type
                                if size > 1 else arrow)
                columns[key] = pa.FixedSizeListArray.from_arrays(flat, size) if size > 1 else flat
            own = np.asarray(recording.time_stamps, np.float64)
            # LeRobot counts frames from 0 in each episode, whatever an imported frame_index said
            standard = {TIME_STAMP: own, "timestamp": (np.arange(n) / fps).astype(np.float32),
                        "frame_index": np.arange(n, dtype=np.int64), "episode_index": np.full(n, number, np.int64),
                        "index": np.arange(index, index + n, dtype=np.int64), "task_index": tasks.astype(np.int64)}
            for key, values in standard.items():
                columns[key] = pa.array(values)
                stats[key].add(values.reshape(n, 1))
                episode_stats[key].add(values.reshape(n, 1))
            if v2:
                write_table([pa.table(columns)], staging / V2_DATA_PATH.format(episode_chunk=chunk,
                                                                               episode_index=number))
            else:
                data_rows.append(pa.table(columns))
                data_bytes += data_rows[-1].nbytes
            for key in videos:
                h, w, c = features[key]["shape"]
                writer = writers.get(key)
                if writer is not None and (v2 or writer.size >= VIDEO_FILE_MB * 1e6):
                    writers.pop(key).close()
                    writer = None
                    video_file[key] += 1
                if writer is None:
                    f = video_file[key]
                    path = (V2_VIDEO_PATH.format(episode_chunk=chunk, video_key=key, episode_index=number) if v2 else
                            VIDEO_PATH.format(video_key=key, chunk_index=f // CHUNK_SIZE, file_index=f % CHUNK_SIZE))
                    writer = writers[key] = VideoWriter(staging / path, fps, h, w, c, codec, crf)
                first = writer.frames
                for i in range(n):
                    image = recording.image(channel_of[key].name, i).reshape(h, w, -1)
                    if image.shape[2] == 1:  # LeRobot decodes video as RGB: a gray image as 3 equal channels
                        image = np.repeat(image, 3, axis=2)
                    stats[key].add(image)
                    episode_stats[key].add(image)
                    writer.write(image)
                    if bar is not None:
                        bar.update((done + (i + 1) / max(len(videos), 1)) / total)
                f = video_file[key]
                row.update({f"videos/{key}/chunk_index": f // CHUNK_SIZE, f"videos/{key}/file_index": f % CHUNK_SIZE,
                            f"videos/{key}/from_timestamp": first / fps, f"videos/{key}/to_timestamp": (first + n) / fps})
            row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
            episode_rows.append(row)
            if v2:
                v2_lines.append({"episode_index": number, "stats": {
                    k: {stat: v for stat, v in st.result(n).items() if stat in ("min", "max", "mean", "std", "count")}
                    for k, st in episode_stats.items()}})
            index += n
            done += n
            if bar is not None:
                bar.update(done / total)
            if data_bytes >= DATA_FILE_MB * 1e6:
                flush_data()
        flush_data()
        for key in list(writers):
            writers.pop(key).close()
        if not episode_rows:
            raise ValueError(f"export lerobot: {mem.root} holds no samples")
        if v2:
            _write_jsonl(staging / "meta" / "tasks.jsonl", [{"task_index": i, "task": t} for i, t in enumerate(task_names)])
            _write_jsonl(staging / "meta" / "episodes.jsonl", [{"episode_index": row["episode_index"], "tasks": row["tasks"],
                                                                "length": row["length"]} for row in episode_rows])
            _write_jsonl(staging / "meta" / "episodes_stats.jsonl", v2_lines)
        else:
            episodes_path = staging / EPISODES_PATH.format(chunk_index=0, file_index=0)
            episodes_path.parent.mkdir(parents=True, exist_ok=True)
            pa.parquet.write_table(pa.Table.from_pylist(episode_rows), episodes_path)
            pa.parquet.write_table(_tasks_table(task_names), staging / "meta" / "tasks.parquet")
        for key in videos:
            h, w, c = features[key]["shape"]
            features[key]["info"] = {"video.height": h, "video.width": w, "video.codec": codec,
                                     "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": fps,
                                     "video.channels": c, "has_audio": False}
        episodes = len(episode_rows)
        if v2:  # the keys lerobot 0.3's create_empty_dataset_info writes
            info = {"codebase_version": "v2.1", "robot_type": robot_type, "total_episodes": episodes,
                    "total_frames": index, "total_tasks": len(task_names), "total_videos": len(videos) * episodes,
                    "total_chunks": (episodes - 1) // CHUNK_SIZE + 1, "chunks_size": CHUNK_SIZE, "fps": fps,
                    "splits": {"train": f"0:{episodes}"}, "data_path": V2_DATA_PATH,
                    "video_path": V2_VIDEO_PATH if videos else None, "features": features}
        else:
            info = {"codebase_version": "v3.0", "robot_type": robot_type, "total_episodes": episodes,
                    "total_frames": index, "total_tasks": len(task_names), "chunks_size": CHUNK_SIZE,
                    "data_files_size_in_mb": DATA_FILE_MB, "video_files_size_in_mb": VIDEO_FILE_MB, "fps": fps,
                    "splits": {"train": f"0:{episodes}"}, "data_path": DATA_PATH,
                    "video_path": VIDEO_PATH if videos else None, "features": features}
            (staging / "meta" / "stats.json").write_text(json.dumps({k: s.result(index) for k, s in stats.items()},
                                                                    indent=4))
        (staging / "meta" / "info.json").write_text(json.dumps(info, indent=4))
        fsync_tree(staging)
        os.rename(staging, dest)
    finally:
        for writer in writers.values():  # an error half-way: close what is open before removing it
            try:
                writer.close()
            except Exception:
                pass
        shutil.rmtree(staging, ignore_errors=True)
        if bar is not None:
            bar.close()
    return dest

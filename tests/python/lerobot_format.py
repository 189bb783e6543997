"""A LeRobot dataset writer for the tests, built from LeRobot's published format (its
dataset writer, metadata and video utilities, codebase versions v3.0 and v2.1) with
pyarrow and PyAV alone, and sharing no code with mlr.interop. The lerobot package
itself needs torch, which does not install here.

As LeRobot does, v3.0 encodes each episode's frames to an mp4 of its own (libsvtav1,
yuv420p, g=2, crf=30, from PIL images) and joins them into one file per camera with
FFmpeg's concat demuxer, stream copied; an episode's from_timestamp is the running sum
of the episodes' durations before it. Tasks go to meta/tasks.parquet with the task
string as the pandas index; the episodes' parquet carries per-episode stats columns;
the data parquet carries the Hugging Face features in its schema metadata. v2.1 writes
one parquet and one mp4 per episode and the jsonl metadata.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import Dict, List

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image


def _encode(path: Path, frames: List[np.ndarray], fps: int, codec: str = "libsvtav1") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as out:
        options = {"g": "2", "crf": "30"} if codec == "libsvtav1" else {"g": "2", "crf": "23"}
        stream = out.add_stream(codec, fps, options=options)
        stream.pix_fmt = "yuv420p"
        stream.height, stream.width = frames[0].shape[:2]
        for image in frames:
            for packet in stream.encode(av.VideoFrame.from_image(Image.fromarray(image))):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)


def _duration(path: Path) -> float:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return float(s.duration * s.time_base)


def _concatenate(parts: List[Path], path: Path) -> None:
    listing = path.with_suffix(".ffconcat")
    listing.write_text("ffconcat version 1.0\n" + "".join(f"file '{p}'\n" for p in parts))
    with av.open(str(listing), format="concat", options={"safe": "0"}) as src, \
            av.open(str(path), "w", options={"movflags": "faststart"}) as out:
        stream = out.add_stream_from_template(src.streams.video[0], opaque=True)
        for packet in src.demux(src.streams.video[0]):
            if packet.dts is None:
                continue
            packet.stream = stream
            out.mux(packet)
    listing.unlink()


def _hf(dtype: str, shape) -> dict:
    value = {"dtype": dtype, "_type": "Value"}
    return value if list(shape) == [1] else {"feature": value, "length": int(shape[0]), "_type": "List"}


def _stats(values: np.ndarray) -> Dict[str, list]:
    v = values.reshape(len(values), -1).astype(np.float64)
    return {"min": v.min(0).tolist(), "max": v.max(0).tolist(), "mean": v.mean(0).tolist(),
            "std": v.std(0).tolist(), "count": [len(v)]}


def _column(values: np.ndarray, dtype: str):
    values = np.asarray(values)
    if values.ndim == 1:
        return pa.array(values.astype(dtype))
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1).astype(dtype)), values.shape[1])


def write_dataset(root: Path, episodes: List[dict], fps: int, *, version: str = "v3.0", images_as: str = "video",
                  tasks: List[str] = ("do the thing",), robot_type: str = "forklift") -> Path:
    """episodes: [{"images": {key: [(h, w, 3) uint8, ...]}, "numbers": {key: (n, k) array},
    "dtypes": {key: dtype}, "task": task index}], keys as LeRobot names them
    ("observation.images.front", "observation.state", "action"). images_as "video" or
    "image" (PNG bytes in the parquet)."""
    root = Path(root)
    (root / "meta").mkdir(parents=True)
    first = episodes[0]
    features: Dict[str, dict] = {}
    for key, frames in first["images"].items():
        h, w, c = frames[0].shape
        features[key] = {"dtype": images_as, "shape": [h, w, c], "names": ["height", "width", "channels"]}
    for key, values in first["numbers"].items():
        features[key] = {"dtype": first["dtypes"][key], "shape": [int(values.shape[1])],
                         "names": [f"{key.split('.')[-1]}_{i}" for i in range(values.shape[1])]}
    for key, dtype in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                       ("index", "int64"), ("task_index", "int64")):
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    videos = [k for k, f in features.items() if f["dtype"] == "video"]
    index = 0
    episode_rows, tables, v2_lines, v2_stats = [], [], [], []
    clips: Dict[str, List[Path]] = {k: [] for k in videos}
    offsets: Dict[str, float] = {k: 0.0 for k in videos}
    for e, episode in enumerate(episodes):
        n = len(next(iter(episode["numbers"].values())))
        columns = {k: _column(v, episode["dtypes"][k]) for k, v in episode["numbers"].items()}
        for key, frames in episode["images"].items():
            if images_as == "image":
                cells = []
                for i, image in enumerate(frames):
                    buffer = io.BytesIO()
                    Image.fromarray(image).save(buffer, format="PNG")
                    cells.append({"bytes": buffer.getvalue(), "path": f"frame_{i:06d}.png"})
                columns[key] = pa.array(cells, pa.struct([("bytes", pa.binary()), ("path", pa.string())]))
        columns.update({"timestamp": pa.array((np.arange(n) / fps).astype(np.float32)),
                        "frame_index": pa.array(np.arange(n, dtype=np.int64)),
                        "episode_index": pa.array(np.full(n, e, np.int64)),
                        "index": pa.array(np.arange(index, index + n, dtype=np.int64)),
                        "task_index": pa.array(np.full(n, episode.get("task", 0), np.int64))})
        hf = {"info": {"features": {k: ({"_type": "Image"} if features[k]["dtype"] == "image"
                                        else _hf(features[k]["dtype"], features[k]["shape"]))
                                    for k in columns}}}
        table = pa.table(columns).replace_schema_metadata({b"huggingface": json.dumps(hf).encode()})
        row = {"episode_index": e, "tasks": [tasks[episode.get("task", 0)]], "length": n,
               "data/chunk_index": 0, "data/file_index": 0, "dataset_from_index": index, "dataset_to_index": index + n}
        for key, values in episode["numbers"].items():
            for stat, value in _stats(values).items():
                row[f"stats/{key}/{stat}"] = value
        if version == "v3.0":
            tables.append(table)
            for key in videos:
                clip = root / "clips" / key / f"episode_{e:06d}.mp4"
                _encode(clip, episode["images"][key], fps)
                clips[key].append(clip)
                duration = _duration(clip)
                row.update({f"videos/{key}/chunk_index": 0, f"videos/{key}/file_index": 0,
                            f"videos/{key}/from_timestamp": offsets[key],
                            f"videos/{key}/to_timestamp": offsets[key] + duration})
                offsets[key] += duration
            row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
            episode_rows.append(row)
        else:
            path = root / f"data/chunk-000/episode_{e:06d}.parquet"
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(table, path)
            for key in videos:
                _encode(root / f"videos/chunk-000/{key}/episode_{e:06d}.mp4", episode["images"][key], fps)
            v2_lines.append({"episode_index": e, "tasks": [tasks[episode.get("task", 0)]], "length": n})
            v2_stats.append({"episode_index": e, "stats": {k: _stats(v) for k, v in episode["numbers"].items()}})
        index += n
    if version == "v3.0":
        path = root / "data/chunk-000/file-000.parquet"
        path.parent.mkdir(parents=True)
        pq.write_table(pa.concat_tables(tables), path)
        for key in videos:
            out = root / f"videos/{key}/chunk-000/file-000.mp4"
            out.parent.mkdir(parents=True)
            _concatenate(clips[key], out)
        shutil.rmtree(root / "clips", ignore_errors=True)
        (root / "meta/episodes/chunk-000").mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist(episode_rows), root / "meta/episodes/chunk-000/file-000.parquet")
        pandas = {"index_columns": ["task"], "column_indexes": [], "columns": [
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None}]}
        tasks_table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": list(tasks)})
        pq.write_table(tasks_table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()}),
                       root / "meta/tasks.parquet")
        info = {"codebase_version": "v3.0", "robot_type": robot_type, "total_episodes": len(episodes),
                "total_frames": index, "total_tasks": len(tasks), "chunks_size": 1000, "data_files_size_in_mb": 100,
                "video_files_size_in_mb": 200, "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
                "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
                "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4" if videos else None,
                "features": features}
    else:
        (root / "meta/tasks.jsonl").write_text("".join(json.dumps({"task_index": i, "task": t}) + "\n"
                                                       for i, t in enumerate(tasks)))
        (root / "meta/episodes.jsonl").write_text("".join(json.dumps(line) + "\n" for line in v2_lines))
        (root / "meta/episodes_stats.jsonl").write_text("".join(json.dumps(line) + "\n" for line in v2_stats))
        info = {"codebase_version": "v2.1", "robot_type": robot_type, "total_episodes": len(episodes),
                "total_frames": index, "total_tasks": len(tasks), "total_videos": len(videos) * len(episodes),
                "total_chunks": 1, "chunks_size": 1000, "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
                "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
                "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
                if videos else None, "features": features}
    for key in videos:
        h, w, c = features[key]["shape"]
        features[key]["info"] = {"video.height": h, "video.width": w, "video.codec": "av1", "video.pix_fmt": "yuv420p",
                                 "video.is_depth_map": False, "video.fps": fps, "video.channels": c, "has_audio": False}
    (root / "meta/info.json").write_text(json.dumps(info, indent=4))
    return root


# ---- reading, as LeRobotDataset (v3.0) reads a local dataset ----

def _hf_features(features: dict):
    """LeRobot's get_hf_features_from_features: videos are not in the parquet, images are
    datasets.Image, shape (1,) a Value, (n,) a List of n Values."""
    import datasets

    out = {}
    for key, f in features.items():
        if f["dtype"] == "video":
            continue
        if f["dtype"] == "image":
            out[key] = datasets.Image()
        elif list(f["shape"]) == [1]:
            out[key] = datasets.Value(dtype=f["dtype"])
        else:
            out[key] = datasets.List(datasets.Value(dtype=f["dtype"]), length=int(f["shape"][0]))
    return datasets.Features(out)


class LeRobotLike:
    """The parts of lerobot.datasets.LeRobotDataset that read a local v3.0 dataset:
    info.json, tasks.parquet through pandas (the task string as the index, looked up by
    position), the episodes' parquet without its stats columns and the data parquet through
    Hugging Face datasets with the features info.json declares (a column it does not
    declare is an error), and a video frame by PyAV at the episode's from_timestamp plus
    the frame's timestamp, within tolerance_s."""

    def __init__(self, root: Path, tolerance_s: float = 1e-4):
        import datasets
        import pandas as pd

        self.root = Path(root)
        self.info = json.loads((self.root / "meta/info.json").read_text())
        major = int(self.info["codebase_version"].lstrip("v").split(".")[0])
        assert major == 3, self.info["codebase_version"]
        for key in ("fps", "features", "total_episodes", "total_frames", "total_tasks", "chunks_size",
                    "data_files_size_in_mb", "video_files_size_in_mb", "data_path", "video_path", "splits"):
            assert key in self.info, key
        self.tolerance_s = tolerance_s
        self.tasks = pd.read_parquet(self.root / "meta/tasks.parquet")
        self.tasks.index.name = "task"
        episodes = datasets.Dataset.from_parquet(
            [str(p) for p in sorted((self.root / "meta/episodes").glob("*/*.parquet"))])
        self.episodes = episodes.select_columns([k for k in episodes.features if not k.startswith("stats/")])
        features = self.info["features"]
        self.video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
        self.data = datasets.Dataset.from_parquet([str(p) for p in sorted((self.root / "data").glob("*/*.parquet"))],
                                                  features=_hf_features(features))
        assert len(self.data) == self.info["total_frames"]
        assert set(self.data["episode_index"]) == set(range(self.info["total_episodes"]))
        for e in range(self.info["total_episodes"]):
            for key in self.video_keys:
                assert self._video_path(e, key).is_file()

    def __len__(self) -> int:
        return self.info["total_frames"]

    def _video_path(self, e: int, key: str) -> Path:
        ep = self.episodes[e]
        return self.root / self.info["video_path"].format(video_key=key, chunk_index=ep[f"videos/{key}/chunk_index"],
                                                          file_index=ep[f"videos/{key}/file_index"])

    def _decode(self, path: Path, ts: float) -> np.ndarray:
        """LeRobot's decode_video_frames_pyav for one time stamp."""
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            container.seek(max(0, round(ts / stream.time_base) - 1), backward=True, any_frame=False, stream=stream)
            best = None
            for frame in container.decode(stream):
                t = float(frame.pts * stream.time_base)
                if best is None or abs(t - ts) < abs(best[0] - ts):
                    best = (t, frame)
                if t >= ts:
                    break
        assert best is not None and abs(best[0] - ts) <= self.tolerance_s, (path, ts, best and best[0])
        return best[1].to_ndarray(format="rgb24")

    def __getitem__(self, i: int) -> dict:
        item = dict(self.data[int(i)])
        e = int(item["episode_index"])
        ep = self.episodes[e]
        for key in self.video_keys:
            item[key] = self._decode(self._video_path(e, key), ep[f"videos/{key}/from_timestamp"] + float(item["timestamp"]))
        item["task"] = self.tasks.iloc[int(item["task_index"])].name
        return item

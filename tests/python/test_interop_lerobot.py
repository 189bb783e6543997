"""LeRobot datasets: a memory to v3.0 and back, the export read as LeRobotDataset reads
it, datasets written as LeRobot writes them (v3.0 and v2.1, video and image columns)
imported, learned from and driven, and damaged datasets refused with the memory left as
it was."""

import json
import os
import shutil

import gymnasium
import numpy as np
import pytest

import mlr
import mlr.envs  # noqa: F401
from mlr.interop import export_lerobot, import_lerobot

from lerobot_format import LeRobotLike, write_dataset

os.environ.setdefault("SVT_LOG", "1")


@pytest.fixture(scope="module")
def tours(tmp_path_factory):
    """Two 8-second tours of the hall by the scripted expert, recorded at 10 Hz."""
    root = tmp_path_factory.mktemp("lerobot") / "tours"
    mlr.collect(gymnasium.make("mlr/Forklift-v0", task="tour", time_limit=8.0), None, 2, root, progress=False)
    return root


def listing(root):
    return sorted(p.name for p in root.iterdir()) if root.exists() else []


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_a_memory_goes_to_lerobot_v3_and_back_keeping_every_sample(tours, tmp_path, codec):
    dataset = export_lerobot(tours, tmp_path / "ds", codec=codec)
    info = json.loads((dataset / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10 and info["total_episodes"] == 2
    assert info["features"]["observation.images.camera"]["info"]["video.codec"] == codec
    report = import_lerobot(dataset, tmp_path / "back")
    before, after = mlr.Memory.open(tours).recordings, mlr.Memory.open(tmp_path / "back").recordings
    assert report["samples"] == sum(len(r) for r in before) == sum(len(r) for r in after)
    for e, (a, b) in enumerate(zip(before, after)):
        assert b.label == f"ds-ep{e:06d}" and len(a) == len(b)
        for channel in ("ir", "pose", "fork", "action"):  # numbers exactly, and their dtype
            np.testing.assert_array_equal(b.numeric(channel), a.numeric(channel))
            assert b.schema.channel(channel).dtype == a.schema.channel(channel).dtype
        np.testing.assert_array_equal(b.time_stamps, a.time_stamps)
        np.testing.assert_array_equal(b.numeric("frame_index")[:, 0], np.arange(len(a)))
        errors = np.array([np.abs(b.image("camera", i).astype(int) - a.image("camera", i)).mean() for i in range(len(a))])
        assert errors.max() < 8, errors.max()  # the codec's loss, in grey levels of 255
        source = json.loads(b.info["source"])
        assert source["format"] == "lerobot" and source["episode"] == e and source["codebase_version"] == "v3.0"
        assert source["tasks"] == ["tours"] and b.info["rate_hz"] == 10


def test_the_export_loads_as_lerobot_dataset_loads_it(tours, tmp_path):
    dataset = export_lerobot(tours, tmp_path / "ds", task="tour the hall", robot_type="forklift")
    loaded = LeRobotLike(dataset)
    recordings = mlr.Memory.open(tours).recordings
    assert len(loaded) == sum(len(r) for r in recordings)
    first = len(recordings[0])
    for i in (0, 5, first - 1, first, len(loaded) - 1):  # across the episodes' boundary in one video file
        item = loaded[i]
        e, k = (0, i) if i < first else (1, i - first)
        r = recordings[e]
        assert item["episode_index"] == e and item["frame_index"] == k and item["index"] == i
        assert item["task"] == "tour the hall"
        np.testing.assert_allclose(item["observation.ir"], r.numeric("ir")[k])
        np.testing.assert_allclose(item["action"], r.numeric("action")[k])
        assert np.abs(item["observation.images.camera"].astype(int) - r.image("camera", k)).mean() < 8
    stats = json.loads((dataset / "meta/stats.json").read_text())
    assert np.allclose(stats["observation.ir"]["max"], np.concatenate([r.numeric("ir") for r in recordings]).max(0))
    assert np.array(stats["observation.images.camera"]["mean"]).shape == (3, 1, 1)
    assert stats["index"]["count"] == [len(loaded)]


def _forklift_episodes(root):
    """A memory's recordings as LeRobot names its features."""
    out = []
    for r in mlr.Memory.open(root).recordings:
        out.append({"images": {"observation.images.camera": [r.image("camera", i) for i in range(len(r))]},
                    "numbers": {"observation.state": np.concatenate([r.numeric("pose"), r.numeric("fork")], 1),
                                "observation.ir": r.numeric("ir"), "action": r.numeric("action")},
                    "dtypes": {"observation.state": "float32", "observation.ir": "float32", "action": "float32"}})
    return out


def test_a_dataset_written_as_lerobot_writes_it_imports_learns_and_drives(tmp_path):
    demos = tmp_path / "demos"
    mlr.collect(gymnasium.make("mlr/Forklift-v0"), None, 10, demos, progress=False)
    dataset = write_dataset(tmp_path / "pick", _forklift_episodes(demos), fps=10)
    report = import_lerobot(dataset, tmp_path / "memory")
    assert report["samples"] == len(mlr.Memory.open(demos))
    memory = mlr.Memory.open(tmp_path / "memory")
    assert [c.name for c in memory.recordings[0].schema.channels] == [
        "camera", "state", "ir", "action", "frame_index", "task_index"]
    assert list(memory.recordings[0].schema.channel("state").labels) == [f"state_{i}" for i in range(4)]
    model = mlr.Model.learn(memory, resize=(30, 40), n_components=20)
    env = gymnasium.make("mlr/Forklift-v0")
    successes = 0
    for seed in range(1000, 1005):
        observation, info = env.reset(seed=seed)
        policy = model.policy()
        while True:
            observation, _, terminated, truncated, info = env.step(policy(observation))
            if terminated or truncated:
                break
        successes += bool(info["is_success"])
    assert successes >= 4, successes  # the expert's own recordings, through AV1 and back, drive the route


def _synthetic(n_episodes=3, shape=(48, 64, 3)):
    rng = np.random.default_rng(7)
    episodes = []
    for e in range(n_episodes):
        n = 12 + 5 * e
        frames = []
        for k in range(n):
            image = np.full(shape, (40, 80, 120), np.uint8)
            image[8:24, 2 * k:2 * k + 16] = (220, 40, 40)
            frames.append(image)
        episodes.append({"images": {"observation.images.front": frames},
                         "numbers": {"observation.state": rng.normal(size=(n, 6)).astype(np.float32),
                                     "action": rng.normal(size=(n, 2)).astype(np.float64)},
                         "dtypes": {"observation.state": "float32", "action": "float64"}, "task": e % 2})
    return episodes


@pytest.mark.parametrize("version,images_as", [("v3.0", "image"), ("v2.1", "video"), ("v2.1", "image")])
def test_v21_and_image_columns_import(tmp_path, version, images_as):
    episodes = _synthetic()
    dataset = write_dataset(tmp_path / "ds", episodes, fps=30, version=version, images_as=images_as,
                            tasks=["pick", "place"])
    import_lerobot(dataset, tmp_path / "memory")
    recordings = mlr.Memory.open(tmp_path / "memory").recordings
    assert len(recordings) == 3
    for e, (r, episode) in enumerate(zip(recordings, episodes)):
        np.testing.assert_array_equal(r.numeric("state"), episode["numbers"]["observation.state"])
        np.testing.assert_array_equal(r.numeric("action"), episode["numbers"]["action"])
        assert r.schema.channel("action").dtype == "float64"
        np.testing.assert_allclose(r.time_stamps, np.arange(len(r)) / 30, atol=1e-6)
        np.testing.assert_array_equal(r.numeric("task_index")[:, 0], e % 2)
        assert json.loads(r.info["source"])["tasks"] == [["pick", "place"][e % 2]]
        for i, frame in enumerate(episode["images"]["observation.images.front"]):
            error = np.abs(r.image("front", i).astype(int) - frame).mean()
            assert error == 0 if images_as == "image" else error < 8


def test_chosen_episodes_and_a_label(tmp_path):
    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    report = import_lerobot(dataset, tmp_path / "memory", episodes=[2, 0], label="mine")
    assert [p.name for p in report["recordings"]] == ["mine-ep000000", "mine-ep000002"]
    with pytest.raises(ValueError, match="no episode 7"):
        import_lerobot(dataset, tmp_path / "memory", episodes=[7])
    with pytest.raises(FileExistsError, match="mine-ep000000 exists already"):
        import_lerobot(dataset, tmp_path / "memory", label="mine")
    assert listing(tmp_path / "memory") == ["mine-ep000000", "mine-ep000002"]


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


DAMAGES = {
    "truncated data parquet": (lambda d: _truncate(next(d.glob("data/*/*.parquet"))), mlr.FormatError, "file-000.parquet"),
    "truncated video": (lambda d: _truncate(next(d.glob("videos/*/*/*.mp4")), 0.6), mlr.FormatError, "file-000.mp4"),
    "missing video": (lambda d: next(d.glob("videos/*/*/*.mp4")).unlink(), FileNotFoundError, "is missing"),
    "truncated episodes parquet": (lambda d: _truncate(next(d.glob("meta/episodes/*/*.parquet"))), mlr.FormatError,
                                   "episodes"),
    "info not JSON": (lambda d: (d / "meta/info.json").write_text("{"), mlr.FormatError, "info.json: not JSON"),
    "unknown version": (lambda d: (d / "meta/info.json").write_text(
        (d / "meta/info.json").read_text().replace('"v3.0"', '"v9.0"')), mlr.FormatError, "v9.0"),
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_damaged_datasets_are_refused_and_the_memory_is_unchanged(tmp_path, damage):
    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    memory = tmp_path / "memory"
    import_lerobot(dataset, memory, episodes=[0], label="kept")  # what was stored before
    before = listing(memory)
    harm, error, words = DAMAGES[damage]
    harm(dataset)
    with pytest.raises(error, match=words):
        import_lerobot(dataset, memory)
    assert listing(memory) == before  # no half-written recording, no staging folder left
    assert len(mlr.Memory.open(memory)) == 12


def test_rows_that_disagree_with_the_episodes_are_refused(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    path = next(dataset.glob("data/*/*.parquet"))
    table = pq.read_table(path)
    pq.write_table(table.slice(0, table.num_rows - 1), path)  # the last episode one frame short
    with pytest.raises(mlr.FormatError, match="episode 2: 21 rows from row 29, but its length is 22"):
        import_lerobot(dataset, tmp_path / "memory")
    state = table.column("observation.state").to_pylist()
    state[3] = None
    pq.write_table(table.set_column(table.column_names.index("observation.state"), "observation.state",
                                    pa.array(state, table.schema.field("observation.state").type)), path)
    with pytest.raises(mlr.FormatError, match="a missing value at row 3"):
        import_lerobot(dataset, tmp_path / "memory")
    assert listing(tmp_path / "memory") == []


def test_export_refusals(tours, tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="exists already"):
        export_lerobot(tours, tmp_path / "taken")
    with pytest.raises(ValueError, match="whole number of frames a second"):
        export_lerobot(tours, tmp_path / "ds", fps=7.5)
    with pytest.raises(ValueError, match="no channel 'steer'"):
        export_lerobot(tours, tmp_path / "ds", action="steer")
    mixed = tmp_path / "mixed"
    shutil.copytree(tours, mixed)
    schema = mlr.Schema([mlr.Channel.numeric("x", [2]), mlr.Channel.numeric("action", [1])])
    with mlr.Recording.create(mixed, schema, label="other", rate_hz=10) as rec:
        rec.append(x=[1, 2], action=[0])
    with pytest.raises(ValueError, match="other channels"):
        export_lerobot(mixed, tmp_path / "ds")
    odd = tmp_path / "odd"
    schema = mlr.Schema([mlr.Channel.image("camera", 7, 8, 3), mlr.Channel.numeric("action", [1])])
    with mlr.Recording.create(odd, schema, label="a", rate_hz=10) as rec:
        rec.append(camera=np.zeros((7, 8, 3), np.uint8), action=[0])
    with pytest.raises(ValueError, match="even height and width"):
        export_lerobot(odd, tmp_path / "ds")
    assert not (tmp_path / "ds").exists() and not any(p.name.startswith(".mlr-staging") for p in tmp_path.iterdir())


def test_the_command_line(tours, tmp_path, mlr_cli):
    out = mlr_cli("export", "lerobot", tours, tmp_path / "ds", "--codec", "h264", "--task", "laps", "-q")
    assert "LeRobot v3.0 dataset" in out.stdout
    out = mlr_cli("import", "lerobot", tmp_path / "ds", tmp_path / "memory", "--episodes", "1", "-q")
    assert "imported 1 recording(s)" in out.stdout
    assert listing(tmp_path / "memory") == ["ds-ep000001"]
    bad = mlr_cli("import", "lerobot", tmp_path / "nothing", tmp_path / "memory", check=False)
    assert bad.returncode == 2 and "expected a LeRobot dataset folder" in bad.stderr
    bad = mlr_cli("import", "lerobot", tmp_path / "ds", tmp_path / "memory", "--episodes", "x", check=False)
    assert bad.returncode == 2 and "expected episodes as 0,3,5-9" in bad.stderr


def test_a_chosen_episode_gets_its_nearest_frames_whatever_the_tolerance(tmp_path):
    """After a seek to the key frame before an episode, the first frame within a wide
    tolerance is not the nearest: each sample must still get the frame at its time."""
    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    import_lerobot(dataset, tmp_path / "all")
    import_lerobot(dataset, tmp_path / "one", episodes=[2], tolerance_s=0.05)
    every = {r.label: r for r in mlr.Memory.open(tmp_path / "all").recordings}
    (chosen,) = mlr.Memory.open(tmp_path / "one").recordings
    for i in range(len(chosen)):
        np.testing.assert_array_equal(chosen.image("front", i), every["ds-ep000002"].image("front", i))
    with pytest.raises(ValueError, match=r"expected a tolerance in \[0, 1\) s, got nan"):
        import_lerobot(dataset, tmp_path / "x", tolerance_s=float("nan"))


def test_values_that_would_change_are_refused(tmp_path):
    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    info = json.loads((dataset / "meta/info.json").read_text())
    info["features"]["observation.state"]["dtype"] = "uint8"  # the parquet holds floats
    (dataset / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(mlr.FormatError, match=r"column 'observation.state'.* is not a uint8"):
        import_lerobot(dataset, tmp_path / "memory")
    info["features"]["observation.state"]["shape"] = "six"
    (dataset / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(mlr.FormatError, match="feature 'observation.state': expected a shape of whole numbers"):
        import_lerobot(dataset, tmp_path / "memory")
    assert listing(tmp_path / "memory") == []


def test_an_imported_dataset_exports_with_its_tasks(tmp_path):
    dataset = write_dataset(tmp_path / "ds", _synthetic(n_episodes=4, shape=(48, 64, 3)), fps=30,
                            tasks=["pick", "place"])
    import_lerobot(dataset, tmp_path / "memory")
    again = export_lerobot(tmp_path / "memory", tmp_path / "again")
    loaded = LeRobotLike(again)
    assert sorted(loaded.tasks.index) == ["pick", "place"]
    for i in range(len(loaded)):
        item = loaded.data[i]
        assert loaded.tasks.iloc[item["task_index"]].name == ["pick", "place"][item["episode_index"] % 2]


def test_an_empty_recording_leaves_no_gap_in_the_episodes_and_gray_is_rgb(tmp_path):
    schema = mlr.Schema([mlr.Channel.image("camera", 16, 16, 1), mlr.Channel.numeric("action", [1])])
    for label, n in (("a", 5), ("b", 0), ("c", 4)):
        with mlr.Recording.create(tmp_path / "memory", schema, label=label, rate_hz=10) as rec:
            for i in range(n):
                rec.append(time_stamp=i / 10, camera=np.full((16, 16, 1), 20 * i, np.uint8), action=[i])
    dataset = export_lerobot(tmp_path / "memory", tmp_path / "ds")
    loaded = LeRobotLike(dataset)  # episodes 0 and 1, none missing
    assert loaded.info["total_episodes"] == 2 and len(loaded) == 9
    assert loaded.info["features"]["observation.images.camera"]["shape"] == [16, 16, 3]
    frame = loaded[7]["observation.images.camera"]  # episode 1, frame 2
    assert frame.shape == (16, 16, 3) and abs(int(frame.mean()) - 40) <= 3


def test_a_staging_folder_left_by_a_killed_import_is_removed(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / "memory" / f".mlr-staging-{int(dead.stdout)}-0"
    (stale / "half").mkdir(parents=True)
    dataset = write_dataset(tmp_path / "ds", _synthetic(), fps=30, tasks=["pick", "place"])
    import_lerobot(dataset, tmp_path / "memory")
    assert listing(tmp_path / "memory") == ["ds-ep000000", "ds-ep000001", "ds-ep000002"]


def test_a_memory_goes_to_lerobot_v21_and_back(tours, tmp_path, mlr_cli):
    """v2.1 as lerobot 0.3 loads it: every episode's parquet and mp4 where the templates
    say, per-episode stats with count [N] and images' stats (3, 1, 1), timestamps k / fps."""
    out = mlr_cli("export", "lerobot", tours, tmp_path / "ds", "--codebase-version", "v2.1", "-q")
    assert "LeRobot v2.1 dataset" in out.stdout
    dataset = tmp_path / "ds"
    info = json.loads((dataset / "meta/info.json").read_text())
    assert info["codebase_version"] == "v2.1" and info["total_chunks"] == 1 and info["total_videos"] == 2
    lines = [json.loads(line) for line in (dataset / "meta/episodes.jsonl").read_text().splitlines()]
    stats = [json.loads(line) for line in (dataset / "meta/episodes_stats.jsonl").read_text().splitlines()]
    recordings = mlr.Memory.open(tours).recordings
    for e, (line, stat, r) in enumerate(zip(lines, stats, recordings)):
        assert line == {"episode_index": e, "tasks": ["tours"], "length": len(r)} and stat["episode_index"] == e
        assert stat["stats"]["observation.ir"]["count"] == [len(r)]
        assert np.array(stat["stats"]["observation.images.camera"]["mean"]).shape == (3, 1, 1)
        assert np.allclose(stat["stats"]["observation.ir"]["min"], r.numeric("ir").min(0))
        data = dataset / info["data_path"].format(episode_chunk=0, episode_index=e)
        video = dataset / info["video_path"].format(episode_chunk=0, video_key="observation.images.camera",
                                                    episode_index=e)
        assert data.is_file() and video.is_file()
        import pyarrow.parquet as pq

        times = pq.read_table(data).column("timestamp").to_numpy()
        np.testing.assert_allclose(np.diff(times), 1 / info["fps"], atol=1e-4)
    import_lerobot(dataset, tmp_path / "back")
    for a, b in zip(recordings, mlr.Memory.open(tmp_path / "back").recordings):
        np.testing.assert_array_equal(b.numeric("action"), a.numeric("action"))
        np.testing.assert_array_equal(b.time_stamps, a.time_stamps)
        assert np.abs(b.image("camera", 3).astype(int) - a.image("camera", 3)).mean() < 8
    with pytest.raises(ValueError, match="expected a version of v3.0, v2.1"):
        export_lerobot(tours, tmp_path / "x", version="v1.6")

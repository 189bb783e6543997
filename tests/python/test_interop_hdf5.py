"""HDF5 demonstrations: a robomimic-layout file and a Minari dataset built by the tests,
imported with their values, demos, filter keys and episodes; files cut short refused
with the memory left as it was; files libhdf5 hangs or crashes on refused from a child."""

import json
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

import mlr
from mlr.interop import import_hdf5, import_minari, import_robomimic

LENGTHS = [7, 5, 9, 4, 6, 8, 5, 6, 7, 5, 6]  # demo_0 .. demo_10: numeric order is not text order


def robomimic_file(path, image_shape=(12, 16, 3)):
    rng = np.random.default_rng(3)
    truth = {}
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        for i, n in enumerate(LENGTHS):
            g = data.create_group(f"demo_{i}")
            g.attrs["num_samples"] = n
            demo = {"actions": rng.uniform(-1, 1, (n, 7)), "rewards": rng.uniform(0, 1, n),
                    "dones": np.r_[np.zeros(n - 1), 1].astype(np.int64),
                    "obs/agentview_image": rng.integers(0, 256, (n, *image_shape), dtype=np.uint8),
                    "obs/robot0_eef_pos": rng.normal(size=(n, 3)).astype(np.float32),
                    "obs/robot0_joint_pos": rng.normal(size=(n, 7))}
            for key, value in demo.items():
                g.create_dataset(key, data=value, compression="gzip" if "image" in key else None)
            g.create_dataset("states", data=np.zeros((n, 32)))
            truth[f"demo_{i}"] = demo
        data.attrs["total"] = sum(LENGTHS)
        data.attrs["env_args"] = json.dumps({"env_name": "Lift", "type": 1, "env_kwargs": {"control_freq": 20}})
        f["mask/train"] = np.array(["demo_0", "demo_2", "demo_10"], dtype="S")
        f["mask/valid"] = np.array(["demo_1"], dtype="S")
    return truth


def test_a_robomimic_file_imports_demo_by_demo(tmp_path):
    truth = robomimic_file(tmp_path / "lift.hdf5")
    report = import_robomimic(tmp_path / "lift.hdf5", tmp_path / "memory")
    memory = mlr.Memory.open(tmp_path / "memory")
    assert report["samples"] == len(memory) == sum(LENGTHS)
    assert sorted(r.label for r in memory.recordings) == sorted(f"lift-demo_{i}" for i in range(len(LENGTHS)))
    recording = next(r for r in memory.recordings if r.label == "lift-demo_10")
    demo = truth["demo_10"]
    assert [c.name for c in recording.schema.channels] == [
        "agentview_image", "robot0_eef_pos", "robot0_joint_pos", "action", "reward", "done", "frame_index"]
    np.testing.assert_array_equal(recording.numeric("action"), demo["actions"])
    np.testing.assert_array_equal(recording.numeric("reward")[:, 0], demo["rewards"])
    np.testing.assert_array_equal(recording.numeric("done")[:, 0], demo["dones"])
    np.testing.assert_array_equal(recording.numeric("robot0_eef_pos"), demo["obs/robot0_eef_pos"])
    assert recording.schema.channel("robot0_eef_pos").dtype == "float32"
    for i in range(len(recording)):
        np.testing.assert_array_equal(recording.image("agentview_image", i), demo["obs/agentview_image"][i])
    np.testing.assert_allclose(recording.time_stamps, np.arange(len(recording)) / 20)  # env_args' control_freq
    source = json.loads(recording.info["source"])
    assert source["format"] == "robomimic" and source["demo"] == "demo_10" and source["env_args"]["env_name"] == "Lift"


def test_filter_keys_demos_and_observation_keys(tmp_path):
    robomimic_file(tmp_path / "lift.hdf5")
    import_robomimic(tmp_path / "lift.hdf5", tmp_path / "train", filter_key="train", obs=["robot0_eef_pos"])
    memory = mlr.Memory.open(tmp_path / "train")
    assert [r.label for r in memory.recordings] == ["lift-demo_0", "lift-demo_10", "lift-demo_2"]
    assert [c.name for c in memory.recordings[0].schema.channels] == [
        "robot0_eef_pos", "action", "reward", "done", "frame_index"]
    import_hdf5(tmp_path / "lift.hdf5", tmp_path / "two", demos=[3, "demo_4"], rate_hz=5)
    two = mlr.Memory.open(tmp_path / "two")
    assert len(two) == LENGTHS[3] + LENGTHS[4]
    with pytest.raises(ValueError, match="no filter key 'test' \\(it has train, valid\\)"):
        import_robomimic(tmp_path / "lift.hdf5", tmp_path / "m", filter_key="test")
    with pytest.raises(ValueError, match="has no demo_99"):
        import_robomimic(tmp_path / "lift.hdf5", tmp_path / "m", demos=[99])
    with pytest.raises(ValueError, match="obs has no 'wrist'"):
        import_robomimic(tmp_path / "lift.hdf5", tmp_path / "m", obs=["wrist"])
    with pytest.raises(ValueError, match="episodes does not apply to a robomimic file"):
        import_hdf5(tmp_path / "lift.hdf5", tmp_path / "m", episodes=[1])


def test_damaged_robomimic_files_are_refused_and_the_memory_is_unchanged(tmp_path):
    robomimic_file(tmp_path / "lift.hdf5")
    memory = tmp_path / "memory"
    import_robomimic(tmp_path / "lift.hdf5", memory, demos=[0], label="kept")
    before = sorted(p.name for p in memory.iterdir())
    data = (tmp_path / "lift.hdf5").read_bytes()
    (tmp_path / "cut.hdf5").write_bytes(data[: len(data) // 2])
    with pytest.raises(mlr.FormatError, match="cut.hdf5"):
        import_robomimic(tmp_path / "cut.hdf5", memory)
    with h5py.File(tmp_path / "short.hdf5", "w") as f:  # one demo's actions shorter than its observations
        g = f.create_group("data/demo_0")
        g.create_dataset("obs/x", data=np.zeros((5, 2)))
        g.create_dataset("actions", data=np.zeros((4, 2)))
    with pytest.raises(mlr.FormatError, match="data/demo_0/actions: 4 samples, data/demo_0/obs/x has 5"):
        import_robomimic(tmp_path / "short.hdf5", memory)
    with h5py.File(tmp_path / "raw.hdf5", "w") as f:  # robosuite's raw demo.hdf5: states and actions only
        f.create_dataset("data/demo_0/actions", data=np.zeros((4, 2)))
    with pytest.raises(mlr.FormatError, match="no obs group"):
        import_robomimic(tmp_path / "raw.hdf5", memory)
    with h5py.File(tmp_path / "nan.hdf5", "w") as f:
        f.create_dataset("data/demo_0/obs/x", data=np.zeros((3, 2)))
        f.create_dataset("data/demo_0/actions", data=np.array([[0, 0], [np.nan, 0], [0, 0]]))
    with pytest.raises(mlr.FormatError, match="not finite at sample 1"):
        import_robomimic(tmp_path / "nan.hdf5", memory)
    assert sorted(p.name for p in memory.iterdir()) == before


# minari (mlr[hdf5]) supports Python 3.11 and later only
needs_minari = pytest.mark.skipif(sys.version_info < (3, 11), reason="minari needs Python >= 3.11")


@pytest.fixture
def minari_dataset(tmp_path, monkeypatch):
    """A Minari dataset of 3 episodes with Dict observations (an image and a state),
    written by minari itself from episode buffers, with its images kept exact."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    import minari
    from gymnasium import spaces
    from minari.data_collector import EpisodeBuffer

    rng = np.random.default_rng(5)
    observation_space = spaces.Dict({"image": spaces.Box(0, 255, (8, 10, 3), np.uint8),
                                     "state": spaces.Box(-10.0, 10.0, (4,), np.float32)})
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    buffers, truth = [], []
    for e, steps in enumerate((6, 4, 5)):
        episode = {"observations": {"image": rng.integers(0, 256, (steps + 1, 8, 10, 3), dtype=np.uint8),
                                    "state": rng.normal(size=(steps + 1, 4)).astype(np.float32)},
                   "actions": rng.uniform(-1, 1, (steps, 2)).astype(np.float32),
                   "rewards": rng.normal(size=steps)}
        truth.append(episode)
        buffers.append(EpisodeBuffer(id=e, seed=e, observations=episode["observations"], actions=episode["actions"],
                                     rewards=list(episode["rewards"]), terminations=[False] * (steps - 1) + [True],
                                     truncations=[False] * steps, infos={}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        minari.create_dataset_from_buffers(dataset_id="test/forklift/demo-v0", buffer=buffers,
                                           observation_space=observation_space, action_space=action_space,
                                           algorithm_name="scripted", author="mlr", author_email="mlr@example.com",
                                           code_permalink="https://example.com", description="test",
                                           data_format="hdf5", jpeg_encoding=False)
    return truth


@needs_minari
def test_a_minari_dataset_imports_episode_by_episode(tmp_path, minari_dataset):
    report = import_minari("test/forklift/demo-v0", tmp_path / "memory", rate_hz=10)
    memory = mlr.Memory.open(tmp_path / "memory")
    assert report["samples"] == len(memory) == 15
    recordings = sorted(memory.recordings, key=lambda r: r.label)
    assert [r.label for r in recordings] == [f"test-forklift-demo-v0-ep{i:06d}" for i in range(3)]
    for recording, episode in zip(recordings, minari_dataset):
        n = len(episode["actions"])
        assert len(recording) == n  # the last observation has no action after it
        assert [c.name for c in recording.schema.channels] == [
            "image", "state", "action", "reward", "terminated", "truncated", "frame_index"]
        np.testing.assert_array_equal(recording.numeric("state"), episode["observations"]["state"][:n])
        np.testing.assert_array_equal(recording.numeric("action"), episode["actions"])
        np.testing.assert_array_equal(recording.numeric("reward")[:, 0], episode["rewards"])
        np.testing.assert_array_equal(recording.numeric("terminated")[:, 0], [0] * (n - 1) + [1])
        for i in range(n):
            np.testing.assert_array_equal(recording.image("image", i), episode["observations"]["image"][i])
        np.testing.assert_allclose(recording.time_stamps, np.arange(n) / 10)
        assert json.loads(recording.info["source"])["dataset_id"] == "test/forklift/demo-v0"
    # its folder works as well as its id, and episodes can be chosen
    folder = tmp_path / "minari" / "test" / "forklift" / "demo-v0"
    import_hdf5(folder, tmp_path / "one", episodes=[1], label="one")
    assert [r.label for r in mlr.Memory.open(tmp_path / "one").recordings] == ["one-ep000001"]
    with pytest.raises(ValueError, match="no episode 9"):
        import_minari(folder, tmp_path / "m", episodes=[9])
    with pytest.raises(FileNotFoundError):
        import_minari("test/forklift/none-v0", tmp_path / "m")


@needs_minari
def test_a_minari_file_cut_short_is_refused_and_the_memory_is_unchanged(tmp_path, minari_dataset):
    memory = tmp_path / "memory"
    import_minari("test/forklift/demo-v0", memory, episodes=[0], label="kept")
    before = sorted(p.name for p in memory.iterdir())
    data_file = tmp_path / "minari" / "test" / "forklift" / "demo-v0" / "data" / "main_data.hdf5"
    data = data_file.read_bytes()
    data_file.write_bytes(data[: len(data) // 2])
    with pytest.raises(mlr.FormatError, match="unreadable"):
        import_minari("test/forklift/demo-v0", memory)
    assert sorted(p.name for p in memory.iterdir()) == before


@needs_minari
def test_the_command_line(tmp_path, mlr_cli, minari_dataset):
    robomimic_file(tmp_path / "lift.hdf5")
    out = mlr_cli("import", "hdf5", tmp_path / "lift.hdf5", tmp_path / "memory", "--filter-key", "valid", "-q")
    assert "imported 1 recording(s), 5 samples" in out.stdout
    out = mlr_cli("import", "hdf5", tmp_path / "lift.hdf5", tmp_path / "memory", "--demos", "3,demo_4", "-q")
    assert f"imported 2 recording(s), {LENGTHS[3] + LENGTHS[4]} samples" in out.stdout
    folder = tmp_path / "minari" / "test" / "forklift" / "demo-v0"
    out = mlr_cli("import", "hdf5", folder, tmp_path / "minari-memory", "--episodes", "0-1", "-q")
    assert "imported 2 recording(s), 10 samples" in out.stdout
    bad = mlr_cli("import", "hdf5", tmp_path / "lift.hdf5", tmp_path / "m", "--episodes", "1", check=False)
    assert bad.returncode == 1 and "does not apply to a robomimic file" in bad.stderr


def test_a_file_libhdf5_would_read_forever_is_refused_and_never_opened_here(tmp_path, monkeypatch):
    """The fuzzer made a file on which libhdf5 reads an attribute forever
    (tests/fuzz/regressions/py_robomimic/timeout-*); a child standing in for that read
    is stopped at the limit, and the import says why."""
    from mlr.interop import hdf5

    robomimic_file(tmp_path / "demos.hdf5")
    monkeypatch.setattr(hdf5, "PROBE_TIMEOUT_S", 1.0)
    monkeypatch.setattr(hdf5, "_PROBE", "import time; time.sleep(60)")
    with pytest.raises(mlr.FormatError, match=r"still reading its structure after 1 s \(mlr.interop.hdf5.PROBE_TIMEOUT_S"):
        import_robomimic(tmp_path / "demos.hdf5", tmp_path / "memory")
    assert not (tmp_path / "memory").exists() or not any((tmp_path / "memory").iterdir())


def test_the_child_walks_every_group_and_dataset(tmp_path):
    """The child's walk reaches every object, attributes of odd types on the way
    included (each read is on its own: one Python error does not end the walk)."""
    import subprocess

    from mlr.interop import hdf5

    path = tmp_path / "odd.hdf5"
    with h5py.File(path, "w") as f:
        f.attrs.create("odd", data=np.zeros(1), dtype=h5py.enum_dtype({"a": 0}, basetype="i1"))
        f["a/b"] = np.arange(3)
        f["a"].attrs["fine"] = 1
    traced = hdf5._PROBE.replace("    seen += 1", "    seen += 1\n    print(obj.name)")
    out = subprocess.run([sys.executable, "-c", traced, str(path)], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["/", "/a", "/a/b"]


def test_a_crash_in_libhdf5_is_a_format_error_naming_the_signal(tmp_path, monkeypatch):
    from mlr.interop import hdf5

    robomimic_file(tmp_path / "demos.hdf5")
    monkeypatch.setattr(hdf5, "_PROBE", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    with pytest.raises(mlr.FormatError, match=r"libhdf5 crashed reading its structure \(SIGSEGV"):
        import_robomimic(tmp_path / "demos.hdf5", tmp_path / "memory")
    monkeypatch.undo()
    assert import_robomimic(tmp_path / "demos.hdf5", tmp_path / "memory")["samples"] == sum(LENGTHS)


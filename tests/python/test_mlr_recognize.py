"""mlr-recognize, the standalone C++ recognizer, end to end: images, folders and raw
float32 queries on stdin give the same answers as mlr.Recognizer in Python."""

import json
import os
import shutil

import numpy as np
import pytest

import mlr
from mlr.examples import corridor_drive


@pytest.fixture(scope="module")
def memory(tmp_path_factory):
    root = tmp_path_factory.mktemp("recognize")
    images, commands = corridor_drive(frames=60, height=24, width=32, seed=3)
    pre = mlr.Preprocess.image(24, 32, 3, gray=True)
    X = np.stack([pre.apply(im) for im in images])
    e = mlr.learn(X, n_components=6, preprocess=pre)
    r = mlr.Recognizer(e, inputs=X, outputs=commands, provenance=[("drive", i, 0.1 * i) for i in range(60)])
    e.save(root / "model.mlr")
    r.save(root / "memory.idx")
    (root / "queries").mkdir()
    for i in (0, 17, 42):
        mlr.write_image(root / "queries" / f"q{i:02d}.png", images[i])
    return root, e, r, X


def lines(result):
    return [json.loads(line) for line in result.stdout.decode().splitlines()]


def test_binary_is_on_path(mlr_recognize):
    assert shutil.which("mlr-recognize") is not None, "pip install . puts mlr-recognize on PATH"
    assert mlr_recognize("--version").stdout.decode().strip() == f"mlr-recognize {mlr.__version__}"
    assert "usage: mlr-recognize" in mlr_recognize("--help").stdout.decode()


def test_images_and_folders(memory, mlr_recognize):
    root, e, r, X = memory
    result = mlr_recognize("--model", root / "model.mlr", "--index", root / "memory.idx", root / "queries")
    assert result.returncode == 0, result.stderr
    answers = lines(result)
    assert [a["query"].rsplit("/", 1)[1] for a in answers] == ["q00.png", "q17.png", "q42.png"]
    for answer, i in zip(answers, (0, 17, 42)):
        expected = r.recognize(X[i])
        assert answer["consensus"] == expected.consensus == i
        assert answer["agreement"] == expected.agreement
        assert answer["reason"] == "match"
        for metric in ("msd", "smsd", "mncs", "smcs"):
            assert answer["best"][metric]["index"] == expected.best[metric][0]
            assert answer["best"][metric]["score"] == pytest.approx(expected.best[metric][1], rel=1e-5, abs=1e-5)
        np.testing.assert_allclose(answer["output"], expected.output, rtol=1e-6)
        assert answer["novelty"] == pytest.approx(expected.novelty, rel=1e-4)
        assert answer["provenance"] == {"recording": "drive", "index": i, "time_stamp": pytest.approx(0.1 * i)}


def test_raw_vectors_on_stdin(memory, mlr_recognize):
    root, e, r, X = memory
    queries = X[[5, 6]].astype(np.float32)
    result = mlr_recognize("--model", root / "model.mlr", "--index", root / "memory.idx", "--stdin",
                           stdin=queries.tobytes())
    assert result.returncode == 0, result.stderr
    answers = lines(result)
    assert [a["query"] for a in answers] == [0, 1]
    assert [a["consensus"] for a in answers] == [5, 6]


def test_projected_vectors_and_rule_override(memory, mlr_recognize):
    root, e, r, X = memory
    omega = e.project(X[[9]])
    result = mlr_recognize("--model", root / "model.mlr", "--index", root / "memory.idx", "--stdin", "--projected",
                           "--rule", "agree", "--novelty-threshold", "none", stdin=omega.tobytes())
    answers = lines(result)
    assert answers[0]["consensus"] == 9 and answers[0]["novelty"] is None


def test_errors(memory, tmp_path, mlr_recognize):
    root, e, r, X = memory
    model, index = root / "model.mlr", root / "memory.idx"
    assert mlr_recognize("--model", model).returncode == 2
    assert mlr_recognize("--model", model, "--index", index, "--bogus", "x").returncode == 2
    missing = mlr_recognize("--model", tmp_path / "none.mlr", "--index", index, root / "queries")
    assert missing.returncode == 2 and b"none.mlr" in missing.stderr
    corrupt = tmp_path / "bad.idx"
    corrupt.write_bytes(index.read_bytes()[:100])
    result = mlr_recognize("--model", model, "--index", corrupt, root / "queries")
    assert result.returncode == 2 and b"truncated" in result.stderr
    # a bad query is reported on its line; the others are still answered
    (tmp_path / "q").mkdir()
    mlr.write_image(tmp_path / "q" / "a.png", np.zeros((24, 32, 3), np.uint8))
    mlr.write_image(tmp_path / "q" / "b.png", np.zeros((10, 10, 3), np.uint8))
    result = mlr_recognize("--model", model, "--index", index, tmp_path / "q")
    answers = lines(result)
    assert result.returncode == 1 and "consensus" in answers[0]
    assert "expected an image of 24 x 32 x 3, got 10 x 10 x 3" in answers[1]["error"]
    short = mlr_recognize("--model", model, "--index", index, "--stdin",
                          stdin=np.zeros(10, np.float32).tobytes())
    assert short.returncode == 1 and "ended inside query 0" in lines(short)[0]["error"]



# --sim: the closed loop in the forklift simulation, against the same loop in Python
SIM = ["--sim", "--episodes", 3, "--seed", 100, "--width", 64, "--height", 48]
WALL_CLOCK = ("latency_ms_p50", "latency_ms_p99", "wall_s", "steps_per_s")


@pytest.fixture(scope="module")
def forklift_memory(tmp_path_factory, mlr_recognize):
    # the package builds with the simulation (MLR_BUILD_SIM is on by default)
    built = mlr_recognize("--model", "m", "--index", "i", "--sim")
    assert b"built without the simulation" not in built.stderr
    import mlr.envs as envs
    root = tmp_path_factory.mktemp("sim")
    env = envs.ForkliftEnv(width=64, height=48)
    pre = mlr.Preprocess.image(48, 64, 3, gray=True, height=24, width=32, channel="camera")
    X, Y = [], []
    for seed in range(5):
        # noisy demonstrations: the noisy action is driven, the clean one recorded
        expert = envs.ForkliftExpert(noise=[0.1, 0.3, 0], seed=seed)
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            action = expert(env)
            X.append(pre.apply(obs["camera"]))
            Y.append(action)
            obs, _, terminated, truncated, _ = env.step(expert.perturb(action))
            done = terminated or truncated
    X, Y = np.stack(X), np.stack(Y)
    e = mlr.learn(X, n_components=20, preprocess=pre)
    r = mlr.Recognizer(e, inputs=X, outputs=Y, novelty_threshold=float("inf"))
    e.save(root / "model.mlr")
    r.save(root / "memory.idx")
    return root, env, pre, r


@pytest.fixture(scope="module")
def run_sim(mlr_recognize):
    """mlr-recognize on forklift_memory's model and index (root), with args."""

    def run(root, *args, env=None):
        return mlr_recognize("--model", root / "model.mlr", "--index", root / "memory.idx", *args, env=env)

    return run


def without_wall_clock(line):
    return {k: v for k, v in line.items() if k not in WALL_CLOCK}


def test_sim_closed_loop_is_deterministic(forklift_memory, run_sim):
    root = forklift_memory[0]
    first, second = run_sim(root, *SIM), run_sim(root, *SIM, "--json")
    assert first.returncode == 0, first.stderr
    assert second.returncode == 0, second.stderr
    *episodes, summary = lines(first)
    assert [ep["seed"] for ep in episodes] == [100, 101, 102]
    for ep in episodes:
        fields = {"success", "collision", "steps", "time", "mean_route_distance", "progress"}
        assert fields <= set(ep)
        assert 0 < ep["latency_ms_p50"] <= ep["latency_ms_p99"]
        assert ep["gate_fires"] == 0  # the gate is off (novelty_threshold=inf)
    assert summary["episodes"] == 3 and summary["camera"] == [48, 64]
    assert summary["steps"] == sum(ep["steps"] for ep in episodes)
    rate = summary["success_rate"]
    assert 0 <= rate <= 1 and summary["successes"] == sum(ep["success"] for ep in episodes)
    low, high = summary["success_ci95"]
    assert 0 <= low <= rate <= high <= 1
    assert summary["steps_per_s"] > 0 and summary["gate_fire_rate"] == 0
    # the Python loop drives these held-out seeds to the goal every time
    assert rate >= 2 / 3, episodes
    # equal runs differ only in their wall-clock fields
    same = [without_wall_clock(line) for line in lines(second)]
    assert [without_wall_clock(line) for line in lines(first)] == same


def test_sim_drives_as_the_python_loop_does(forklift_memory, run_sim):
    root, env, pre, r = forklift_memory
    obs, _ = env.reset(seed=100)
    steps, route_distance, done = 0, 0.0, False
    while not done:
        action = np.asarray(r.recognize(pre.apply(obs["camera"])).output)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        route_distance += info["route_distance"]
        done = terminated or truncated
    # the camera's size comes from the model
    episode = lines(run_sim(root, "--sim", "--episodes", 1, "--seed", 100))[0]
    assert episode["steps"] == steps
    assert (episode["success"], episode["collision"]) == (info["is_success"], info["collision"])
    assert episode["time"] == pytest.approx(info["time"])
    assert episode["progress"] == pytest.approx(info["progress"], rel=1e-12)
    assert episode["mean_route_distance"] == pytest.approx(route_distance / steps, rel=1e-9)


def test_both_closed_loops_give_the_same_episodes_and_statistics(forklift_memory, mlr_recognize, tmp_path):
    """mlr-recognize --sim (C++) and mlr evaluate's loop (Python, MLRPolicy) on one model
    file and the same seeds: the same episodes, and the same summary, by one definition."""
    from mlr.evaluate import run_episodes

    root, env, _, r = forklift_memory
    model = mlr.Model.from_recognizer(r, {"env": "mlr/Forklift-v0", "task": "route"})
    model.save(tmp_path / "one.mlr")
    *cpp, cpp_summary = lines(mlr_recognize("--model", tmp_path / "one.mlr", "--sim", "--episodes", 3, "--seed", 100))
    python = run_episodes(env, lambda env: mlr.MLRPolicy(tmp_path / "one.mlr"), [100, 101, 102], progress=False)
    for c, p in zip(cpp, python["episodes"]):
        assert (c["seed"], c["success"], c["collision"], c["steps"], c["gate_fires"]) == (
            p["seed"], p["success"], p["collision"], p["steps"], p["gate_fires"])
        assert c["return"] == pytest.approx(p["return"], rel=1e-9)
        assert c["mean_route_distance"] == pytest.approx(p["mean_route_distance"], rel=1e-9)
    s = python["summary"]
    for key in ("episodes", "successes", "collisions", "steps", "gate_fire_rate"):
        assert cpp_summary[key] == s[key], key
    for key in ("success_rate", "return_mean", "mean_route_distance", "mean_time"):
        assert cpp_summary[key] == pytest.approx(s[key], rel=1e-9), key
    assert cpp_summary["success_ci95"] == pytest.approx(s["success_ci95"], rel=1e-12)
    assert cpp_summary["return_ci95"] == pytest.approx(s["return_ci95"], rel=1e-9)


def test_sim_errors(forklift_memory, run_sim):
    root = forklift_memory[0]
    # a model learned on 64 x 48 images and a camera of 160 x 120
    wrong_size = run_sim(root, "--sim", "--width", 160, "--height", 120)
    assert wrong_size.returncode == 2 and wrong_size.stdout == b""
    message = wrong_size.stderr.decode()
    assert "channel 'camera': expected a 48 x 64 x 3 uint8 image, got 120 x 160 x 3 uint8 image" in message
    assert "--height and --width" in message
    task = run_sim(root, "--sim", "--task", "fly")
    assert task.returncode == 2 and b"unknown task 'fly'" in task.stderr
    # the renderer's own error when it cannot make a GL context
    gl = run_sim(root, "--sim", env={**os.environ, "MLR_GL_BACKEND": "vulkan"})
    assert gl.returncode == 2 and b"MLR_GL_BACKEND is 'vulkan'" in gl.stderr
    assert run_sim(root, "--sim", "--episodes", 0).returncode == 2
    assert run_sim(root, "--episodes", 3).returncode == 2  # a --sim option without --sim
    assert run_sim(root, "--sim", root / "q.png").returncode == 2

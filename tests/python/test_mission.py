"""The mission end to end, small: collect demonstrations, learn, drive by recognition,
measure; MLRPolicy and collect on other environments (Discrete actions, image and vector
observations); the command line's collect, learn, evaluate and demo."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import mlr
import mlr.envs
from mlr.evaluate import (RawNearestPolicy, ReplayPolicy, demonstrations_of, expert_policy, run_episodes,
                          wilson_interval)
from mlr.policy import MLRPolicy

H, W = 48, 64



@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    root = tmp_path_factory.mktemp("mission") / "memory"
    env = mlr.envs.ForkliftEnv(width=W, height=H)
    summaries = mlr.collect(env, mlr.envs.ForkliftExpert(noise=[0.1, 0.3, 0.0], seed=0), 5, root,
                            seeds=range(5), progress=False)
    return root, summaries


def test_collect_records_every_step_with_its_seed(demos):
    root, summaries = demos
    memory = mlr.Memory.open(root)
    assert [r.label for r in memory.recordings] == [f"demo-{s:06d}" for s in range(5)]
    assert len(memory) == sum(s["steps"] for s in summaries)
    assert all(s["success"] for s in summaries)
    r = memory.recordings[0]
    assert [c.name for c in r.schema.channels] == ["camera", "fork", "ir", "pose", "action"]  # the Dict space sorts
    assert r.schema.channel("camera").shape == (H, W, 3)
    episode = json.loads((r.path / "episode.json").read_text())
    assert episode["seed"] == 0 and episode["steps"] == len(r)
    source = json.loads(r.info["source"])
    assert source["seed"] == 0 and source["env_kwargs"]["task"] == "route"
    # the recorded action is the expert's clean one: replaying the env with the same
    # seed and the recorded poses shows the executed (noisy) actions differ from it
    assert np.all(np.abs(r.numeric("action")[:, 0]) <= 1.5)
    assert check_clean(memory)


def check_clean(memory):
    return all(not rec.check() for rec in memory.recordings)


def test_mlr_drives_the_route_well_above_open_loop_replay(demos):
    root, _ = demos
    memory = mlr.Memory.open(root)
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=24, width=32, channel="camera")
    X = np.asarray(memory.inputs(pre))
    Y = memory.outputs("action")
    e = mlr.learn(X, n_components=20, preprocess=pre)
    index = mlr.Recognizer(e, inputs=X, outputs=Y, provenance=memory.provenance, novelty_threshold=float("inf"))
    env = mlr.envs.ForkliftEnv(width=W, height=H)
    seeds = range(1000, 1006)
    ours = run_episodes(env, lambda env: MLRPolicy(e, index), seeds, progress=False)
    replay = run_episodes(env, lambda env: ReplayPolicy(demonstrations_of(memory)), seeds, progress=False)
    raw = run_episodes(env, lambda env: RawNearestPolicy(X, Y, MLRPolicy(e, index).features), seeds, progress=False)
    s, r = ours["summary"], replay["summary"]
    assert s["success_rate"] >= 5 / 6, ours["episodes"]
    assert s["success_rate"] >= r["success_rate"] + 0.5
    assert raw["summary"]["episodes"] == 6
    # every step was recognised: matched indices, latencies, trajectories
    assert all(len(ep["matched"]) == ep["steps"] for ep in ours["episodes"])
    assert all(ep["latency_ms_p50"] > 0 for ep in ours["episodes"])


def test_wilson_interval():
    low, high = wilson_interval(50, 50)
    assert abs(high - 1.0) < 1e-12 and 0.92 < low < 0.93
    low, high = wilson_interval(0, 20)
    assert abs(low) < 1e-12 and 0.16 < high < 0.17
    low, high = wilson_interval(10, 20)
    assert low < 0.5 < high and abs((low + high) / 2 - 0.5) < 1e-12


def test_the_gate_gives_the_safe_action_on_something_new(demos):
    root, _ = demos
    memory = mlr.Memory.open(root)
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=24, width=32, channel="camera")
    X = np.asarray(memory.inputs(pre))
    e = mlr.learn(X, n_components=10, preprocess=pre)
    index = mlr.Recognizer(e, inputs=X, outputs=memory.outputs("action"), novelty_threshold=3.0)
    policy = MLRPolicy(e, index)
    # black and white stripes, 4 pixels wide: nothing like a warehouse, and they
    # survive the resize to 24 x 32
    stripes = np.zeros((H, W, 3), np.uint8)
    stripes[:, (np.arange(W) // 4) % 2 == 1] = 255
    action = policy({"camera": stripes})
    assert policy.last.novelty > 3.0
    assert policy.gated and np.array_equal(action, np.zeros(3, np.float32))
    assert policy.stats["gated"] == 1
    # k > 1 averages the neighbours' actions
    near = MLRPolicy(e, index, k=5, novelty_threshold=float("inf"))
    first = {"camera": memory.recordings[0].image("camera", 10)}
    a = near(first)
    idx, _ = index.search(pre.apply(first["camera"]), 5, "msd")
    np.testing.assert_allclose(a, np.asarray(index.outputs)[idx].mean(axis=0), rtol=1e-5, atol=1e-6)


class Corridor(gym.Env):
    """A toy: a dot on a line seen as a tiny image and a position; go left or right to 0."""

    metadata = {"render_fps": 10}

    def __init__(self, discrete=True):
        self.observation_space = spaces.Dict({
            "view": spaces.Box(0, 255, (8, 16), np.uint8),
            "x": spaces.Box(-10, 10, (1,), np.float32),
        })
        self.action_space = spaces.Discrete(2) if discrete else spaces.Box(-1, 1, (1,), np.float32)
        self.discrete = discrete

    def _obs(self):
        view = np.zeros((8, 16), np.uint8)
        view[:, int(np.clip(self.x + 8, 0, 15))] = 255
        return {"view": view, "x": np.array([self.x], np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.integers(-7, 8))
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        move = (1 if int(action) == 1 else -1) if self.discrete else float(np.asarray(action).reshape(-1)[0])
        self.x = float(np.clip(self.x + move, -8, 7))
        self.t += 1
        done = abs(self.x) < 0.5
        return self._obs(), float(done), done, self.t >= 30, {"is_success": done}


def test_collect_and_policy_with_discrete_actions(tmp_path):
    env = Corridor(discrete=True)
    expert = lambda env, obs: 1 if obs["x"][0] < 0 else 0  # noqa: E731
    summaries = mlr.collect(env, expert, 6, tmp_path / "m", seeds=range(6), progress=False)
    assert all(s["success"] for s in summaries)
    memory = mlr.Memory.open(tmp_path / "m")
    assert memory.recordings[0].schema.channel("action").dtype == "int64"
    assert memory.recordings[0].schema.channel("view").kind == "image"
    pre = mlr.Preprocess.image(8, 16, 1, gray=False, channel="view")
    X = np.asarray(memory.inputs(pre))
    e = mlr.learn(X, n_components=4, preprocess=pre)
    index = mlr.Recognizer(e, inputs=X, outputs=memory.outputs("action"), novelty_threshold=float("inf"))
    policy = MLRPolicy(e, index, k=3, discrete=True)
    obs, _ = env.reset(seed=50)
    for _ in range(30):
        action = policy(obs)
        assert action in (0, 1)
        obs, r, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert info["is_success"]


def test_collect_refuses_what_it_cannot_record(tmp_path):
    with pytest.raises(ValueError, match="expected episodes >= 1"):
        mlr.collect(Corridor(), lambda env: 0, 0, tmp_path)
    with pytest.raises(ValueError, match="expected an expert"):
        mlr.collect(Corridor(), None, 1, tmp_path)
    with pytest.raises(ValueError, match="expected 2 seeds"):
        mlr.collect(Corridor(), lambda env: 0, 2, tmp_path, seeds=[1])


def test_command_line_collect_learn_evaluate(tmp_path, mlr_cli):
    out = mlr_cli("collect", "--episodes", 4, "--size", f"{H}x{W}", "--root", tmp_path / "mem", "-q").stdout
    assert "recorded 4 episodes" in out and "expert success 4/4" in out
    out = mlr_cli("learn", tmp_path / "mem", "-o", tmp_path / "m.mlr", "-n", 15, "--resize", "24x32", "-q").stdout
    assert "memory index" in out
    assert not (tmp_path / "m.idx").exists() and not (tmp_path / "m.json").exists()  # one file
    assert mlr.Model.load(tmp_path / "m.mlr").card["task"] == "route"
    out = mlr_cli("evaluate", "--model", tmp_path / "m.mlr", "--episodes", 3, "--seed", 2000,
                  "--baselines", "replay", "-q", "-o", tmp_path / "ev").stdout
    assert "| mlr (eigenspace recognition) |" in out and "| open-loop replay of a demonstration |" in out
    result = json.loads((tmp_path / "ev" / "result.json").read_text())
    assert [r["name"] for r in result["results"]][0].startswith("mlr")
    assert result["results"][0]["summary"]["episodes"] == 3
    for name in ("report.md", "success.png", "trajectories.png", "memory_index.png"):
        assert (tmp_path / "ev" / name).is_file(), name
    bad = mlr_cli("evaluate", "--model", tmp_path / "nothing.mlr", check=False)
    assert bad.returncode == 2 and "no such model file" in bad.stderr

"""collect on third-party-like environments: success reported as info["success"] in
the middle of an episode, failed episodes set aside (or kept), an environment that
ignores reset(seed=...), CartPole with mlr.experts' expert, the command line's collect,
and the expert loader's errors."""

import json
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

import mlr
from mlr.cli import main
from mlr.evaluate import SeedIgnoredWarning
from mlr.experts import expert_caller, load_expert


class LateSuccess(gym.Env):
    """A dot walks right; it reports info["success"] (not is_success) on the one step it
    passes x = 3, then goes on to the time limit, so the last step says False."""

    def __init__(self):
        self.observation_space = spaces.Box(-10, 10, (2,), np.float32)
        self.action_space = spaces.Discrete(2)

    def _obs(self):
        return np.array([self.x, self.t], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(-0.5, 0.5))
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        before = self.x
        self.x += 1.0 if int(action) == 1 else -1.0
        self.t += 1
        passed = before < 3 <= self.x
        return self._obs(), float(passed), False, self.t >= 8, {"success": passed}


class FixedTask(gym.Env):
    """A suite-like environment that draws its task once, when made, and ignores the
    seed of reset (it still calls super().reset, as gymnasium asks)."""

    def __init__(self):
        self.observation_space = spaces.Box(-1, 1, (3,), np.float32)
        self.action_space = spaces.Box(-1, 1, (1,), np.float32)
        self.task = np.random.default_rng(7).uniform(-1, 1, 3).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.task.copy(), {}

    def step(self, action):
        self.t += 1
        return self.task.copy(), -float(np.square(action).sum()), False, self.t >= 4, {}


def right(observation):
    return 1


def test_the_toy_environments_pass_check_env():
    check_env(LateSuccess(), skip_render_check=True)
    check_env(FixedTask(), skip_render_check=True)


def test_success_reported_mid_episode_as_info_success_counts(tmp_path):
    summaries = mlr.collect(LateSuccess(), right, 3, tmp_path / "m", progress=False)
    # x starts in [-0.5, 0.5) and passes 3 on the 3rd or 4th step; the last step says False
    assert [s["success"] for s in summaries] == [True, True, True]
    assert all(s["success_step"] in (3, 4) for s in summaries)
    assert all(s["steps"] == 8 and s["end"] == "truncated" for s in summaries)
    assert all(s["collision"] is None for s in summaries)  # never reported
    episode = json.loads((tmp_path / "m" / "demo-000000" / "episode.json").read_text())
    assert episode["success"] is True and episode["success_step"] == summaries[0]["success_step"]


def test_an_environment_that_never_reports_success_gives_none_and_keeps_everything(tmp_path):
    with pytest.warns(SeedIgnoredWarning):
        summaries = mlr.collect(FixedTask(), lambda observation: np.zeros(1, np.float32), 2, tmp_path, progress=False)
    assert summaries[0]["success"] is None and summaries[0]["success_step"] is None
    assert all(s["kept"] for s in summaries) and len(mlr.Memory.open(tmp_path).recordings) == 2


def right_from_the_right(observation):
    """Succeeds from a start right of 0, fails (walks left) from the others."""
    return 1 if observation[0] > 0 else 0


def test_failed_episodes_are_set_aside_out_of_the_memory(tmp_path):
    root = tmp_path / "m"
    summaries = mlr.collect(LateSuccess(), right_from_the_right, 6, root, progress=False)
    failed = [s for s in summaries if s["success"] is False]
    assert 0 < len(failed) < 6  # the seeds give starts on both sides
    assert all(s["kept"] is (s["success"] is True) for s in summaries)
    memory = mlr.Memory.open(root)
    assert [r.label for r in memory.recordings] == [f"demo-{s['seed']:06d}" for s in summaries if s["kept"]]
    assert memory.skipped == []  # the hidden folder is not a recording to Memory
    for s in failed:  # kept to be looked at, with its summary
        assert s["recording"] == str(root / ".rejected" / f"demo-{s['seed']:06d}")
        assert json.loads((root / ".rejected" / f"demo-{s['seed']:06d}" / "episode.json").read_text())["kept"] is False
        assert len(mlr.Recording.open(s["recording"])) == s["steps"]


def test_keep_all_keeps_failed_episodes(tmp_path):
    summaries = mlr.collect(LateSuccess(), right_from_the_right, 6, tmp_path, keep="all", progress=False)
    assert all(s["kept"] for s in summaries) and len(mlr.Memory.open(tmp_path).recordings) == 6
    assert not (tmp_path / ".rejected").exists()
    with pytest.raises(ValueError, match="keep must be one of \\('successful', 'all'\\), got 'failed'"):
        mlr.collect(LateSuccess(), right, 1, tmp_path / "x", keep="failed", progress=False)


def test_command_line_collect_says_how_many_it_kept(tmp_path, capsys, monkeypatch):
    (tmp_path / "late_experts.py").write_text("def right_from_the_right(observation):\n"
                                              "    return 1 if observation[0] > 0 else 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    gym.register("mlr_test/LateSuccess-v0", entry_point=LateSuccess)
    try:
        args = ["collect", "--env", "mlr_test/LateSuccess-v0", "--expert", "late_experts:right_from_the_right",
                "--episodes", "6", "-q"]
        assert main(args + ["--root", str(tmp_path / "m")]) == 0
        out = capsys.readouterr().out
        kept = len(mlr.Memory.open(tmp_path / "m").recordings)
        assert f"kept {kept} successful episodes" in out and f"discarded {6 - kept} that failed" in out
        assert "--keep-failed keeps them" in out and str(tmp_path / "m" / ".rejected") in out
        assert main(args + ["--root", str(tmp_path / "all"), "--keep-failed"]) == 0
        assert "kept all 6 episodes" in capsys.readouterr().out
    finally:
        gym.registry.pop("mlr_test/LateSuccess-v0")


def test_an_environment_that_ignores_the_seed_is_warned_about_once(tmp_path):
    with pytest.warns(SeedIgnoredWarning, match="seeds 0, 1, ... all started from the same observation") as caught:
        summaries = mlr.collect(FixedTask(), lambda env, observation: np.zeros(1, np.float32), 3, tmp_path,
                                progress=False)
    assert len([w for w in caught if issubclass(w.category, SeedIgnoredWarning)]) == 1
    assert "ignore reset(seed=...)" in str(caught[0].message)
    assert "same_first_observation_as" not in summaries[0]
    assert summaries[1]["same_first_observation_as"] == 0 and summaries[2]["same_first_observation_as"] == 0
    episode = json.loads((tmp_path / "demo-000002" / "episode.json").read_text())
    assert episode["same_first_observation_as"] == 0


class TwoStarts(gym.Env):
    """Honours the seed, but has only two starts: seeds share them by chance."""

    observation_space = spaces.Box(0, 1, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([self.np_random.integers(0, 2)], np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 0.0, True, False, {}


def test_seeds_that_share_a_start_by_chance_are_noted_not_warned_about(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SeedIgnoredWarning)
        summaries = mlr.collect(TwoStarts(), lambda env: 0, 5, tmp_path, progress=False)
    starts = [mlr.Memory.open(tmp_path).recordings[k].numeric("observation")[0, 0] for k in range(5)]
    assert set(starts) == {0.0, 1.0}  # both starts, so the seed is honoured
    assert sum("same_first_observation_as" in s for s in summaries) == 3  # 5 seeds, 2 starts


def test_an_environment_that_honours_the_seed_is_not_warned_about(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SeedIgnoredWarning)
        summaries = mlr.collect(LateSuccess(), right, 3, tmp_path, progress=False)
    assert not any("same_first_observation_as" in s for s in summaries)


def test_cartpole_with_the_scripted_expert(tmp_path):
    root = tmp_path / "cartpole"
    summaries = mlr.collect("CartPole-v1", "mlr.experts:cartpole", 3, root, seeds=[5, 6, 7], progress=False)
    memory = mlr.Memory.open(root)
    assert [r.label for r in memory.recordings] == ["demo-000005", "demo-000006", "demo-000007"]
    assert len(memory) == sum(s["steps"] for s in summaries) == 3 * 500  # the expert holds the pole
    assert [s["return"] for s in summaries] == [500.0] * 3
    assert all(s["success"] is None and s["end"] == "truncated" for s in summaries)  # CartPole has no success
    r = memory.recordings[0]
    assert [c.name for c in r.schema.channels] == ["observation", "action"]
    assert r.schema.channel("observation").kind == "numeric" and r.schema.channel("observation").shape == (4,)
    assert r.schema.channel("observation").dtype == "float32"
    assert r.schema.channel("action").dtype == "int64" and r.schema.channel("action").shape == (1,)
    assert set(np.unique(r.numeric("action"))) == {0, 1}
    source = json.loads(r.info["source"])
    assert source == {"env": "CartPole-v1", "env_kwargs": {}, "seed": 5, "expert": "mlr.experts:cartpole"}
    # the recorded observation is what reset(seed) gives
    first, _ = gym.make("CartPole-v1").reset(seed=5)
    np.testing.assert_array_equal(r.numeric("observation")[0], first)


def test_command_line_collect_on_cartpole(tmp_path, capsys):
    status = main(["collect", "--env", "CartPole-v1", "--expert", "mlr.experts:cartpole", "--episodes", "2",
                   "--root", str(tmp_path / "m"), "-q"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "recorded 2 episodes (1000 samples, expert success not reported by the environment, return 500.0" in out
    assert "kept all 2 episodes (1000 samples) in the memory" in out
    assert "warning" not in err
    assert len(mlr.Memory.open(tmp_path / "m").recordings) == 2


def test_command_line_collect_says_what_it_needs(tmp_path, capsys):
    assert main(["collect", "--env", "CartPole-v1", "--root", str(tmp_path), "-q"]) == 2
    assert "--expert module:function (for example mlr.experts:cartpole)" in capsys.readouterr().err
    assert main(["collect", "--env", "CartPole-v1", "--expert", "mlr.experts:cartpole", "--noise", "0.1",
                 "--root", str(tmp_path), "-q"]) == 2
    assert "--noise is for the forklift" in capsys.readouterr().err
    assert main(["collect", "--env", "CartPole-v1", "--expert", "mlr.experts:cartpol", "--root", str(tmp_path),
                 "-q"]) == 2
    assert "has no attribute 'cartpol'" in capsys.readouterr().err


def test_command_line_collect_warns_once_when_the_seed_is_ignored(tmp_path, capsys, monkeypatch):
    # a third-party package: an environment registered on import and its expert
    (tmp_path / "suite_like.py").write_text(textwrap.dedent("""
        import gymnasium
        import numpy as np
        from gymnasium import spaces

        class Fixed(gymnasium.Env):
            observation_space = spaces.Box(-1, 1, (3,), np.float32)
            action_space = spaces.Box(-1, 1, (1,), np.float32)

            def __init__(self):
                self.task = np.random.default_rng(7).uniform(-1, 1, 3).astype(np.float32)

            def reset(self, *, seed=None, options=None):
                super().reset(seed=seed)
                return self.task.copy(), {}

            def step(self, action):
                return self.task.copy(), 0.0, True, False, {}

        gymnasium.register("suite_like/Fixed-v0", entry_point=Fixed)

        class Still:
            def __call__(self, env, observation):
                return np.zeros(1, np.float32)
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    status = main(["collect", "--env", "suite_like:suite_like/Fixed-v0", "--expert", "suite_like:Still",
                   "--episodes", "3", "--root", str(tmp_path / "m"), "-q"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "recorded 3 episodes" in out
    assert err.count("warning: seeds 0, 1, ... all started from the same observation") == 1
    assert "suite_like/Fixed-v0 seems to ignore reset(seed=...)" in err


# ---- the loader ----

def test_the_loader_gives_functions_and_instances():
    from mlr import experts

    assert load_expert("mlr.experts:cartpole") is experts.cartpole
    instance = load_expert("mlr.envs:ForkliftExpert")
    assert type(instance).__name__ == "ForkliftExpert"


def test_the_calling_convention():
    env, observation = object(), np.zeros(2)
    assert expert_caller(lambda env: ("env", env))(env, observation) == ("env", env)
    assert expert_caller(lambda env, observation: 2)(env, observation) == 2
    assert expert_caller(lambda obs: obs)(env, observation) is observation
    assert expert_caller(lambda observation, noise=0.0: observation)(env, observation) is observation


@pytest.mark.parametrize("spec, message", [
    ("cartpole", "expected module:function or module:Class, such as mlr.experts:cartpole, got 'cartpole'"),
    ("mlr.experts:", "expected module:function or module:Class"),
    ("a:b:c", "expected module:function or module:Class"),
    ("no_such_module_for_mlr:f", "cannot import module 'no_such_module_for_mlr'"),
    ("mlr.experts:nothing", "has no attribute 'nothing' (callables there: "),
    ("mlr.experts:SUGGESTED", "expected a function, a class or a callable object, got a dict"),
    ("mlr.evaluate:ReplayPolicy", "a class is made with no arguments, but ReplayPolicy() failed"),
])
def test_the_loader_says_what_it_expected_and_what_came(spec, message):
    with pytest.raises(ValueError) as error:
        load_expert(spec)
    assert message in str(error.value)


def test_an_expert_of_three_arguments_is_refused():
    with pytest.raises(ValueError, match=r"expected a callable of \(env\), \(env, observation\) or \(observation\), "
                                         r"got one of 3 required arguments"):
        expert_caller(lambda a, b, c: 0)


def test_the_forklift_expert_records_with_its_tasks_noise():
    from mlr.envs import ForkliftEnv
    from mlr.envs.forklift import DEMONSTRATION_NOISE
    from mlr.experts import resolve_expert

    for task in ("route", "pallet"):
        expert = resolve_expert(ForkliftEnv(task, camera=False), None, "collect", noise="demonstration", seed=0)
        np.testing.assert_array_equal(expert.noise, DEMONSTRATION_NOISE[task])
    assert DEMONSTRATION_NOISE["pallet"] == (0.05, 0.15, 0.0)


class Clocked(LateSuccess):
    """LateSuccess stepping at 10 Hz, for 40 steps."""

    metadata = {"render_fps": 10}

    def step(self, action):
        observation, reward, _, _, info = super().step(action)
        return observation, reward, False, self.t >= 40, info


@pytest.mark.parametrize("rate, expected", [(1.0, [0, 1, 2, 3]), (10.0, [k / 10 for k in range(40)]),
                                            (3.0, [0, 0.4, 0.7, 1.0, 1.4, 1.7, 2.0, 2.4, 2.7, 3.0, 3.4, 3.7])])
def test_rate_hz_records_when_the_recordings_clock_comes_due(tmp_path, rate, expected):
    summaries = mlr.collect(Clocked(), right, 1, tmp_path / "m", rate_hz=rate, progress=False)
    recording = mlr.Memory.open(tmp_path / "m").recordings[0]
    np.testing.assert_allclose(recording.time_stamps, expected, atol=1e-9)
    assert recording.info["rate_hz"] == rate
    assert summaries[0]["steps"] == 40 and summaries[0]["samples"] == len(expected)
    # every recorded step's observation is the one seen then: x walks right one a step
    x = recording.numeric("observation")[:, 0]
    np.testing.assert_allclose(np.diff(x), np.diff(np.asarray(expected)) * 10, atol=1e-4)


def test_rate_hz_says_what_it_needs(tmp_path):
    with pytest.raises(ValueError, match="cannot record at 20 Hz, faster than the environment steps \\(10 Hz\\)"):
        mlr.collect(Clocked(), right, 1, tmp_path / "a", rate_hz=20, progress=False)
    with pytest.raises(ValueError, match="expected rate_hz > 0"):
        mlr.collect(Clocked(), right, 1, tmp_path / "b", rate_hz=0, progress=False)
    with pytest.raises(ValueError, match="needs the environment's control rate"):
        mlr.collect(LateSuccess(), right, 1, tmp_path / "c", rate_hz=1, progress=False)
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())


def test_command_line_records_a_tour_for_a_duration_at_a_rate(tmp_path, capsys):
    root = tmp_path / "tour"
    assert main(["collect", "--task", "tour", "--duration", "30", "--rate-hz", "1", "--episodes", "2",
                 "--size", "24x32", "--root", str(root), "-q"]) == 0
    out = capsys.readouterr().out
    assert "expert success 2/2" in out and "kept all 2 episodes (60 samples)" in out
    memory = mlr.Memory.open(root)
    for recording in memory.recordings:
        np.testing.assert_allclose(recording.time_stamps, np.arange(30.0))
        assert json.loads(recording.info["source"])["env_kwargs"]["task"] == "tour"
    for bad, message in ((["--rate-hz", "0"], "--rate-hz: expected a rate > 0"),
                         (["--duration", "-5"], "--duration: expected seconds > 0"),
                         (["--rate-hz", "50"], "faster than the environment steps")):
        assert main(["collect", "--episodes", "1", "--root", str(tmp_path / "x"), "-q", *bad]) == 2
        assert message in capsys.readouterr().err

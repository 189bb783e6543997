"""Evaluation on third-party-like environments: the one success rule (is_success or
success, at any step; unknown when never reported), the return's 95% t-interval in the
summary and table, the warning for an environment that ignores the seed, Discrete
actions from float policies, and `mlr evaluate --env CartPole-v1 --expert ...` on a model
built here with mlr.learn + mlr.Recognizer."""

import json
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import mlr
from mlr.cli import main
from mlr.evaluate import (EpisodeOutcome, SeedIgnoredWarning, expert_policy, mean_interval, run_episodes,
                          summarize, t_quantile_975, table)


class Walk(gym.Env):
    """A dot walks right from near 0. info says success under `key` on the step it
    passes 3 (and False on the others), or nothing at all when key is None."""

    def __init__(self, key="success", ignore_seed=False):
        self.observation_space = spaces.Box(-20, 20, (2,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.key, self.ignore_seed = key, ignore_seed

    def _obs(self):
        return np.array([self.x, self.t], np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=None if self.ignore_seed else seed)
        self.x = float(self.np_random.uniform(-0.5, 0.5)) if not self.ignore_seed else 0.25
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        assert isinstance(action, (int, np.integer)), type(action)  # a Discrete space takes ints
        before = self.x
        self.x += 1.0 if action == 1 else -1.0
        self.t += 1
        info = {} if self.key is None else {self.key: before < 3 <= self.x}
        return self._obs(), -abs(3.0 - self.x), False, self.t >= 8, info


def right(env):
    return lambda observation: np.array([1.0], np.float32)  # a float policy on a Discrete space


# ---- the success rule ----

def test_success_under_either_name_at_any_step_first_step_kept():
    for key in ("is_success", "success"):
        outcome = EpisodeOutcome()
        for step, value in enumerate([False, False, True, False], start=1):
            outcome.update(step, {key: value})
        assert outcome.success is True and outcome.success_step == 3
    outcome = EpisodeOutcome()
    outcome.update(1, {"is_success": False, "success": np.bool_(True)})
    assert outcome.success is True and outcome.success_step == 1


def test_success_unknown_when_never_reported_and_false_when_reported_false():
    outcome = EpisodeOutcome()
    for step in range(1, 5):
        outcome.update(step, {"distance": 1.0})
    assert outcome.success is None and outcome.success_step is None and outcome.collision is None
    outcome.update(5, {"is_success": False, "collision": 0})
    assert outcome.success is False and outcome.collision is False
    outcome.update(6, {"collision": True})
    assert outcome.collision is True


def test_run_episodes_counts_a_mid_episode_success():
    result = run_episodes(Walk("success"), right, range(3), progress=False)
    assert [e["success"] for e in result["episodes"]] == [True] * 3
    assert all(e["success_step"] in (3, 4) for e in result["episodes"])
    s = result["summary"]
    assert s["successes"] == 3 and s["success_rate"] == 1.0 and s["success_ci95"][1] == 1.0
    assert s["collisions"] is None and s["same_first_observation"] is None and result["warnings"] == []
    assert "| policy | 3/3 (100%) |" in table([result])


def test_without_success_the_summary_and_table_give_the_return_with_a_t_interval():
    result = run_episodes(Walk(None), right, range(4), progress=False)
    s = result["summary"]
    assert s["successes"] is None and s["success_rate"] is None and s["success_ci95"] is None
    returns = np.array([e["return"] for e in result["episodes"]])
    half = 3.1824 * returns.std(ddof=1) / math.sqrt(4)  # t(0.975, 3)
    np.testing.assert_allclose(s["return_ci95"], [returns.mean() - half, returns.mean() + half], rtol=1e-12)
    assert s["return_mean"] == pytest.approx(returns.mean()) and s["return_sd"] == pytest.approx(returns.std(ddof=1))
    row = table([result]).splitlines()[2]
    assert row.startswith("| policy | not reported | — | ")
    assert f"{returns.mean():.1f} ({s['return_ci95'][0]:.1f} to {s['return_ci95'][1]:.1f})" in row


def test_episodes_that_never_said_success_count_as_failures_once_one_did():
    episodes = [dict(e, success=None) for e in run_episodes(Walk("success"), right, range(2),
                                                              progress=False)["episodes"]]
    episodes[0]["success"] = True
    s = summarize(episodes)
    assert s["successes"] == 1 and s["success_rate"] == 0.5


def test_the_t_quantile():
    assert t_quantile_975(1) == pytest.approx(12.7062, abs=1e-4)
    assert t_quantile_975(19) == pytest.approx(2.0930, abs=1e-4)
    assert t_quantile_975(10 ** 6) == pytest.approx(1.959964, abs=1e-5)
    import scipy.stats as scipy_stats  # scikit-learn, a test dependency, brings scipy
    for df in (1, 2, 5, 29, 30, 31, 40, 100, 1000):
        assert t_quantile_975(df) == pytest.approx(float(scipy_stats.t.ppf(0.975, df)), abs=5e-5), df
    assert mean_interval([1.0]) is None
    with pytest.raises(ValueError, match="expected df >= 1, got 0"):
        t_quantile_975(0)


# ---- seeds ----

def test_an_environment_that_ignores_the_seed_is_warned_about():
    with pytest.warns(SeedIgnoredWarning, match="seeds 10, 11, ... all started from the same observation") as caught:
        result = run_episodes(Walk("success", ignore_seed=True), right, range(10, 13), progress=False)
    assert len([w for w in caught if issubclass(w.category, SeedIgnoredWarning)]) == 1
    assert result["summary"]["same_first_observation"] == [10, 11]
    assert len(result["warnings"]) == 1 and "Walk seems to ignore reset(seed=...)" in result["warnings"][0]


def test_the_same_seed_twice_is_not_an_ignored_seed():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SeedIgnoredWarning)
        result = run_episodes(Walk("success"), right, [4, 4], progress=False)
    assert result["summary"]["same_first_observation"] is None


# ---- experts as baselines ----

def test_the_expert_baseline_from_a_spec():
    env = gym.make("CartPole-v1")
    result = run_episodes(env, expert_policy("mlr.experts:cartpole"), range(2), progress=False)
    assert [e["return"] for e in result["episodes"]] == [500.0, 500.0]
    assert result["summary"]["success_rate"] is None


@pytest.fixture(scope="module")
def cartpole_model(tmp_path_factory):
    """Three expert episodes of CartPole and a model of their observations, built the
    way `mlr learn` would lay it out: MODEL and MODEL.idx side by side."""
    folder = tmp_path_factory.mktemp("cartpole")
    mlr.collect("CartPole-v1", "mlr.experts:cartpole", 3, folder / "memory", progress=False)
    memory = mlr.Memory.open(folder / "memory")
    pre = mlr.Preprocess.vector(4, channel="observation")
    X = np.asarray(memory.inputs(pre))
    e = mlr.learn(X, n_components=4, preprocess=pre)
    index = mlr.Recognizer(e, inputs=X, outputs=memory.outputs("action"), novelty_threshold=float("inf"))
    e.save(str(folder / "model.mlr"))
    index.save(str(folder / "model.idx"))
    return folder


def test_command_line_evaluate_on_cartpole_with_the_expert_baseline(cartpole_model, capsys):
    out_dir = cartpole_model / "evaluation"
    status = main(["evaluate", "--env", "CartPole-v1", "--model", str(cartpole_model / "model.mlr"),
                   "--expert", "mlr.experts:cartpole", "--baselines", "expert,replay",
                   "--memory", str(cartpole_model / "memory"), "--episodes", "2", "-q", "-o", str(out_dir)])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "| expert (mlr.experts:cartpole) | not reported | — | 500.0 (500.0 to 500.0) |" in out
    assert "| mlr (eigenspace recognition) | not reported |" in out
    assert "warning" not in err
    result = json.loads((out_dir / "result.json").read_text())
    assert [r["name"] for r in result["results"]] == ["mlr (eigenspace recognition)", "expert (mlr.experts:cartpole)",
                                                      "open-loop replay of a demonstration"]
    expert = result["results"][1]["summary"]
    assert expert["return_mean"] == 500.0 and expert["return_ci95"] == [500.0, 500.0]
    assert "warning" not in result["setup"]
    assert "return, mean (95% CI)" in (out_dir / "report.md").read_text()


def test_command_line_evaluate_says_what_it_needs(cartpole_model, capsys):
    model = str(cartpole_model / "model.mlr")
    # no expert for CartPole unless named: the baseline is left out, with a note
    assert main(["evaluate", "--env", "CartPole-v1", "--model", model, "--baselines", "expert", "--episodes", "2",
                 "-q", "-o", str(cartpole_model / "ev2")]) == 0
    out, err = capsys.readouterr()
    assert "no expert baseline: CartPole-v1 has no built-in expert: give --expert module:function" in err
    assert "| expert" not in out
    assert main(["evaluate", "--env", "CartPole-v1", "--model", model, "--expert", "mlr.experts:cartpole",
                 "--baselines", "none", "-q"]) == 2
    assert "--expert is for the expert baseline" in capsys.readouterr().err
    assert main(["evaluate", "--env", "CartPole-v1", "--model", model, "--expert", "nowhere:cartpole",
                 "--baselines", "expert", "-q", "-o", str(cartpole_model / "ev3")]) == 2
    assert "cannot import module 'nowhere'" in capsys.readouterr().err


def test_command_line_evaluate_warns_once_when_the_seed_is_ignored(tmp_path, capsys, monkeypatch):
    (tmp_path / "walk_experts.py").write_text("def right(observation):\n    return 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    gym.register("mlr_test/WalkFixed-v0", entry_point=Walk, kwargs={"key": None, "ignore_seed": True})
    try:
        mlr.collect(Walk("success"), lambda env: 1, 2, tmp_path / "memory", progress=False)
        memory = mlr.Memory.open(tmp_path / "memory")
        pre = mlr.Preprocess.vector(2, channel="observation")
        X = np.asarray(memory.inputs(pre))
        e = mlr.learn(X, n_components=2, preprocess=pre)
        mlr.Recognizer(e, inputs=X, outputs=memory.outputs("action"), novelty_threshold=float("inf")).save(
            str(tmp_path / "model.idx"))
        e.save(str(tmp_path / "model.mlr"))
        status = main(["evaluate", "--env", "mlr_test/WalkFixed-v0", "--model", str(tmp_path / "model.mlr"),
                       "--expert", "walk_experts:right", "--baselines", "expert,replay",
                       "--memory", str(tmp_path / "memory"), "--episodes", "3", "-q", "-o", str(tmp_path / "ev")])
    finally:
        gym.registry.pop("mlr_test/WalkFixed-v0")
    out, err = capsys.readouterr()
    assert status == 0, err
    # three runs (mlr, expert, replay) saw it; it is said once
    assert err.count("warning: seeds 1000, 1001, ... all started from the same observation") == 1
    assert "mlr_test/WalkFixed-v0 seems to ignore reset(seed=...)" in err
    result = json.loads((tmp_path / "ev" / "result.json").read_text())
    assert "seeds 1000, 1001, ... all started from the same observation" in result["setup"]["warning"]
    assert all(r["summary"]["same_first_observation"] == [1000, 1001] for r in result["results"])
    assert "- warning: seeds 1000, 1001, ... all" in (tmp_path / "ev" / "report.md").read_text()


def test_seeds_that_share_a_start_by_chance_are_counted_not_warned_about():
    class TwoStarts(Walk):
        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.x = float(self.np_random.integers(0, 2))
            return self._obs(), {}

    with warnings.catch_warnings():
        warnings.simplefilter("error", SeedIgnoredWarning)
        result = run_episodes(TwoStarts(), right, range(5), progress=False)
    assert result["summary"]["same_first_observation"] is None and result["warnings"] == []
    assert result["summary"]["repeated_starts"] == 3  # 5 seeds, 2 starts

"""mlr.improve and `mlr improve`: DAgger on CartPole improves a weak model; the
corrections recorded are exactly the expert's labels of the states visited; take-overs,
beta, a stateful expert called at every step in order; re-learning with the model's own
options; the errors; the command line end to end; Meta-World's own scripted policies."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import mlr
from mlr.cli import main
from mlr.corrections import is_correction
from mlr.experts import cartpole
from mlr.improve import improve, learn_options_of


@pytest.fixture
def weak(tmp_path):
    """A CartPole memory of one 5-step demonstration: its model balances for about 60 steps."""
    root = tmp_path / "memory"
    mlr.collect("CartPole-v1", "mlr.experts:cartpole", 1, root, max_steps=5, progress=False)
    return root


def corrections_of(root):
    return [r for r in mlr.Memory.open(root).recordings if is_correction(r.info["source"])]


def test_dagger_on_cartpole_improves_a_weak_model(weak):
    rows = improve("CartPole-v1", "mlr.experts:cartpole", weak, rounds=3, episodes=2, eval_seeds=range(1000, 1010),
                   progress=False)
    assert [r["round"] for r in rows] == [0, 1, 2, 3]
    returns = [r["return_mean"] for r in rows]
    assert returns[0] < 100 and returns[-1] > returns[0] + 150, returns
    assert rows[0]["samples"] == 5 and rows[0]["corrections"] == 0
    for before, after in zip(rows, rows[1:]):  # every visited state of the round is labelled
        assert after["samples"] == before["samples"] + after["corrections"]
        assert after["expert_labels"] == after["samples"] == after["expert_queries"]
    assert all(r["success_rate"] is None for r in rows)  # CartPole reports no success; the return tells


def test_a_correction_recording_holds_the_expert_labels_of_the_visited_states(weak):
    rows = improve("CartPole-v1", cartpole, weak, rounds=1, episodes=2, eval_seeds=None, progress=False)
    recordings = corrections_of(weak)
    assert len(recordings) == 2 and sum(len(r) for r in recordings) == rows[1]["corrections"]
    env = gym.make("CartPole-v1")
    for r, seed in zip(recordings, (2000, 2001)):
        source = json.loads(r.info["source"])
        assert source["kind"] == "correction" and source["mode"] == "dagger" and source["seed"] == seed
        assert source["round"] == 1 and source["expert"] == "mlr.experts:cartpole"
        observations, labels = r.numeric("observation"), r.numeric("action")[:, 0]
        np.testing.assert_array_equal(labels, [cartpole(o) for o in observations])
        first, _ = env.reset(seed=seed)  # the states are the ones the model visited from that seed
        np.testing.assert_array_equal(observations[0], first)
    assert "success_rate" not in rows[1]  # no evaluation asked for


def test_intervention_records_only_take_overs_and_the_expert_drives_them(weak):
    rows = improve("CartPole-v1", "mlr.experts:cartpole", weak, rounds=1, episodes=2, mode="intervention",
                   tolerance=0.0, takeover_steps=4, eval_seeds=range(1000, 1004), progress=False)
    row = rows[1]
    recordings = corrections_of(weak)
    assert row["takeovers"] >= 1 and len(recordings) == row["takeovers"] == row["recordings"]
    assert all(1 <= len(r) <= 4 for r in recordings)
    assert row["corrections"] == sum(len(r) for r in recordings) == row["expert_steps"]
    assert row["expert_queries"] > row["expert_labels"]  # it asked the expert at every step, kept only take-overs
    for r in recordings:
        assert json.loads(r.info["source"])["mode"] == "intervention"
        np.testing.assert_array_equal(r.numeric("action")[:, 0], [cartpole(o) for o in r.numeric("observation")])


class Walk(gym.Env):
    """A dot on a line: the observation is (x, t); success at x >= 3."""

    observation_space = spaces.Box(-100, 100, (2,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-0.5, 0.5)), 0
        return np.array([self.x, self.t], np.float32), {}

    def step(self, action):
        self.x += 1.0 if int(action) == 1 else -1.0
        self.t += 1
        done = self.x >= 3
        return np.array([self.x, self.t], np.float32), float(done), done, self.t >= 8, {"is_success": done}


class Counting:
    """A stateful expert: it notes each state it is shown, and goes right."""

    def __init__(self):
        self.seen = []

    def __call__(self, env, observation):
        self.seen.append(int(observation[1]))
        return 1


def test_a_stateful_expert_sees_every_state_in_order_and_beta_one_lets_it_drive(tmp_path):
    expert = Counting()
    mlr.collect(Walk(), lambda obs: 0, 2, tmp_path / "m", keep="all", progress=False)  # demonstrations of failing
    expert.seen.clear()
    rows = improve(Walk(), expert, tmp_path / "m", rounds=1, episodes=3, beta=1.0, eval_seeds=range(1000, 1003),
                   learn_options={"novelty_threshold": None}, progress=False)
    # every episode: t = 0, 1, 2, ... until it ends, with the expert driving (beta 1) it ends at x >= 3
    runs, run = [], []
    for t in expert.seen:
        if t == 0 and run:
            runs.append(run)
            run = []
        run.append(t)
    runs.append(run)
    assert len(runs) == 3 and all(r == list(range(len(r))) for r in runs)
    assert rows[1]["rollout_success"] == 1.0 and rows[1]["expert_steps"] == rows[1]["corrections"] == len(expert.seen)
    assert rows[0]["success_rate"] == 0.0 < rows[1]["success_rate"]  # the corrections went right


def test_relearning_uses_the_models_own_options(weak):
    model = mlr.Model.learn(weak, n_components=3, rule="msd", novelty_threshold=None)
    options = learn_options_of(model)
    assert options["inputs"] == [("observation", 1.0)] and options["n_components"] == 3
    assert options["rule"] == "msd" and options["novelty_threshold"] is None and "resize" not in options
    again = mlr.Model.learn(weak, **options)
    assert again.preprocess == model.preprocess
    np.testing.assert_array_equal(again.eigenspace.components, model.eigenspace.components)


class Picture(gym.Env):
    """An 16 x 24 RGB image observation, for the learn options of an image model."""

    observation_space = spaces.Box(0, 255, (16, 24, 3), np.uint8)
    action_space = spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.integers(0, 256, (16, 24, 3), dtype=np.uint8), {}

    def step(self, action):
        self.t += 1
        return self.np_random.integers(0, 256, (16, 24, 3), dtype=np.uint8), 0.0, False, self.t >= 6, {}


def test_relearning_an_image_model_keeps_its_views(tmp_path):
    mlr.collect(Picture(), lambda obs: np.zeros(1, np.float32), 3, tmp_path / "m", progress=False)
    model = mlr.Model.learn(tmp_path / "m", resize=(4, 6), n_components=5)
    options = learn_options_of(model)
    assert options["inputs"] == [mlr.View("observation", color="gray", resize=(4, 6), normalize=False)]
    assert mlr.Model.learn(tmp_path / "m", **options).preprocess == model.preprocess
    fused = mlr.Model.learn(tmp_path / "m", inputs="observation:2", resize=(8, 12), gray=False, n_components=5)
    options = learn_options_of(fused)
    assert options["inputs"] == [mlr.View("observation", 2.0, color="none", resize=(8, 12), normalize=False)]
    assert mlr.Model.learn(tmp_path / "m", **options).preprocess == fused.preprocess
    # one image seen two ways, at two sizes
    views = [mlr.View("observation", 1, color="key:200,10,10,60", resize=(4, 6)),
             mlr.View("observation", 0.5, color="red_excess", crop=(8, 0, 8, 24))]
    two = mlr.Model.learn(tmp_path / "m", inputs=views, n_components=5)
    assert [p.color for p in two.preprocess.parts] == ["key:200,10,10,60", "red_excess"]
    options = learn_options_of(two)
    assert options["inputs"][1] == mlr.View("observation", 0.5, color="red_excess", crop=(8, 0, 8, 24), resize=(8, 24),
                                            normalize=False)
    assert mlr.Model.learn(tmp_path / "m", **options).preprocess == two.preprocess


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "teach"}, "mode must be one of ('dagger', 'intervention'), got 'teach'"),
    ({"rounds": 0}, "expected rounds an integer >= 1, got 0"),
    ({"episodes": 1.5}, "expected episodes an integer >= 1, got 1.5"),
    ({"beta": 1.5}, "expected beta in [0, 1], got 1.5"),
    ({"beta": 0.5, "mode": "intervention"}, "beta is DAgger's mixture (mode 'dagger'), got beta=0.5"),
    ({"tolerance": 0.1}, "tolerance is for mode 'intervention', got mode 'dagger'"),
    ({"mode": "intervention", "tolerance": -1.0}, "expected tolerance >= 0 or None, got -1.0"),
    ({"seeds": [1, 2]}, "expected rounds x episodes = 1 x 3 = 3 seeds, got 2"),
    ({"seeds": [1000, 1001, 1002]}, "the evaluation seeds must be held out, but 3 are correction seeds too"),
])
def test_bad_arguments_are_refused_with_what_came(weak, kwargs, message):
    arguments = {"rounds": 1, "episodes": 3, "progress": False, **kwargs}
    with pytest.raises(ValueError) as error:
        improve("CartPole-v1", "mlr.experts:cartpole", weak, **arguments)
    assert message in str(error.value)
    assert not corrections_of(weak)  # refused before any episode


def test_an_expert_and_a_matching_memory_are_needed(weak, tmp_path):
    with pytest.raises(ValueError, match=r"expected an expert for CartPole-v1 .*mlr has mlr.experts:cartpole"):
        improve("CartPole-v1", None, weak, progress=False)
    with pytest.raises(ValueError, match=r"the memory's recordings have channels .* but Pendulum-v1 gives"):
        improve("Pendulum-v1", "mlr.experts:pendulum", weak, progress=False)
    with pytest.raises(ValueError, match="expected the memory of demonstrations at .*nowhere, found no folder"):
        improve("CartPole-v1", cartpole, tmp_path / "nowhere", progress=False)


def test_command_line_improve_end_to_end(tmp_path, capsys):
    memory, model = tmp_path / "m", tmp_path / "model.mlr"
    assert main(["collect", "--env", "CartPole-v1", "--expert", "mlr.experts:cartpole", "--episodes", "1",
                 "--root", str(memory), "-q"]) == 0
    assert main(["learn", str(memory), "-o", str(model), "-q"]) == 0
    capsys.readouterr()
    status = main(["improve", str(model), "--expert", "mlr.experts:cartpole", "--rounds", "2", "--episodes", "1",
                   "--seeds", "50", "--eval-seeds", "1000..1002", "--mode", "intervention", "--tolerance", "0",
                   "-o", str(tmp_path / "out"), "-q"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "improving" in out and "by intervention: 2 rounds of 1 episodes" in out
    assert "round 0: success not reported, return" in out and "round 2:" in out
    assert "| round | success |" in out
    report = json.loads((tmp_path / "out" / "improve.json").read_text())
    assert [r["round"] for r in report["rounds"]] == [0, 1, 2] and report["setup"]["seeds"] == [50, 51]
    assert all((tmp_path / "out" / f"model-round-{k}.mlr").is_file() for k in range(3))
    assert mlr.Model.load(tmp_path / "out" / "model-round-2.mlr").card["samples"] == report["rounds"][2]["samples"]


def test_command_line_improve_says_what_it_needs(tmp_path, capsys):
    assert main(["improve", "--env", "CartPole-v1", "-q"]) == 2
    assert "expected a MODEL file or --memory ROOT" in capsys.readouterr().err
    assert main(["improve", str(tmp_path / "none.mlr"), "-q"]) == 2
    assert "no such model file" in capsys.readouterr().err
    (tmp_path / "m").mkdir()
    mlr.collect("CartPole-v1", "mlr.experts:cartpole", 1, tmp_path / "m", max_steps=5, progress=False)
    assert main(["improve", "--memory", str(tmp_path / "m"), "-q"]) == 2  # the memory says CartPole: no expert
    assert "CartPole-v1 has no built-in expert: give --expert module:function" in capsys.readouterr().err
    assert main(["improve", "--memory", str(tmp_path / "m"), "--expert", "mlr.experts:cartpole", "--seeds", "1,2",
                 "--rounds", "1", "--episodes", "3", "-q", "-o", str(tmp_path / "o")]) == 1
    assert "expected rounds x episodes = 1 x 3 = 3 seeds, got 2" in capsys.readouterr().err


# ---- Meta-World's own scripted policies (the test extra installs metaworld) ----

def _metaworld():
    import metaworld  # in the test extra: a missing one fails here, it is not skipped

    return metaworld


def test_the_metaworld_task_list_is_metaworlds():
    _metaworld()
    from metaworld.policies import ENV_POLICY_MAP

    from mlr.experts import METAWORLD_TASKS

    assert METAWORLD_TASKS == tuple(sorted(ENV_POLICY_MAP))
    assert "mlr/MetaWorld-push-v3" in gym.registry


def test_metaworld_push_is_seeded_and_its_scripted_policy_succeeds(tmp_path):
    _metaworld()
    env = gym.make("mlr/MetaWorld-push-v3")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    summaries = mlr.collect(env, "mlr.experts:metaworld", 2, tmp_path / "m", seeds=[3, 4], progress=False)
    assert [s["success"] for s in summaries] == [True, True] and all(s["end"] == "terminated" for s in summaries)
    assert all(s["steps"] < 500 for s in summaries)  # the episode ends at the first success
    r = mlr.Memory.open(tmp_path / "m").recordings[0]
    assert r.schema.channel("observation").shape == (39,) and r.schema.channel("action").shape == (4,)
    rows = improve(env, "mlr.experts:metaworld", tmp_path / "m", rounds=1, episodes=1, eval_seeds=[1000],
                   max_steps=60, progress=False)
    assert rows[1]["corrections"] == 60 and rows[1]["samples"] == rows[0]["samples"] + 60


def test_the_metaworld_expert_names_what_it_expected():
    _metaworld()
    from mlr.experts import metaworld, metaworld_env

    with pytest.raises(ValueError, match="expected a Meta-World 3.x environment, got CartPoleEnv"):
        metaworld(gym.make("CartPole-v1"), np.zeros(4))
    with pytest.raises(ValueError, match="expected a Meta-World task such as push-v3, got 'push'"):
        metaworld_env("push")

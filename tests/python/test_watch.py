"""The watch (Model.learn(watch=...)): its references against a brute-force oracle of
the memory's matches in other recordings, the policy's stop where a watched channel
reads far from the recognised memory, the model file, re-learning, the command line,
and bad channel names."""

import numpy as np
import pytest

import mlr
from mlr.improve import learn_options_of
from mlr.watch import build_watch, other_recording_matches

H, W = 8, 10


@pytest.fixture(scope="module")
def memory(tmp_path_factory):
    """Three recordings of a camera that follows a place x, the IR distances there and a
    command; the IR is a function of the place, so the memory agrees with itself."""
    root = tmp_path_factory.mktemp("watch") / "memory"
    rng = np.random.default_rng(1)
    schema = mlr.Schema([mlr.Channel.image("camera", H, W, 3), mlr.Channel.numeric("ir", [3]),
                         mlr.Channel.numeric("action", [1])])
    for label in ("a", "b", "c"):
        with mlr.Recording.create(root, schema, label=label) as rec:
            for i in range(40):
                x = i / 40 + rng.uniform(0, 0.01)
                picture = np.zeros((H, W, 3), np.uint8)
                picture[:, : 1 + int(x * (W - 1))] = 200
                picture += rng.integers(0, 20, picture.shape, dtype=np.uint8)
                rec.append(camera=picture, ir=[5 - 4 * x, 2 + x, 1.0 + rng.normal(0, 0.02)], action=[x])
    return root


def test_the_references_are_the_99th_percentile_of_other_recordings_matches(memory):
    model = mlr.Model.learn(memory, n_components=4)
    mem = mlr.Memory.open(memory)
    P = np.asarray(model.recognizer.projections)
    ids = np.array([p.recording for p in mem.provenance])
    queries = np.arange(len(P))
    matches = other_recording_matches(P, mem.provenance, queries)
    d = ((P[:, None, :].astype(np.float64) - P[None, :, :]) ** 2).sum(-1)  # the brute-force oracle
    d[ids[:, None] == ids[None, :]] = np.inf
    np.testing.assert_array_equal(matches, d.argmin(1))
    ir = mem.outputs("ir").astype(np.float64)
    watch = build_watch(ir, [("ir", 3)], P, mem.provenance, threshold=4.0)
    np.testing.assert_allclose(watch.reference, np.percentile(np.abs(ir - ir[d.argmin(1)]), 99, axis=0), rtol=1e-5)
    assert watch.threshold == 4.0 and watch.channels == [("ir", 3)] and len(watch) == len(P)
    # one recording: matches keep more than 50 samples away in it
    one = [mlr.Provenance("a", i, 0.1 * i) for i in range(len(P))]
    far = other_recording_matches(P, one, queries)
    assert np.all(np.abs(far - queries) > 50)


def test_the_policy_stops_where_a_watched_channel_reads_far_from_the_match(memory, tmp_path):
    model = mlr.Model.learn(memory, n_components=4, watch="ir", watch_threshold=6.0)
    assert model.card["watch"] == {"channels": ["ir"], "threshold": 6.0, "steps": 2, "clearance": None}
    mem = mlr.Memory.open(memory)
    stored = mem.recordings[1]
    observation = {"camera": stored.image("camera", 20), "ir": stored.numeric("ir")[20].astype(np.float32)}
    policy = model.policy()
    action = policy(observation)
    assert not policy.gated and policy.discrepancy[0] < 6.0
    match = int(policy.last.consensus)
    expected = np.abs(observation["ir"] - model.watch.values[match]) / model.watch.reference
    assert policy.discrepancy[0] == pytest.approx(expected.max(), rel=1e-5)
    assert policy.discrepancy[1] == f"ir[{int(expected.argmax())}]"
    assert policy.discrepancy[2] == observation["ir"][int(expected.argmax())]
    np.testing.assert_allclose(action, model.recognizer.outputs[match])
    # something nearer in front than the memory ever has there (7 references): the same picture, a stop
    near = dict(observation, ir=observation["ir"] - np.array([7 * model.watch.reference[0], 0, 0], np.float32))
    # one reading off is a glitch; two in a row, a stop (watch_steps=2); a new episode counts again
    policy(near)
    assert not policy.gated and policy.discrepancy[0] > 6.0
    assert np.all(policy(near) == 0) and policy.gated and policy.discrepancy[1] == "ir[0]"
    assert policy.stats["watch_alarms"] == 1 and policy.stats["gated"] == 1
    policy.reset()
    policy(near)
    assert not policy.gated
    policy(observation)
    policy(near)
    assert not policy.gated  # the count starts again after a reading in agreement
    at_once = model.policy(watch_steps=1)
    at_once(near)
    assert at_once.gated
    with pytest.raises(ValueError, match="watch_steps >= 1"):
        model.policy(watch_steps=0)
    off = model.policy(watch_threshold=float("inf"))
    off(near)
    assert not off.gated
    with pytest.raises(ValueError, match="watch_threshold > 0"):
        model.policy(watch_threshold=0)
    # a clearance: in alarm, the policy stops only once the value furthest off reads below it
    reading = float(near["ir"][0])
    for clearance, stops in ((reading - 0.01, False), (reading + 0.01, True)):
        cleared = model.policy(watch_clearance=clearance)
        cleared(near)
        cleared(near)
        assert cleared.gated == stops and cleared.stats["watch_alarms"] == int(stops)
    with pytest.raises(ValueError, match="expected a watch_clearance"):
        model.policy(watch_clearance=float("nan"))
    with pytest.raises(ValueError, match="no channel 'ir' to watch"):
        policy({"camera": observation["camera"]})
    # saved, loaded and learned again with its watch
    model.save(tmp_path / "w.mlr")
    back = mlr.Model.load(tmp_path / "w.mlr")
    np.testing.assert_array_equal(back.watch.values, model.watch.values)
    np.testing.assert_array_equal(back.watch.reference, model.watch.reference)
    options = learn_options_of(back)
    assert options["watch"] == ["ir"] and options["watch_threshold"] == 6.0 and options["watch_steps"] == 2
    assert options["watch_clearance"] == float("inf")
    assert mlr.Model.learn(memory, **options).watch.threshold == 6.0
    assert mlr.Model.learn(memory, n_components=4).watch is None


def test_bad_watches_say_what_was_expected(memory, mlr_cli, tmp_path):
    with pytest.raises(ValueError, match="watch 'camera' is an image"):
        mlr.Model.learn(memory, n_components=3, watch="camera")
    with pytest.raises(ValueError, match="watch 'action' is an output"):
        mlr.Model.learn(memory, n_components=3, watch="action")
    with pytest.raises(ValueError, match="watch .*sonar"):
        mlr.Model.learn(memory, n_components=3, watch="sonar")
    with pytest.raises(ValueError, match="names 'ir' twice"):
        mlr.Model.learn(memory, n_components=3, watch="ir,ir")
    with pytest.raises(ValueError, match="names no channel"):
        mlr.Model.learn(memory, n_components=3, watch=",")
    mlr_cli("learn", memory, "--watch", "ir", "--watch-threshold", "8", "--watch-steps", "3", "--watch-clearance", "1.5",
            "-n", "3", "-o", tmp_path / "cli.mlr", "-q")
    model = mlr.Model.load(tmp_path / "cli.mlr")
    assert model.watch.threshold == 8.0 and model.watch.steps == 3 and model.watch.clearance == 1.5
    assert model.card["watch"]["clearance"] == 1.5
    assert learn_options_of(model)["watch_clearance"] == 1.5


def test_the_policy_keeps_bounded_statistics(memory, monkeypatch):
    import mlr.policy

    monkeypatch.setattr(mlr.policy, "LATENCY_WINDOW", 5)
    model = mlr.Model.learn(memory, n_components=4)
    policy = model.policy()
    stored = mlr.Memory.open(memory).recordings[0]
    observation = {"camera": stored.image("camera", 3), "ir": stored.numeric("ir")[3].astype(np.float32)}
    for _ in range(12):
        policy(observation)
    assert policy.stats["steps"] == 12 and len(policy.stats["latencies"]) == 5  # the last 5 calls only

"""mlr.Model: one file with the eigenspace, the memory index and the card; learning from
any memory (an image, numeric channels only, or a weighted mix, standardised by the
recorded data); the three-file layout before it still loads."""

import numpy as np
import pytest

import mlr

H, W = 12, 16


@pytest.fixture(scope="module")
def memory(tmp_path_factory):
    """Two recordings of a camera, an IR vector and a pose in metres and radians."""
    root = tmp_path_factory.mktemp("model") / "memory"
    rng = np.random.default_rng(0)
    schema = mlr.Schema([mlr.Channel.image("camera", H, W, 3), mlr.Channel.numeric("ir", [4]),
                         mlr.Channel.numeric("pose", [3]), mlr.Channel.numeric("action", [2])])
    for label in ("a", "b"):
        with mlr.Recording.create(root, schema, label=label) as rec:
            for i in range(30):
                rec.append(camera=rng.integers(0, 255, (H, W, 3), dtype=np.uint8), ir=rng.uniform(0, 5, 4),
                           pose=[rng.uniform(0, 20), 1000 + rng.uniform(0, 0.01), rng.uniform(-3, 3)],
                           action=[i, -i])
    return root


def test_one_file_round_trip_and_recognition(memory, tmp_path):
    model = mlr.Model.learn(memory, n_components=5)
    assert model.inputs == ["camera"] and model.preprocess.kind == "image"
    card = model.card
    assert card["samples"] == 60 and card["recordings"] == 2 and card["outputs"] == ["action"]
    assert card["learned"]["n_components"] == 5
    assert card["learned"]["report"]["method"] in ("exact", "randomized")
    assert card["learned"]["report"]["certified"]
    path = model.save(tmp_path / "m.mlr")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.mlr"]  # one file
    back = mlr.Model.load(path)
    assert back.card == card and len(back) == 60
    observation = {"camera": mlr.Memory.open(memory).recordings[1].image("camera", 7)}
    r = back.recognize(observation)
    assert r.provenance.recording == "b" and r.provenance.index == 7
    np.testing.assert_array_equal(r.output, [7, -7])
    np.testing.assert_array_equal(back.policy()(observation), [7, -7])


def test_the_three_file_layout_loads_and_converts(memory, tmp_path, mlr_cli):
    model = mlr.Model.learn(memory, n_components=4)
    old = tmp_path / "model.mlr"
    model.eigenspace.save(str(old))
    with pytest.raises(mlr.FormatError, match="model.idx"):
        mlr.Model.load(old)
    model.recognizer.save(str(tmp_path / "model.idx"))
    (tmp_path / "model.json").write_text('{"task": "route", "memory": "somewhere"}')
    legacy = mlr.Model.load(old)
    assert legacy.card == {"task": "route", "memory": "somewhere"} and len(legacy) == 60
    out = mlr_cli("convert", old, tmp_path / "one.mlr").stdout
    assert "one file" in out
    one = mlr.Model.load(tmp_path / "one.mlr")
    np.testing.assert_array_equal(one.recognizer.projections, model.recognizer.projections)
    assert one.card["task"] == "route"
    # the policy and mlr-recognize read the old layout too
    x = {"camera": np.zeros((H, W, 3), np.uint8)}
    np.testing.assert_array_equal(mlr.MLRPolicy(old)(x), mlr.MLRPolicy(tmp_path / "one.mlr")(x))


def test_numeric_channels_are_standardised_column_by_column(memory):
    model = mlr.Model.learn(memory, "ir,pose", n_components=3)
    assert model.preprocess.kind == "fused" and model.inputs == ["ir", "pose"]
    m = mlr.Memory.open(memory)
    X = np.asarray(m.inputs(model.preprocess), np.float64)
    # every varying column has unit variance within its channel's share: each channel's
    # total variance is 1 whatever its units (pose's y varies by centimetres only)
    ir, pose = X[:, :4], X[:, 4:]
    np.testing.assert_allclose(ir.var(axis=0, ddof=1).sum(), 1, rtol=1e-5)
    np.testing.assert_allclose(pose.var(axis=0, ddof=1).sum(), 1, rtol=1e-5)
    np.testing.assert_allclose(pose.var(axis=0, ddof=1), [1 / 3] * 3, rtol=1e-4)
    np.testing.assert_allclose(X.mean(axis=0), 0, atol=1e-5)
    # weights scale the channel's share of the variance
    weighted = mlr.Model.learn(memory, {"ir": 1.0, "pose": 0.5}, n_components=3)
    Xw = np.asarray(m.inputs(weighted.preprocess), np.float64)
    np.testing.assert_allclose(Xw[:, 4:].var(axis=0, ddof=1).sum(), 0.25, rtol=1e-5)


def test_default_inputs_without_images_are_the_numeric_channels(tmp_path):
    schema = mlr.Schema([mlr.Channel.numeric("state", [3]), mlr.Channel.numeric("action", [1])])
    with mlr.Recording.create(tmp_path / "m", schema, label="r") as rec:
        for i in range(20):
            rec.append(state=[i, 100 * (i % 3), 0.01 * i * i], action=[i % 2])
    model = mlr.Model.learn(tmp_path / "m", max_components=2)
    assert model.inputs == ["state"] and model.eigenspace.n_components <= 2
    np.testing.assert_array_equal(model.recognize(np.array([4.0, 100.0, 0.16])).output, [0])
    assert model.recognize(np.array([4.0, 100.0, 0.16])).provenance.index == 4
    # by default numeric inputs alone keep every component: nothing lies off the
    # eigenspace but rounding, so the novelty gate has no reference and stays off
    whole = mlr.Model.learn(tmp_path / "m")
    assert whole.eigenspace.n_components == 3
    assert whole.recognizer.novelty_reference is None
    assert whole.recognize(np.array([1e3, -1e3, 5.0])).reason == mlr.Reason.MATCH


def test_a_mix_of_image_and_numbers_and_the_cli(memory, tmp_path, mlr_cli):
    out = mlr_cli("learn", memory, "--inputs", "camera,ir:0.5,pose:0.25", "-r", "0.9", "-m", "6", "-o",
                  tmp_path / "f.mlr", "-q").stdout
    assert "wrote" in out
    model = mlr.Model.load(tmp_path / "f.mlr")
    assert [(p.channel, p.kind, p.weight) for p in model.preprocess.parts] == [
        ("camera", "image", 1.0), ("ir", "vector", 0.5), ("pose", "vector", 0.25)]
    assert model.eigenspace.n_components <= 6
    info = mlr_cli("info", tmp_path / "f.mlr").stdout
    assert "60 samples -> action" in info


def test_bad_inputs_say_what_was_expected(memory):
    with pytest.raises(ValueError, match="unknown channel 'nope'"):
        mlr.Model.learn(memory, "camera,nope")
    with pytest.raises(ValueError, match="the output"):
        mlr.Model.learn(memory, "camera,action")
    with pytest.raises(ValueError, match="CHANNEL\\[:WEIGHT\\]"):
        mlr.Model.learn(memory, "camera:-1")
    with pytest.raises(ValueError, match="no output channel 'steer'"):
        mlr.Model.learn(memory, outputs="steer")
    with pytest.raises(ValueError, match="max_components"):
        mlr.learn(np.eye(5, dtype=np.float32), n_components=2, max_components=3)


def test_retained_variance_and_max_components_whichever_first():
    rng = np.random.default_rng(1)
    X = (rng.standard_normal((200, 30)) * np.linspace(10, 0.1, 30)).astype(np.float32)
    full = mlr.learn(X, retained_variance=0.99)
    capped = mlr.learn(X, retained_variance=0.99, max_components=5)
    assert full.n_components > 5 and capped.n_components == 5
    np.testing.assert_allclose(capped.singular_values, full.singular_values[:5], rtol=1e-6)
    loose = mlr.learn(X, retained_variance=0.3, max_components=20)
    assert loose.n_components == mlr.learn(X, retained_variance=0.3).n_components < 20


def test_a_crop_reads_only_its_rectangle(memory, tmp_path, mlr_cli):
    rectangle = (4, 2, 6, 10)
    model = mlr.Model.learn(memory, crop=rectangle, resize=(3, 5), n_components=4)
    part = model.preprocess.parts[0]
    assert part.crop == rectangle and tuple(model.preprocess.output_shape[:2]) == (3, 5)
    first = mlr.Memory.open(memory).recordings[0]
    frame = first.image("camera", 0)
    by_hand = mlr.Preprocess.image(6, 10, 3, True, 3, 5).apply(np.ascontiguousarray(frame[4:10, 2:12]))
    observation = {"camera": frame, "ir": np.zeros(4), "pose": np.zeros(3)}
    assert np.array_equal(model.features(observation), by_hand.reshape(-1))
    changed = frame.copy()
    changed[0:4] = 255 - changed[0:4]  # outside the rectangle: nothing changes
    assert np.array_equal(model.features(dict(observation, camera=changed)), by_hand.reshape(-1))
    model.save(tmp_path / "c.mlr")
    assert mlr.Model.load(tmp_path / "c.mlr").preprocess.parts[0].crop == rectangle
    model.eigenspace.to_opencv(str(tmp_path / "c.xml"))  # the cv::PCA interchange keeps it too
    assert mlr.Eigenspace.from_opencv(str(tmp_path / "c.xml")).preprocess.parts[0].crop == rectangle
    fused = mlr.Model.learn(memory, "camera,ir:0.5", crop={"camera": rectangle}, n_components=3)
    assert fused.preprocess.parts[0].crop == rectangle and fused.preprocess.parts[1].crop is None
    with pytest.raises(ValueError, match="inside the 12 x 16 image"):
        mlr.Model.learn(memory, crop=(10, 0, 6, 4))
    with pytest.raises(ValueError, match="not an image input"):
        mlr.Model.learn(memory, "camera,ir", crop={"ir": rectangle})
    with pytest.raises(ValueError, match="crop="):
        mlr.Model.learn(memory, crop="top")
    mlr_cli("learn", memory, "--crop", "4,2,6,10", "-n", "3", "-o", tmp_path / "cli.mlr", "-q")
    assert mlr.Model.load(tmp_path / "cli.mlr").preprocess.parts[0].crop == rectangle


def test_views_see_one_image_several_ways(memory, tmp_path):
    views = [mlr.View("camera", 1.0, color="key:200,100,50,60", resize=(3, 4)),
             mlr.View("camera", 2.0, color="red_excess", crop=(4, 2, 6, 10)),
             ("ir", 0.5)]
    model = mlr.Model.learn(memory, inputs=views, n_components=5)
    parts = model.preprocess.parts
    assert [p.color for p in parts[:2]] == ["key:200,100,50,60", "red_excess"] and parts[2].color is None
    assert [p.output_shape for p in parts] == [(3, 4, 1), (6, 10, 1), (4,)]
    assert [p.weight for p in parts] == [1.0, 2.0, 0.5]
    assert [c.get("color") for c in model.card["inputs"]] == ["key:200,100,50,60", "red_excess", None]
    # the features against numpy: the red excess of the crop, scaled as learned
    frame = mlr.Memory.open(memory).recordings[0].image("camera", 0)
    excess = np.maximum(frame[4:10, 2:12, 0].astype(int) - frame[4:10, 2:12, 2], 0)
    features = model.features({"camera": frame, "ir": np.zeros(4), "pose": np.zeros(3)})
    np.testing.assert_allclose(features[12:72], excess.reshape(-1) * parts[1].scale * 2.0, rtol=1e-5)
    model.save(tmp_path / "v.mlr")
    assert mlr.Model.load(tmp_path / "v.mlr").preprocess == model.preprocess
    with pytest.raises(ValueError, match="named twice"):
        mlr.Model.learn(memory, inputs=["camera", "camera"])
    with pytest.raises(ValueError, match="named twice"):
        mlr.Model.learn(memory, inputs=[mlr.View("camera", 1, color="gray"), mlr.View("camera", 1, color="gray")])
    with pytest.raises(ValueError, match="'ir' is numeric"):
        mlr.Model.learn(memory, inputs=[mlr.View("ir", 1, crop=(0, 0, 1, 1))])


@pytest.mark.parametrize("kwargs, message", [
    ({"channel": ""}, "expected a channel name"),
    ({"channel": "c", "weight": -1}, "expected a weight >= 0"),
    ({"channel": "c", "weight": "heavy"}, "expected a number as its weight"),
    ({"channel": "c", "color": "grey"}, "expected a colour conversion none, gray, red_excess or key"),
    ({"channel": "c", "color": "key:1,2,3"}, "expected a colour conversion"),
    ({"channel": "c", "color": "key:300,2,3,4"}, "in \\[0, 255\\]"),
    ({"channel": "c", "crop": (1, 2, 3)}, "expected crop \\(top, left, height, width\\)"),
    ({"channel": "c", "resize": (0, 4)}, "expected resize \\(height, width\\) of at least 1"),
    ({"channel": "c", "normalize": "yes"}, "expected normalize True or False"),
])
def test_bad_views_say_what_was_expected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mlr.View(**kwargs)


def test_normalised_images_ignore_a_gain_per_channel(memory, tmp_path, mlr_cli):
    model = mlr.Model.learn(memory, inputs=[mlr.View("camera", color="none", resize=(6, 8))], normalize=True,
                            n_components=4)
    part = model.preprocess.parts[0]
    assert model.preprocess.kind == "fused" and part.normalize and part.weight == 1.0
    assert model.card["inputs"][0]["normalize"] is True
    frame = mlr.Memory.open(memory).recordings[0].image("camera", 1)
    observation = {"camera": frame, "ir": np.zeros(4), "pose": np.zeros(3)}
    x = model.features(observation)
    # the oracle: numpy standardising each channel of the resized image, then the learned scale
    small = mlr.Preprocess.image(12, 16, 3, color="none", height=6, width=8).apply(frame).reshape(48, 3)
    expected = ((small - small.mean(0)) / small.std(0)).reshape(-1) * part.scale
    np.testing.assert_allclose(x, expected, rtol=1e-4, atol=1e-6)
    warm = np.round(frame * np.array([1.0, 0.85, 0.6])).astype(np.uint8)
    moved = np.abs(model.features(dict(observation, camera=warm)) - x).max()
    plain = mlr.Model.learn(memory, inputs=[mlr.View("camera", color="none", resize=(6, 8))], n_components=4)
    assert moved < 0.05 * np.abs(x).max()
    assert not np.allclose(plain.features(dict(observation, camera=warm)), plain.features(observation))
    # a view says so for itself; the others follow Model.learn's option
    mixed = mlr.Model.learn(memory, inputs=[mlr.View("camera", 1, color="gray", normalize=False), ("ir", 0.5)],
                            normalize=True, n_components=3)
    assert not mixed.preprocess.parts[0].normalize
    # saved, re-learned as it was, and from the command line
    model.save(tmp_path / "n.mlr")
    assert mlr.Model.load(tmp_path / "n.mlr").preprocess == model.preprocess
    from mlr.improve import learn_options_of
    assert learn_options_of(model)["inputs"][0].normalize is True
    mlr_cli("learn", memory, "--normalize", "-n", "3", "-o", tmp_path / "cli.mlr", "-q")
    assert mlr.Model.load(tmp_path / "cli.mlr").preprocess.parts[0].normalize


def test_the_policy_fits_the_neighbours_commands_locally(memory):
    model = mlr.Model.learn(memory, "ir,pose", n_components=5)
    observation = {"ir": np.full(4, 2.5, np.float32), "pose": np.array([10, 1000, 0], np.float32)}
    policy = model.policy(k=12, weights="local_linear", ridge=0.05)
    x = model.features(observation)
    expected = model.recognizer.predict(x, 12, "msd", "local_linear", 0.05)
    np.testing.assert_allclose(policy(observation), expected, rtol=1e-6)
    assert not np.allclose(expected, model.recognizer.predict(x, 12))  # not the plain mean
    with pytest.raises(ValueError, match="expected a ridge > 0"):
        model.policy(k=12, weights="local_linear", ridge=0)
    with pytest.raises(ValueError, match="'uniform', 'softmax' or 'local_linear'"):
        model.policy(k=12, weights="lwr")


def test_a_policys_own_rule_gate_and_safe_action_are_used_and_the_models_kept(memory):
    model = mlr.Model.learn(memory, "ir,pose", n_components=3)
    observation = {"ir": np.full(4, 2.5, np.float32), "pose": np.array([10, 1000, 0], np.float32)}
    for rule in ("msd", "smsd", "mncs", "smcs", "agree"):
        policy = model.policy(rule=rule)
        assert policy.recognizer.rule == (rule if rule != "agree" else "agree:msd,mncs")
        policy(observation)
        expected = model.recognizer.recognize(model.features(observation))  # the model's own: vote
        if rule != "agree":
            assert int(policy.last.consensus) == getattr(expected, rule)[0]
    assert model.recognizer.rule == "vote"
    # a gate so tight that everything is novel gives the safe action the policy was given
    far = {"ir": np.full(4, 40.0, np.float32), "pose": np.array([500, 1000, 3], np.float32)}
    tight = model.policy(novelty_threshold=1e-6, safe_action=[7.0, -7.0])
    assert tight.recognizer.novelty_threshold == pytest.approx(1e-6)
    np.testing.assert_array_equal(tight(far), [7.0, -7.0])
    assert tight.gated and model.recognizer.novelty_threshold == 3.0
    memory_ = mlr.Memory.open(memory)
    stored = {"ir": memory_.outputs("ir")[5].astype(np.float32), "pose": memory_.outputs("pose")[5].astype(np.float32)}
    safe = model.policy(safe_action=[7.0, -7.0])
    np.testing.assert_array_equal(safe(stored), memory_.outputs("action")[5])  # a match: its own command
    assert not safe.gated
    off = model.policy(novelty_threshold=float("inf"))
    off(far)
    assert not off.gated

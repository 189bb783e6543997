"""Incremental learning (mlr.update, Model.add) against relearning from all the samples:
the same eigenspace where nothing was discarded, within the certified bound where the
eigenspace keeps a part; the memory index extended and still recognising every sample."""

import numpy as np
import pytest

import mlr


def low_rank(rng, t, d, rank, noise=0.0, shift=0.0):
    patterns = rng.normal(0, 1, (rank, d))
    z = rng.normal(0, 1, (t, rank)) * (40.0 * 0.7 ** np.arange(rank))
    return (128 + shift + z @ patterns + rng.normal(0, noise, (t, d))).astype(np.float32)


@pytest.mark.parametrize("t0, d", [(60, 400), (300, 50)])  # both sides of the Gram
def test_nothing_discarded_gives_the_relearned_eigenspace(t0, d):
    rng = np.random.default_rng(0)
    X = low_rank(rng, t0 + 40, d, rank=6)
    X[t0:] += 3.0  # the new samples' mean differs
    first = mlr.learn(X[:t0], n_components=6, method="exact")  # all of the first samples' variance
    # the new mean adds a seventh direction: both keep it
    updated, report = mlr.update(first, X[t0:], 7, return_report=True)
    again = mlr.learn(X, n_components=7, method="exact")
    assert updated.n_samples == t0 + 40 and report["added"] == 40
    np.testing.assert_allclose(updated.eigenvalues, again.eigenvalues, rtol=1e-5)
    np.testing.assert_allclose(updated.total_variance, again.total_variance, rtol=1e-6)
    np.testing.assert_allclose(updated.mean, again.mean, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(updated.components, again.components, atol=2e-4)  # the same signs
    assert report["bound"] <= 1e-4  # the rank is 7: nothing but the float32 samples' rounding left out


def test_the_bound_holds_when_the_eigenspace_keeps_a_part():
    rng = np.random.default_rng(1)
    X = low_rank(rng, 500, 120, rank=20, noise=3.0)
    space = mlr.learn(X[:200], n_components=8, method="exact")
    bounds = []
    for first in range(200, 500, 100):  # three updates in a row
        space, report = mlr.update(space, X[first:first + 100], return_report=True)
        bounds.append(report["bound"])
        again = mlr.learn(X[:first + 100], n_components=8, method="exact")
        # below relearning's eigenvalues, by at most the discarded variance
        gap = again.eigenvalues - space.eigenvalues
        assert np.all(gap >= -1e-5 * again.eigenvalues)
        assert np.all(gap <= report["discarded_variance"] * (1 + 1e-6))
        assert report["bound"] * space.eigenvalues[-1] == pytest.approx(report["discarded_variance"])
        np.testing.assert_allclose(space.eigenvalues[:4], again.eigenvalues[:4], rtol=0.05)
    assert all(b > 0 for b in bounds)


def test_bad_updates_say_what_was_expected():
    rng = np.random.default_rng(2)
    space = mlr.learn(low_rank(rng, 50, 30, rank=4).astype(np.uint8), n_components=3)
    with pytest.raises(ValueError, match=r"expected new samples \(m, 30\) with m >= 1, got shape \(4, 29\)"):
        mlr.update(space, np.zeros((4, 29), np.uint8))
    with pytest.raises(ValueError, match="expected uint8 or float32 samples, got float64"):
        mlr.update(space, np.zeros((4, 30)))
    with pytest.raises(ValueError, match="not finite"):
        mlr.update(space, np.full((4, 30), np.nan, np.float32))
    with pytest.raises(TypeError, match="expected an mlr.Eigenspace, got str"):
        mlr.update("space", np.zeros((4, 30), np.uint8))


def write(root, label, rng, patterns, n, offset, brighter=0):
    schema = mlr.Schema([mlr.Channel.image("camera", 16, 20, 1), mlr.Channel.numeric("action", [1])])
    with mlr.Recording.create(root, schema, label=label, durability="close") as rec:
        for i in range(n):
            z = rng.normal(0, 1, len(patterns)) * 30.0 * 0.6 ** np.arange(len(patterns))
            image = np.clip(120 + brighter + np.tensordot(z, patterns, 1) + rng.normal(0, 1, (16, 20)), 0, 255)
            rec.append(camera=image.astype(np.uint8)[..., None], action=[offset + i])


def test_a_model_adds_a_recording_and_still_recognises_every_sample(tmp_path):
    rng = np.random.default_rng(3)
    patterns = rng.normal(0, 1, (6, 16, 20))
    write(tmp_path / "first", "a", rng, patterns, 120, 0)
    write(tmp_path / "later", "b", rng, patterns, 80, 1000, brighter=10)
    model = mlr.Model.learn(tmp_path / "first", resize=(16, 20), n_components=6, method="exact")
    grown = model.add([tmp_path / "later" / "b"])
    assert len(grown) == 200 and grown.card["samples"] == 200 and grown.card["recordings"] == 2
    update = grown.card["learned"]["updates"][0]
    assert update["recordings"] == ["b"] and update["samples"] == 80 and update["bound"] is not None
    # against relearning from both recordings
    both = mlr.Memory.of([tmp_path / "first" / "a", tmp_path / "later" / "b"])
    again = mlr.Model.learn(both, resize=(16, 20), n_components=6, method="exact")
    gap = again.eigenspace.eigenvalues - grown.eigenspace.eigenvalues
    assert np.all(gap <= update["discarded_variance"] * (1 + 1e-6) + 1e-4 * again.eigenspace.eigenvalues)
    # every stored sample, old and new, recognised as itself
    for memory in (mlr.Memory.open(tmp_path / "first"), mlr.Memory.open(tmp_path / "later")):
        recording = memory.recordings[0]
        for i in (0, 17, len(recording) - 1):
            r = grown.recognize({"camera": recording.image("camera", i)})
            assert (r.provenance.recording, r.provenance.index) == (recording.label, i)
    assert grown.recognizer.novelty_reference == pytest.approx(again.recognizer.novelty_reference, rel=0.2)
    back = mlr.Model.load(grown.save(tmp_path / "grown.mlr"))
    assert back.card == grown.card
    with pytest.raises(ValueError, match="no samples to add"):
        model.add([tmp_path / "nothing"])

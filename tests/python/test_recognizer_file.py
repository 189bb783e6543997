"""The memory index file: exact round trip with provenance and options, a clear error
for the wrong eigenspace, and FormatError for every truncation and byte flip."""

import numpy as np
import pytest

import mlr
from conftest import structured


@pytest.fixture
def index(rng):
    X = structured(rng, 40, 60, rank=6)
    e = mlr.learn(X, n_components=4)
    r = mlr.Recognizer(e, inputs=X, outputs=rng.random((40, 2)),
                       provenance=[(f"rec{i % 3}", i, 0.5 * i) for i in range(40)],
                       rule="agree:msd,smsd", novelty_threshold=2.5, safe_output=[0.0, -1.0])
    return e, r, X


def test_round_trip(tmp_path, index):
    e, r, X = index
    path = tmp_path / "memory.idx"
    r.save(path)
    s = mlr.Recognizer.load(path, e)
    np.testing.assert_array_equal(s.projections, r.projections)
    np.testing.assert_array_equal(s.outputs, r.outputs)
    np.testing.assert_array_equal(s.residuals, r.residuals)
    assert s.provenance == r.provenance
    assert s.rule == "agree:msd,smsd" and s.novelty_threshold == 2.5
    assert s.novelty_reference == r.novelty_reference
    a, b = r.recognize(X[7]), s.recognize(X[7])
    assert (a.consensus, a.reason, a.provenance) == (b.consensus, b.reason, b.provenance)


def test_disabled_gate_and_no_provenance_round_trip(tmp_path, index):
    e, _, X = index
    r = mlr.Recognizer(e, projections=e.project(X), outputs=np.ones(40), novelty_threshold=None)
    r.save(tmp_path / "m.idx")
    s = mlr.Recognizer.load(tmp_path / "m.idx", e)
    assert s.novelty_threshold is None and s.residuals is None and s.provenance == []


def test_another_eigenspace_is_refused(tmp_path, index, rng):
    _, r, X = index
    r.save(tmp_path / "m.idx")
    other = mlr.learn(structured(rng, 40, 60, rank=6), n_components=4)
    with pytest.raises(ValueError, match="built with another eigenspace"):
        mlr.Recognizer.load(tmp_path / "m.idx", other)


def test_every_truncation_and_flip_is_a_format_error(tmp_path, index, rng):
    e, r, _ = index
    path = tmp_path / "m.idx"
    r.save(path)
    data = path.read_bytes()
    bad = tmp_path / "bad.idx"
    for length in range(len(data)):
        bad.write_bytes(data[:length])
        with pytest.raises(mlr.FormatError, match="bad.idx"):
            mlr.Recognizer.load(bad, e)
    for _ in range(1000):
        flipped = bytearray(data)
        flipped[int(rng.integers(len(data)))] ^= int(rng.integers(1, 256))
        bad.write_bytes(bytes(flipped))
        with pytest.raises(mlr.FormatError):
            mlr.Recognizer.load(bad, e)


def test_a_model_file_is_not_an_index(tmp_path, index):
    e, _, _ = index
    e.save(tmp_path / "model.mlr")
    with pytest.raises(mlr.FormatError, match="holds 'EIGSPACE', expected 'RECOGIDX'"):
        mlr.Recognizer.load(tmp_path / "model.mlr", e)

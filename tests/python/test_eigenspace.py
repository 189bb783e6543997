"""Eigenspace projection, reconstruction and distance from the eigenspace against
numpy, for uint8 and float32, one sample and batches; views and pickling."""

import pickle

import numpy as np
import pytest

import mlr
from conftest import structured


@pytest.fixture
def model(rng):
    X = structured(rng, 60, 900)
    return mlr.learn(X, n_components=7), X


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_project_matches_numpy(model, rng, isa, dtype):
    e, X = model
    Q = X[:9].astype(dtype)
    expected = (Q.astype(np.float64) - e.mean) @ e.components.T.astype(np.float64)
    got = e.project(Q)
    assert got.dtype == np.float32 and got.shape == (9, 7)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(e.project(Q[4]), expected[4], rtol=1e-5, atol=1e-3)


def test_reconstruct_matches_numpy(model):
    e, X = model
    W = e.project(X[:5])
    expected = W.astype(np.float64) @ e.components + e.mean
    np.testing.assert_allclose(e.reconstruct(W), expected, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(e.reconstruct(W[2]), expected[2], rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(e.reconstruct(W.astype(np.float64)), expected, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_reconstruction_error_matches_numpy(model, rng, dtype):
    e, X = model
    Q = np.concatenate([X[:4], rng.integers(0, 256, (3, X.shape[1]), dtype=np.uint8)]).astype(dtype)
    c = Q.astype(np.float64) - e.mean
    residual = c - (c @ e.components.T) @ e.components
    expected = np.linalg.norm(residual, axis=1)
    got = e.reconstruction_error(Q)
    assert got.shape == (7,)
    np.testing.assert_allclose(got, expected, rtol=1e-4)
    assert e.reconstruction_error(Q[5]) == pytest.approx(expected[5], rel=1e-4)
    # novel samples lie farther from the eigenspace than recorded ones
    assert got[4:].min() > got[:4].max()


def test_arrays_are_read_only_views(model):
    e, _ = model
    assert not e.components.flags.writeable and not e.mean.flags.writeable
    with pytest.raises(ValueError):
        e.components[0, 0] = 1.0
    assert e.components.base is not None
    view = e.components
    del e  # the view keeps the model alive
    assert np.isfinite(view).all()


def test_project_rejects_wrong_shapes(model):
    e, X = model
    with pytest.raises(ValueError, match="expected samples of 900 features, got 899"):
        e.project(X[:, :899])
    with pytest.raises(ValueError, match="got float64"):
        e.project(X.astype(np.float64))
    with pytest.raises(ValueError, match="expected coordinates of 7 components, got 6"):
        e.reconstruct(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match="float"):
        e.reconstruct(np.zeros(7, np.int64))


def test_pickle_round_trip(model):
    e, X = model
    f = pickle.loads(pickle.dumps(e))
    np.testing.assert_array_equal(f.components, e.components)
    np.testing.assert_array_equal(f.singular_values, e.singular_values)
    assert f.preprocess == e.preprocess and f.n_samples == e.n_samples


def test_repr(model):
    e, _ = model
    assert repr(e).startswith("mlr.Eigenspace(n_components=7, n_features=900, n_samples=60")

"""Bad input to mlr.learn: a ValueError (or TypeError) naming expected and actual."""

import numpy as np
import pytest

import mlr


@pytest.fixture
def X(rng):
    return rng.integers(0, 256, (20, 50), dtype=np.uint8)


@pytest.mark.parametrize(
    "data, message",
    [
        (np.zeros((0, 10), np.uint8), "non-empty"),
        (np.zeros((5, 0), np.uint8), "non-empty"),
        (np.zeros((1, 10), np.uint8), "at least 2 samples, got 1"),
        (np.zeros(10, np.uint8), "2-D"),
        (np.zeros((2, 3, 4), np.uint8), "got 3-D"),
        (np.zeros((5, 10), np.float64), "got float64"),
        (np.zeros((5, 10), np.int32), "got int32"),
    ],
)
def test_bad_arrays(data, message):
    with pytest.raises(ValueError, match=message):
        mlr.learn(data)


def test_not_an_array():
    with pytest.raises(TypeError, match="numpy array"):
        mlr.learn([[1, 2], [3, 4]])


@pytest.mark.parametrize("n", [0, -1])
def test_n_components_too_small(X, n):
    with pytest.raises(ValueError, match=f"got {n}"):
        mlr.learn(X, n_components=n)


def test_n_components_too_large(X):
    with pytest.raises(ValueError, match=r"\[1, 19\].*got 20"):
        mlr.learn(X, n_components=20)


def test_n_components_not_an_integer(X):
    with pytest.raises(TypeError, match="integer"):
        mlr.learn(X, n_components=2.5)


@pytest.mark.parametrize("fraction", [0.0, -0.1, 1.5, float("nan")])
def test_retained_variance_out_of_range(X, fraction):
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        mlr.learn(X, retained_variance=fraction)


def test_both_selectors(X):
    with pytest.raises(ValueError, match="not both"):
        mlr.learn(X, n_components=2, retained_variance=0.9)


def test_unknown_method(X):
    with pytest.raises(ValueError, match="'fast'"):
        mlr.learn(X, method="fast")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("method", ["exact", "randomized"])
def test_non_finite(rng, bad, method):
    X = rng.standard_normal((10, 30)).astype(np.float32)
    X[3, 7] = bad
    with pytest.raises(ValueError, match="sample 3, feature 7"):
        mlr.learn(X, n_components=2, method=method)


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
@pytest.mark.parametrize("method", ["exact", "randomized"])
def test_constant_data(dtype, method):
    X = np.full((10, 30), 7, dtype)
    with pytest.raises(ValueError, match="zero variance"):
        mlr.learn(X, n_components=2, method=method)


def test_preprocess_must_match(X):
    with pytest.raises(ValueError, match="produces 12 features, the data has 50"):
        mlr.learn(X, preprocess=mlr.Preprocess.vector(12))


@pytest.mark.parametrize("tolerance", [0.0, 1.0, -1e-6, float("nan")])
def test_tolerance_out_of_range(X, tolerance):
    with pytest.raises(ValueError, match=r"tolerance must be in \(0, 1\)"):
        mlr.learn(X, method="randomized", tolerance=tolerance)


def test_tolerance_not_a_number(X):
    with pytest.raises(TypeError, match="tolerance must be a number"):
        mlr.learn(X, tolerance="tight")

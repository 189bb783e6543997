"""mlr.learn against numpy's float64 SVD of the centred matrix: every shape class,
both dtypes, both methods and every CPU kernel level."""

import numpy as np
import pytest

import mlr
from conftest import centred_svd, principal_angle, structured

SHAPES = {
    "wide": (40, 3000),  # t << d, as in the paper
    "tall": (3000, 40),  # t >> d
    "square": (97, 96),
}


def check_against_oracle(e, X, n, eig_tol=1e-4, angle_tol=1e-3):
    mean, s, vt = centred_svd(X)
    assert e.n_components == n
    assert e.n_samples == X.shape[0] and e.n_features == X.shape[1]
    np.testing.assert_allclose(e.mean, mean, rtol=1e-6, atol=1e-4)
    ev = s[:n] ** 2
    assert np.max(np.abs(e.eigenvalues - ev) / ev) <= eig_tol
    assert principal_angle(e.components, vt[:n]) <= angle_tol
    np.testing.assert_allclose(e.singular_values, s[:n], rtol=eig_tol)
    np.testing.assert_allclose(e.eigenvalues, e.singular_values**2, rtol=1e-12)
    total = (s**2).sum()
    assert e.total_variance == pytest.approx(total, rel=1e-6)
    np.testing.assert_allclose(e.explained_variance_ratio, ev / total, rtol=eig_tol)


@pytest.mark.parametrize("shape", SHAPES.values(), ids=SHAPES.keys())
@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_exact_matches_svd(rng, isa, shape, dtype):
    X = structured(rng, *shape, dtype=dtype)
    e = mlr.learn(X, n_components=6, method="exact")
    check_against_oracle(e, X, 6)


@pytest.mark.parametrize("shape", SHAPES.values(), ids=SHAPES.keys())
@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_randomized_matches_svd(rng, shape, dtype):
    X = structured(rng, *shape, dtype=dtype)
    e = mlr.learn(X, n_components=6, method="randomized")
    check_against_oracle(e, X, 6)


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
@pytest.mark.parametrize("method", ["exact", "randomized"])
def test_rank_deficient(rng, dtype, method):
    # rank 3 in 500 dimensions: the three real components match, the rest are
    # orthonormal directions carrying (numerically) no variance
    t, d = 60, 500
    if dtype == np.uint8:  # integer coefficients times integer patterns: exactly rank 3
        X = (10 + rng.integers(0, 4, (t, 3)) @ rng.integers(0, 20, (3, d))).astype(np.uint8)
    else:
        X = (rng.standard_normal((t, 3)) @ rng.standard_normal((3, d)) * 20).astype(np.float32)
    mean, s, vt = centred_svd(X)
    e = mlr.learn(X, n_components=5, method=method)
    np.testing.assert_allclose(e.singular_values[:3], s[:3], rtol=1e-4)
    assert np.all(e.singular_values[3:] <= 1e-3 * s[0])
    assert principal_angle(e.components[:3], vt[:3]) <= 1e-3
    gram = e.components.astype(np.float64) @ e.components.T
    np.testing.assert_allclose(gram, np.eye(5), atol=1e-5)


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_duplicated_samples(rng, isa, dtype):
    base = structured(rng, 25, 800, dtype=dtype)
    X = np.concatenate([base, base, base[:10]])
    e = mlr.learn(X, n_components=5)
    check_against_oracle(e, X, 5)


def test_paper_shape_small(rng):
    # the paper's layout at a tenth of the size: 60 gray frames of 90 x 70
    X = structured(rng, 60, 90 * 70)
    e = mlr.learn(X, n_components=5)
    check_against_oracle(e, X, 5)


@pytest.mark.parametrize("fraction", [0.5, 0.9, 0.95, 0.999, 1.0])
def test_retained_variance_picks_the_fewest(rng, fraction):
    X = structured(rng, 80, 400)
    _, s, _ = centred_svd(X)
    cumulative = np.cumsum(s**2) / np.sum(s**2)
    expected = int(np.searchsorted(cumulative, fraction * (1 - 1e-12)) + 1)
    e = mlr.learn(X, retained_variance=fraction)
    assert e.n_components == min(expected, 79)
    assert e.explained_variance_ratio.sum() >= fraction * (1 - 1e-9)


def test_default_keeps_95_percent(rng):
    X = structured(rng, 80, 400)
    e = mlr.learn(X)
    ratios = e.explained_variance_ratio
    assert ratios.sum() >= 0.95
    assert ratios[:-1].sum() < 0.95


def test_n_components_up_to_the_limit(rng):
    X = structured(rng, 30, 200)
    e = mlr.learn(X, n_components=29)
    check_against_oracle(e, X, 29, eig_tol=1e-3, angle_tol=1e-2)


def test_deterministic_signs(rng):
    X = structured(rng, 50, 700)
    e = mlr.learn(X, n_components=5)
    c = e.components
    for row in c:
        assert row[np.argmax(np.abs(row))] > 0
    gram = c.astype(np.float64) @ c.T
    np.testing.assert_allclose(gram, np.eye(5), atol=1e-6)


def test_same_result_on_every_kernel_level(rng):
    from mlr import _core

    X = structured(rng, 70, 900)
    results = []
    for level in _core.supported_isas():
        _core.set_max_isa(level)
        results.append(mlr.learn(X, n_components=4))
    _core.set_max_isa("amx")
    for e in results[1:]:
        # uint8 Grams are exact integers on every level: identical eigenvalues
        np.testing.assert_allclose(e.singular_values, results[0].singular_values, rtol=1e-12)
        np.testing.assert_allclose(e.components, results[0].components, atol=1e-6)


def test_reproducible_with_seed(rng):
    X = structured(rng, 200, 300, dtype=np.float32)
    a = mlr.learn(X, n_components=4, method="randomized", seed=7)
    b = mlr.learn(X, n_components=4, method="randomized", seed=7)
    np.testing.assert_array_equal(a.components, b.components)


def test_rows_may_be_strided_without_a_copy(rng):
    big = structured(rng, 90, 1000)
    view = big[::3, 100:900]  # every third row, a window of columns
    assert not view.flags.c_contiguous
    e = mlr.learn(view, n_components=4)
    check_against_oracle(e, np.ascontiguousarray(view), 4)


def test_fortran_order_is_copied_and_correct(rng):
    X = np.asfortranarray(structured(rng, 40, 300))
    e = mlr.learn(X, n_components=3)
    check_against_oracle(e, np.ascontiguousarray(X), 3)


def test_progress_reports_to_one(rng):
    X = structured(rng, 100, 5000)
    seen = []
    mlr.learn(X, n_components=3, progress=seen.append)
    assert seen and seen[-1] == pytest.approx(1.0)
    assert all(b >= a - 1e-12 for a, b in zip(seen, seen[1:]))
    assert all(0.0 <= f <= 1.0 for f in seen)


def test_progress_callback_can_cancel(rng):
    X = structured(rng, 100, 20000)

    class Stop(Exception):
        pass

    def stop_halfway(fraction):
        if fraction > 0.3:
            raise Stop()

    with pytest.raises(Stop):
        mlr.learn(X, n_components=3, progress=stop_halfway)
    # the pool survives a cancelled run
    assert mlr.learn(X, n_components=3).n_components == 3


def test_threads_give_the_same_answer(rng):
    X = structured(rng, 64, 4000)
    before = mlr.num_threads()
    try:
        mlr.set_num_threads(1)
        one = mlr.learn(X, n_components=5)
        mlr.set_num_threads(3)
        three = mlr.learn(X, n_components=5)
    finally:
        mlr.set_num_threads(0)
    assert mlr.num_threads() == before
    np.testing.assert_array_equal(one.singular_values, three.singular_values)
    np.testing.assert_array_equal(one.components, three.components)


@pytest.mark.parametrize("shape", [(300, 4000), (4000, 300)], ids=["wide", "tall"])
@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
@pytest.mark.parametrize("tolerance", [1e-4, 1e-8])
def test_randomized_is_certified_against_svd(rng, shape, dtype, tolerance):
    X = structured(rng, *shape, dtype=dtype)
    e, report = mlr.learn(X, n_components=5, method="randomized", tolerance=tolerance, return_report=True)
    _, s, vt = centred_svd(X)
    ev = s[:5] ** 2
    assert report["method"] == "randomized" and report["certified"] and not report["fell_back"]
    assert 0 < report["bound"] <= tolerance
    assert np.all(e.eigenvalues <= ev * (1 + 1e-9)), "the values found are lower bounds"
    assert np.max((ev - e.eigenvalues) / ev) <= tolerance * (1 + 1e-6)
    # moments and two passes a block
    assert report["passes"] == 1 + 2 * report["blocks"]
    assert principal_angle(e.components, vt[:5]) <= 1e-2


@pytest.fixture
def avx2_at_most():
    """Caps the kernels at AVX2 (where auto weighs the randomized method) for one test."""
    levels = mlr._core.supported_isas()
    mlr._core.set_max_isa("avx2" if "avx2" in levels else "scalar")
    yield
    mlr._core.set_max_isa("amx")


def test_auto_reports_its_choice(rng, avx2_at_most):
    # wide uint8 data, few components: predicted cheaper randomized, and certified
    X = structured(rng, 700, 3000)
    e, report = mlr.learn(X, n_components=2, return_report=True)
    assert report["method"] == "randomized" and report["certified"] and report["bound"] <= 1e-6
    exact, exact_report = mlr.learn(X, n_components=2, method="exact", return_report=True)
    assert exact_report == {"method": "exact", "fell_back": False, "passes": 2, "blocks": 0,
                            "certified": True, "bound": 0.0,
                            "multiply_adds": 700**2 * 3000 / 2 + 700 * 3000 * 2}
    np.testing.assert_allclose(e.eigenvalues, exact.eigenvalues, rtol=1e-6)
    # one block cannot certify 1e-12: the model is the exact method's
    fallback, fallback_report = mlr.learn(X, n_components=2, tolerance=1e-12, power_iterations=0,
                                          return_report=True)
    assert fallback_report["fell_back"] and fallback_report["method"] == "exact"
    np.testing.assert_array_equal(fallback.components, exact.components)
    # float data are exact at this size
    assert mlr.learn(X.astype(np.float32), n_components=2, return_report=True)[1]["method"] == "exact"


def test_an_unreachable_tolerance_stops_and_warns(rng):
    X = structured(rng, 200, 3000)
    with pytest.warns(RuntimeWarning, match="stopped at a certified relative eigenvalue error"):
        e, report = mlr.learn(X, n_components=3, method="randomized", tolerance=1e-15, return_report=True)
    assert not report["certified"] and report["bound"] > 1e-15
    _, s, _ = centred_svd(X)
    np.testing.assert_allclose(e.eigenvalues, s[:3] ** 2, rtol=1e-8)

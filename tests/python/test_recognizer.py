"""mlr.Recognizer against a brute-force numpy oracle: all four metrics, k in {1, 5},
single and batched queries, on random and adversarial data (duplicate samples, zero
vectors, exact ties, N = 1), with the scan's float32 and float16 storage."""

import numpy as np
import pytest

import mlr
from conftest import structured

METRICS = ["msd", "smsd", "mncs", "smcs"]


def oracle_scores(W, q, lam):
    """Each stored row's score under each metric, in float64, as the paper defines them.
    Row by row (no matrix products, whose blocking could round equal rows apart)."""
    W = W.astype(np.float64)
    q = q.astype(np.float64)
    inv = np.where(lam > 0, 1.0 / lam, 0.0)
    norms = np.linalg.norm(W, axis=1)
    qn = np.linalg.norm(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.where((norms > 0) & (qn > 0), (W * q).sum(axis=1) / (norms * qn), 0.0)
    return {
        "msd": np.linalg.norm(W - q, axis=1),
        "smsd": np.linalg.norm((W - q) * inv, axis=1),
        "mncs": cos,
        "smcs": ((W * inv) * (q * inv)).sum(axis=1),
    }


def oracle_search(W, q, lam, metric, k):
    s = oracle_scores(W, q, lam)[metric]
    key = -s if metric in ("mncs", "smcs") else s
    order = np.lexsort((np.arange(len(s)), key))  # by score, then lowest index
    return order[:k], s[order[:k]]


def make(rng, N, n, out_dim=3, lam=None):
    d = max(n + 2, 20)
    X = structured(rng, max(N, n + 2), d, rank=n)
    e = mlr.learn(X, n_components=n)
    return e


def check(recognizer, W, Q, lam, k):
    for metric in METRICS:
        idx, sc = recognizer.search_projected(Q, k=k, metric=metric)
        assert idx.shape == (len(Q), k) and idx.dtype == np.int64 and sc.dtype == np.float32
        for row, q in enumerate(Q):
            want_idx, want_sc = oracle_search(W, q, lam, metric, k)
            np.testing.assert_array_equal(idx[row], want_idx, err_msg=f"{metric}, query {row}")
            np.testing.assert_allclose(sc[row], want_sc, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(want_sc).max()))
        # one query at a time gives the same
        one_idx, one_sc = recognizer.search_projected(Q[0], k=k, metric=metric)
        np.testing.assert_array_equal(one_idx, idx[0])
        np.testing.assert_array_equal(one_sc, sc[0])


@pytest.fixture
def model(rng):
    X = structured(rng, 300, 400, rank=10)
    return mlr.learn(X, n_components=8), X


@pytest.mark.parametrize("k", [1, 5])
@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_random_data(model, rng, isa, k, precision):
    e, X = model
    W = rng.standard_normal((700, 8)).astype(np.float32) * 50
    r = mlr.Recognizer(e, projections=W, outputs=np.zeros((700, 2)), scan_precision=precision)
    assert r.scan_storage == precision
    Q = rng.standard_normal((25, 8)).astype(np.float32) * 50
    check(r, W, Q, e.singular_values, k)


@pytest.mark.parametrize("k", [1, 5])
@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_duplicates_ties_and_zero_vectors(model, rng, isa, k, precision):
    e, _ = model
    base = np.round(rng.standard_normal((40, 8)) * 3).astype(np.float32)
    W = np.concatenate([base, base, base[:7], np.zeros((5, 8), np.float32), base[3:4].repeat(9, axis=0)])
    r = mlr.Recognizer(e, projections=W, outputs=np.arange(len(W), dtype=np.float32), scan_precision=precision)
    # queries: stored rows (exact ties between duplicates), zero, midpoints (equal distances)
    Q = np.concatenate([base[:6], np.zeros((1, 8), np.float32), (base[:4] + base[4:8]) / 2]).astype(np.float32)
    check(r, W, Q, e.singular_values, k)


@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_exact_ties_go_to_the_lowest_index(model, precision):
    e, _ = model
    W = np.zeros((30, 8), np.float32)
    W[:, 0] = 1.0  # thirty identical samples
    r = mlr.Recognizer(e, projections=W, outputs=np.zeros(30), scan_precision=precision)
    for metric in METRICS:
        idx, _ = r.search_projected(np.ones(8, np.float32), k=5, metric=metric)
        np.testing.assert_array_equal(idx, [0, 1, 2, 3, 4])


def test_single_stored_sample(model, rng):
    e, _ = model
    W = rng.standard_normal((1, 8)).astype(np.float32)
    r = mlr.Recognizer(e, projections=W, outputs=np.array([[1.0, 2.0]]))
    check(r, W, rng.standard_normal((4, 8)).astype(np.float32), e.singular_values, 1)
    result = r.recognize_projected(rng.standard_normal(8).astype(np.float32))
    assert result.consensus == 0 and result.agreement == 4 and result.reason == mlr.Reason.MATCH
    np.testing.assert_array_equal(result.output, [1.0, 2.0])
    with pytest.raises(ValueError, match=r"k in \[1, 1\], got 2"):
        r.search_projected(W[0], k=2)


@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_large_memory_uses_the_parallel_scan(model, rng, precision):
    e, _ = model
    W = rng.standard_normal((120_000, 8)).astype(np.float32)
    W[77_777] = W[5]  # a duplicate far away: ties must still go to the lowest index
    r = mlr.Recognizer(e, projections=W, outputs=np.zeros(len(W)), scan_precision=precision)
    Q = np.concatenate([W[[5, 99_999]], rng.standard_normal((3, 8)).astype(np.float32)])
    check(r, W, Q, e.singular_values, 5)


def test_scan_precision_is_an_option(model, rng):
    """auto (the default) keeps floats for a small memory; configure() switches the
    storage (None keeps it) with the same answers and fewer bytes; copies, pickles and
    the index file keep it; an unknown name is refused, naming the choices."""
    import pickle

    e, _ = model
    W = rng.standard_normal((2000, 8)).astype(np.float32) * 10
    r = mlr.Recognizer(e, projections=W, outputs=np.zeros(len(W)))
    assert (r.scan_precision, r.scan_storage) == ("auto", "float32")
    Q = rng.standard_normal((20, 8)).astype(np.float32) * 10
    before, float_bytes = r.search_projected(Q, k=3, metric="smsd"), r.memory_bytes
    r.configure(rule="agree", scan_precision="float16")
    assert (r.scan_precision, r.scan_storage, r.rule) == ("float16", "float16", "agree:msd,mncs")
    assert float_bytes - r.memory_bytes == 2000 * 8 * 2  # halves instead of floats in the scan's copy
    after = r.search_projected(Q, k=3, metric="smsd")
    np.testing.assert_array_equal(after[0], before[0])
    r.configure(rule="vote")  # the storage stays
    assert r.scan_storage == "float16"
    assert pickle.loads(pickle.dumps(r)).scan_storage == "float16"
    with pytest.raises(ValueError, match="unknown scan precision 'float64': expected auto, float32 or float16"):
        mlr.Recognizer(e, projections=W, outputs=np.zeros(len(W)), scan_precision="float64")
    with pytest.raises(ValueError, match="expected auto, float32 or float16"):
        r.configure(scan_precision="half")
    assert r.scan_storage == "float16"  # a refused change changes nothing


def test_raw_queries_match_projected_ones(model, rng, isa):
    e, X = model
    r = mlr.Recognizer(e, inputs=X[:200], outputs=rng.random((200, 2)))
    Q = X[200:210]
    omega, residuals = r.project(Q)
    # recognition's own projection agrees with the eigenspace's reference one
    np.testing.assert_allclose(omega, e.project(Q), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(residuals, e.reconstruction_error(Q), rtol=1e-4)
    np.testing.assert_allclose(r.projections, e.project(X[:200]), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(r.residuals, e.reconstruction_error(X[:200]), rtol=1e-4)
    for metric in METRICS:
        a = r.search(Q, k=3, metric=metric)
        b = r.search_projected(omega, k=3, metric=metric)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])


def test_recognize_returns_the_recorded_command(model, rng):
    e, X = model
    outputs = rng.random((300, 3)).astype(np.float32)
    provenance = [("2026-12-13_10-00-00", i, 0.1 * i) for i in range(300)]
    r = mlr.Recognizer(e, inputs=X, outputs=outputs, provenance=provenance)
    result = r.recognize(X[42])
    assert result.msd[0] == 42 and result.smsd[0] == 42 and result.mncs[0] == 42
    assert result.consensus == 42 and result.agreement >= 3 and result.reason == mlr.Reason.MATCH and result.matched
    np.testing.assert_array_equal(result.output, outputs[42])
    assert result.provenance == mlr.Provenance("2026-12-13_10-00-00", 42, 4.2)
    assert result.novelty is not None and result.novelty < 1.5
    assert set(result.best) == set(METRICS)


def test_rules(model, rng):
    e, _ = model
    W = rng.standard_normal((50, 8)).astype(np.float32)
    q = rng.standard_normal(8).astype(np.float32)
    r = mlr.Recognizer(e, projections=W, outputs=np.arange(50, dtype=np.float32))
    votes = r.recognize_projected(q)
    chosen = [votes.best[m][0] for m in METRICS]
    # vote: the index most metrics chose, ties to the earliest metric
    counts = {i: chosen.count(i) for i in chosen}
    top = max(counts.values())
    assert votes.consensus == next(i for i in chosen if counts[i] == top)
    assert votes.agreement == top
    for metric in METRICS:
        r.configure(rule=metric)
        assert r.recognize_projected(q).consensus == votes.best[metric][0]
    r.configure(rule="agree")
    agreed = r.recognize_projected(q)
    if chosen[0] == chosen[2]:
        assert agreed.consensus == chosen[0]
    else:
        assert agreed.consensus is None and agreed.reason == mlr.Reason.NO_AGREEMENT
        np.testing.assert_array_equal(agreed.output, [0.0])
    r.configure(rule="agree:msd", safe_output=[-1.0])
    assert r.recognize_projected(q).consensus == chosen[0]


def test_disagreement_gives_the_safe_command(model):
    e, _ = model
    # msd prefers the near small vector, mncs the far one pointing the query's way
    W = np.zeros((2, 8), np.float32)
    W[0, :2] = [0.1, 0.1]
    W[1, 0] = 100.0
    r = mlr.Recognizer(e, projections=W, outputs=np.array([[1.0], [2.0]]), rule="agree",
                       safe_output=np.array([9.0]))
    result = r.recognize_projected(np.array([1, 0, 0, 0, 0, 0, 0, 0], np.float32))
    assert result.msd[0] == 0 and result.mncs[0] == 1
    assert result.consensus is None and result.reason == mlr.Reason.NO_AGREEMENT
    np.testing.assert_array_equal(result.output, [9.0])


def test_novelty_gate(model, rng):
    e, X = model
    r = mlr.Recognizer(e, inputs=X, outputs=np.ones((300, 2)), novelty_threshold=2.0)
    assert r.novelty_reference == pytest.approx(np.quantile(e.reconstruction_error(X), 0.99), rel=0.05)
    noise = rng.integers(0, 256, X.shape[1], dtype=np.uint8)
    result = r.recognize(noise)
    assert result.novelty > 2.0 and result.reason == mlr.Reason.NOVEL and result.consensus is not None
    np.testing.assert_array_equal(result.output, [0.0, 0.0])
    r.configure(novelty_threshold=None)
    assert r.recognize(noise).reason == mlr.Reason.MATCH


def test_predict_uniform_and_softmax(model, rng):
    e, _ = model
    W = rng.standard_normal((60, 8)).astype(np.float32)
    outputs = rng.random((60, 2)).astype(np.float32)
    r = mlr.Recognizer(e, projections=W, outputs=outputs)
    Q = rng.standard_normal((4, 8)).astype(np.float32)
    X = e.reconstruct(Q)
    W_q = e.project(X)
    for metric in METRICS:
        idx, sc = r.search_projected(W_q, k=4, metric=metric)
        uniform = r.predict(X, k=4, metric=metric)
        np.testing.assert_allclose(uniform, outputs[idx].mean(axis=1), rtol=1e-5)
        soft = r.predict(X, k=4, metric=metric, weights="softmax", temperature=0.5)
        # relative to the best score: exp(-|score - best| / (T |best|))
        w = np.exp(-np.abs(sc - sc[:, :1]) / (0.5 * np.abs(sc[:, :1])))
        expected = (w[:, :, None] * outputs[idx]).sum(axis=1) / w.sum(axis=1, keepdims=True)
        np.testing.assert_allclose(soft, expected, rtol=1e-4, atol=1e-6)
    assert r.predict(X[0], k=2).shape == (2,)


def test_predict_local_linear_against_numpy(model, rng):
    e, _ = model
    W = rng.standard_normal((80, 8)).astype(np.float32)
    A, b = rng.standard_normal((8, 2)), np.array([0.5, -2.0])
    linear = (W @ A + b).astype(np.float32)  # a linear law of the coordinates
    outputs = linear + 0.05 * rng.standard_normal((80, 2)).astype(np.float32)
    r = mlr.Recognizer(e, projections=W, outputs=outputs)
    X = e.reconstruct(rng.standard_normal((5, 8)).astype(np.float32))
    Q = e.project(X)
    for k, ridge in ((20, 0.01), (40, 0.3)):
        idx, _ = r.search_projected(Q, k=k, metric="msd")
        got = r.predict(X, k=k, weights="local_linear", temperature=ridge)
        for q in range(len(Q)):  # the oracle: weighted ridge least squares, by numpy
            offsets = W[idx[q]].astype(np.float64) - Q[q]
            d2 = (offsets ** 2).sum(axis=1)
            w = np.maximum(0, 1 - d2 / d2.max()) + 1e-3
            Xw = np.hstack([offsets, np.ones((k, 1))]) * w[:, None]
            reg = np.diag([ridge * (Xw[:, :-1] ** 2).sum() / k] * 8 + [1e-12])
            beta = np.linalg.solve(Xw.T @ Xw + reg, Xw.T @ (outputs[idx[q]] * w[:, None]))
            np.testing.assert_allclose(got[q], beta[-1], rtol=1e-4, atol=1e-4)
    # with little ridge and many neighbours it recovers the law itself, which a mean does not
    fit = r.predict(X, k=60, weights="local_linear", temperature=1e-4)
    truth = Q @ A + b
    assert np.abs(fit - truth).max() < 0.1 < np.abs(r.predict(X, k=60) - truth).max()
    with pytest.raises(ValueError, match="local linear ridge > 0"):
        r.predict(X, k=4, weights="local_linear", temperature=0.0)
    with pytest.raises(ValueError, match="'uniform', 'softmax' or 'local_linear'"):
        r.predict(X, k=4, weights="lwr")


def test_concurrent_queries_match_one_thread(model, rng):
    from concurrent.futures import ThreadPoolExecutor

    e, X = model
    r = mlr.Recognizer(e, inputs=X, outputs=rng.random((300, 2)))
    queries = [X[i % 300] if i % 3 else rng.integers(0, 256, X.shape[1], dtype=np.uint8) for i in range(1000)]

    def answer(q):
        res = r.recognize(q)
        return (res.consensus, tuple(m[0] for m in res.best.values()), tuple(res.output))

    serial = [answer(q) for q in queries]
    with ThreadPoolExecutor(4) as pool:
        for _ in range(4):
            assert list(pool.map(answer, queries)) == serial


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda r, e: r.recognize(np.zeros(399, np.uint8)), "expected a query of 400 values, got 399"),
        (lambda r, e: r.recognize(np.zeros(400, np.float64)), "got float64"),
        (lambda r, e: r.recognize(np.full(400, np.nan, np.float32)), "finite"),
        (lambda r, e: r.recognize_projected(np.zeros(7, np.float32)), "expected a query of 8 coordinates, got 7"),
        (lambda r, e: r.search(np.zeros((2, 400), np.uint8), k=0), r"k in \[1, 300\], got 0"),
        (lambda r, e: r.search(np.zeros((2, 400), np.uint8), k=301), r"k in \[1, 300\], got 301"),
        (lambda r, e: r.search(np.zeros((2, 400), np.uint8), metric="cosine"), "unknown metric 'cosine'"),
        (lambda r, e: r.configure(rule="majority"), "unknown rule 'majority'"),
        (lambda r, e: r.predict(np.zeros(400, np.uint8), weights="linear"), "'uniform', 'softmax' or 'local_linear'"),
        (lambda r, e: r.predict(np.zeros(400, np.uint8), weights="softmax", temperature=0), "temperature"),
        (lambda r, e: r.configure(safe_output=[1.0]), "safe output of 2 values, got 1"),
    ],
)
def test_bad_queries(model, rng, call, message):
    e, X = model
    r = mlr.Recognizer(e, inputs=X, outputs=np.zeros((300, 2)))
    with pytest.raises(ValueError, match=message):
        call(r, e)


def test_bad_construction(model, rng):
    e, X = model
    with pytest.raises(ValueError, match="one output per input \\(300\\), got 299"):
        mlr.Recognizer(e, inputs=X, outputs=np.zeros((299, 2)))
    with pytest.raises(ValueError, match="exactly one"):
        mlr.Recognizer(e, outputs=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="empty memory"):
        mlr.Recognizer(e, projections=np.zeros((0, 8), np.float32), outputs=np.zeros((0, 2)))
    with pytest.raises(ValueError, match="projections of 8 components, got 7"):
        mlr.Recognizer(e, projections=np.zeros((3, 7), np.float32), outputs=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="inputs of 400 features, got 399"):
        mlr.Recognizer(e, inputs=X[:, :399], outputs=np.zeros((300, 2)))
    bad = np.zeros((3, 2))
    bad[1, 1] = np.inf
    with pytest.raises(ValueError, match="outputs: expected finite"):
        mlr.Recognizer(e, projections=np.zeros((3, 8), np.float32), outputs=bad)
    with pytest.raises(ValueError, match="provenance record per stored sample \\(3\\), got 2"):
        mlr.Recognizer(e, projections=np.zeros((3, 8), np.float32), outputs=np.zeros(3),
                       provenance=[("a", 0), ("a", 1)])


@pytest.mark.parametrize("noise", [0.01, 1.0, 30.0])
def test_residuals_near_and_far_from_the_eigenspace(rng, isa, noise):
    # samples almost inside a 4-dimensional eigenspace, then queries off it by `noise`
    t, d = 50, 200
    basis = np.linalg.qr(rng.standard_normal((d, 4)))[0].T
    X = (100 + rng.standard_normal((t, 4)) @ basis * 300 + rng.normal(0, 0.01, (t, d))).astype(np.float32)
    e = mlr.learn(X, n_components=4)
    r = mlr.Recognizer(e, inputs=X, outputs=np.zeros(t))
    Q = (X[:10] + rng.normal(0, noise, (10, d))).astype(np.float32)
    _, residuals = r.project(Q)
    np.testing.assert_allclose(residuals, e.reconstruction_error(Q), rtol=1e-3)
    np.testing.assert_allclose(r.residuals, e.reconstruction_error(X), rtol=1e-3)


def test_pickles_and_takes_equal_dtypes_of_other_objects(model, rng):
    import pickle

    e, X = model
    r = mlr.Recognizer(e, inputs=X, outputs=rng.random((len(X), 2)), provenance=[("p", i) for i in range(len(X))])
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.projections, r.projections)
    assert back.recognize(X[5]).provenance.index == 5 == r.recognize(X[5]).provenance.index
    # an unpickled float32 array carries an equal dtype that is another object
    Xf = pickle.loads(pickle.dumps(np.asarray(X, np.float32)))
    assert Xf.dtype is not np.dtype(np.float32) and Xf.dtype == np.float32
    np.testing.assert_array_equal(r.recognize(Xf[5]).output, r.recognize(X[5]).output)

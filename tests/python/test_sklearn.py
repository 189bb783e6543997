"""mlr.sklearn's estimators: scikit-learn's own estimator checks, a brute-force numpy
oracle (nearest neighbours in numpy-SVD PCA coordinates), Pipeline, GridSearchCV,
load_digits, and the edge cases (tiny, constant, sparse, non-finite data)."""

import pickle

import numpy as np
import pytest
from scipy import sparse
from sklearn.datasets import load_digits
from sklearn.model_selection import GridSearchCV, train_test_split
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

import mlr
from mlr.sklearn import EigenspaceClassifier, EigenspaceRegressor


# every check scikit-learn has, for the defaults and for the other two recall paths
# (the consensus rule, a softmax-weighted vote); none is expected to fail
@parametrize_with_checks(
    [
        EigenspaceRegressor(),
        EigenspaceRegressor(metric=None, n_components=3),
        EigenspaceClassifier(),
        EigenspaceClassifier(k=3, weights="softmax", metric="smsd"),
    ]
)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


# the oracle: float64 numpy, no mlr
def pca_coordinates(X_train, X_query, n):
    mean = X_train.mean(axis=0)
    _, _, vt = np.linalg.svd(X_train - mean, full_matrices=False)
    return (X_train - mean) @ vt[:n].T, (X_query - mean) @ vt[:n].T


def oracle_neighbours(X_train, X_query, n, k):
    """The k nearest stored rows (msd) of each query, best first, and their distances."""
    W, Q = pca_coordinates(X_train, X_query, n)
    dist = np.linalg.norm(Q[:, None, :] - W[None, :, :], axis=2)
    order = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return order, np.take_along_axis(dist, order, axis=1)


@pytest.fixture
def seeded():
    rng = np.random.default_rng(2024)
    X = rng.normal(size=(240, 12)) * np.geomspace(4.0, 0.5, 12)
    y = rng.normal(size=(240, 2))
    labels = rng.integers(0, 4, size=240)
    return X[:200], X[200:], y[:200], labels[:200]


def test_oracle_nearest_neighbour(seeded):
    X, Q, y, labels = seeded
    n, k = 5, 5
    neighbours, dist = oracle_neighbours(X, Q, n, k + 1)
    # the seeded data has no near ties, so float32 recognition must pick the same rows
    gaps = np.diff(dist, axis=1) / dist[:, :1]
    assert gaps.min() > 1e-4

    best = neighbours[:, 0]
    reg = EigenspaceRegressor(n_components=n).fit(X, y)
    np.testing.assert_array_equal(reg.predict(Q), y[best].astype(np.float32))
    reg1 = EigenspaceRegressor(n_components=n).fit(X, y[:, 0])
    assert reg1.predict(Q).shape == (len(Q),)
    np.testing.assert_array_equal(reg1.predict(Q), y[best, 0].astype(np.float32))

    knn = neighbours[:, :k]
    reg_k = EigenspaceRegressor(n_components=n, k=k).fit(X, y)
    np.testing.assert_allclose(reg_k.predict(Q), y[knn].mean(axis=1), rtol=1e-5, atol=1e-6)

    # softmax weights exp(-(distance - best distance) / (temperature * best distance))
    t = 0.5
    w = np.exp(-(dist[:, :k] - dist[:, :1]) / (t * dist[:, :1]))
    w /= w.sum(axis=1, keepdims=True)
    reg_soft = EigenspaceRegressor(n_components=n, k=k, weights="softmax", temperature=t).fit(X, y)
    np.testing.assert_allclose(
        reg_soft.predict(Q), np.einsum("qk,qkm->qm", w, y[knn]), rtol=1e-4, atol=1e-5
    )

    clf = EigenspaceClassifier(n_components=n).fit(X, labels)
    np.testing.assert_array_equal(clf.predict(Q), labels[best])
    clf_k = EigenspaceClassifier(n_components=n, k=k).fit(X, labels)
    counts = np.stack([np.bincount(labels[row], minlength=4) for row in knn])
    np.testing.assert_allclose(clf_k.predict_proba(Q), counts / k, rtol=1e-6)
    # argmax takes the first of equal counts: the smallest label
    np.testing.assert_array_equal(clf_k.predict(Q), np.argmax(counts, axis=1))


def test_vote_ties_go_to_the_smallest_label():
    # two stored samples at equal distance from the query, labels 7 and 3
    X = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 5.0], [0.0, -5.0]])
    clf = EigenspaceClassifier(k=2).fit(X, [7, 3, 3, 7])
    proba = clf.predict_proba([[0.0, 0.0]])
    np.testing.assert_array_equal(proba, [[0.5, 0.5]])
    assert clf.predict([[0.0, 0.0]])[0] == 3


def test_consensus_rule_answers_every_query(seeded):
    X, Q, y, _ = seeded
    by_rule = EigenspaceRegressor(n_components=5, metric=None, rule="msd").fit(X, y)
    by_metric = EigenspaceRegressor(n_components=5, metric="msd").fit(X, y)
    np.testing.assert_array_equal(by_rule.predict(Q), by_metric.predict(Q))
    # the recognizer's novelty gate is off: a query far from every stored sample still
    # gets a stored target, where a recognizer with the gate on answers zeros
    far = Q[:1] * 1e3
    vote = EigenspaceRegressor(n_components=5, metric=None).fit(X, y + 10.0)
    assert vote.recognizer_.novelty_threshold is None
    gated = mlr.Recognizer(vote.eigenspace_, inputs=X.astype(np.float32), outputs=y + 10.0)
    assert gated.recognize(far[0].astype(np.float32)).reason == mlr.Reason.NOVEL
    answer = vote.predict(far)[0]
    assert any(np.array_equal(answer, row) for row in (y + 10.0).astype(np.float32))


def test_pipeline_with_scaler():
    rng = np.random.default_rng(7)
    X = rng.normal(size=(300, 6)) * [1.0, 100.0, 0.01, 10.0, 1.0, 1000.0]
    y = X[:, 0] + X[:, 1] / 100.0 + 0.05 * rng.normal(size=300)
    X_train, X_test, y_train, y_test = train_test_split(X, y, random_state=0)
    pipe = Pipeline([("scale", StandardScaler()), ("mlr", EigenspaceRegressor(k=5))])
    pipe.fit(X_train, y_train)
    assert pipe.predict(X_test).shape == y_test.shape
    assert pipe.score(X_test, y_test) > 0.8
    # the same as scaling by hand
    scaler = StandardScaler().fit(X_train)
    reg = EigenspaceRegressor(k=5).fit(scaler.transform(X_train), y_train)
    np.testing.assert_array_equal(pipe.predict(X_test), reg.predict(scaler.transform(X_test)))


def test_grid_search_finds_the_latent_dimension():
    # 3 latent factors in 40 noisy features: fewer components lose the signal, more
    # add noise to the distances
    rng = np.random.default_rng(0)
    Z = rng.uniform(-1, 1, size=(300, 3))
    X = Z @ (3 * rng.normal(size=(3, 40))) + rng.normal(scale=3.0, size=(300, 40))
    y = np.sin(2 * Z[:, 0]) + Z[:, 1] * Z[:, 2]
    grid = [1, 2, 3, 5, 10, 40]
    search = GridSearchCV(EigenspaceRegressor(k=5), {"n_components": grid}, cv=3).fit(X, y)
    assert search.best_params_["n_components"] in (3, 5)
    scores = dict(zip(grid, search.cv_results_["mean_test_score"]))
    assert scores[3] > scores[1] + 0.5
    assert scores[3] > scores[40]


def test_digits_accuracy():
    X, y = load_digits(return_X_y=True)
    X_train, X_test, y_train, y_test = train_test_split(
        X, y, test_size=0.3, random_state=0, stratify=y
    )
    clf = EigenspaceClassifier().fit(X_train, y_train)
    # measured 0.974 (n_components=10, 1-NN); 0.983 with n_components=30
    assert clf.score(X_test, y_test) > 0.95
    np.testing.assert_array_equal(clf.classes_, np.arange(10))


def test_n_components_is_clipped_to_the_data():
    rng = np.random.default_rng(1)
    assert EigenspaceRegressor().fit(rng.normal(size=(30, 4)), np.arange(30)).n_components_ == 4
    assert EigenspaceRegressor().fit(rng.normal(size=(5, 40)), np.arange(5)).n_components_ == 4
    reg = EigenspaceRegressor(n_components=3).fit(rng.normal(size=(30, 8)), np.arange(30))
    assert reg.n_components_ == reg.eigenspace_.n_components == 3
    assert reg.n_features_in_ == 8


def test_target_shapes():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(20, 5))
    y = rng.normal(size=20)
    assert EigenspaceRegressor().fit(X, y).predict(X).shape == (20,)
    assert EigenspaceRegressor().fit(X, y[:, None]).predict(X).shape == (20, 1)
    multi = EigenspaceRegressor().fit(X, np.c_[y, 2 * y, -y])
    assert multi.n_outputs_ == 3
    np.testing.assert_allclose(multi.predict(X), np.c_[y, 2 * y, -y], rtol=1e-6)
    names = np.array(["a", "b"])[rng.integers(0, 2, size=20)]
    clf = EigenspaceClassifier().fit(X, names)
    np.testing.assert_array_equal(clf.predict(X), names)


def test_input_dtypes_are_converted():
    rng = np.random.default_rng(3)
    X = rng.integers(0, 50, size=(40, 6))
    y = rng.normal(size=40)
    reference = EigenspaceRegressor(k=3).fit(X.astype(np.float32), y).predict(X.astype(np.float32))
    for dtype in (np.int64, np.int32, np.uint8, np.float64):
        got = EigenspaceRegressor(k=3).fit(X.astype(dtype), y).predict(X.astype(dtype))
        np.testing.assert_array_equal(got, reference)
    # F order and lists too
    np.testing.assert_array_equal(
        EigenspaceRegressor(k=3).fit(np.asfortranarray(X), y).predict(X.tolist()), reference
    )


def test_pickle_round_trip(seeded, tmp_path):
    X, Q, y, labels = seeded
    clf = EigenspaceClassifier(n_components=4, k=5, weights="softmax").fit(X, labels)
    again = pickle.loads(pickle.dumps(clf))
    np.testing.assert_array_equal(again.predict_proba(Q), clf.predict_proba(Q))
    reg = EigenspaceRegressor(metric=None, rule="vote").fit(X, y)
    again = pickle.loads(pickle.dumps(reg))
    assert again.recognizer_.rule == "vote"
    np.testing.assert_array_equal(again.predict(Q), reg.predict(Q))


def test_data_without_an_eigenspace_is_refused():
    y = np.arange(5.0)
    with pytest.raises(ValueError, match="zero variance"):
        EigenspaceRegressor().fit(np.full((5, 3), 2.5), y)
    with pytest.raises(ValueError, match="1 sample"):
        EigenspaceClassifier().fit(np.ones((1, 3)), [1])


def test_bad_inputs_are_refused():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(20, 4))
    y = rng.normal(size=20)
    bad = X.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        EigenspaceRegressor().fit(bad, y)
    reg = EigenspaceRegressor().fit(X, y)
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="infinity"):
        reg.predict(bad)
    with pytest.raises(TypeError, match="[Ss]parse"):
        EigenspaceRegressor().fit(sparse.csr_matrix(X), y)
    with pytest.raises(ValueError, match="features"):
        reg.predict(X[:, :3])


@pytest.mark.parametrize(
    "params, message",
    [
        ({"metric": None, "rule": "agree"}, "chooses no sample"),
        ({"metric": None, "rule": "agree:msd,smsd"}, "chooses no sample"),
        ({"metric": None, "k": 3}, "needs a metric"),
        ({"metric": "euclidean"}, "unknown metric"),
        ({"rule": "majority"}, "unknown rule"),
        ({"k": 21}, r"expected k in \[1, 20\]"),
        ({"weights": "distance"}, "weights"),
        ({"weights": "softmax", "temperature": 0.0}, "temperature"),
        ({"n_components": 0}, "n_components"),
    ],
)
def test_bad_parameters_fail_in_fit(params, message):
    rng = np.random.default_rng(5)
    X, y = rng.normal(size=(20, 4)), rng.integers(0, 2, size=20)
    for estimator in (EigenspaceRegressor(**params), EigenspaceClassifier(**params)):
        with pytest.raises(ValueError, match=message):
            estimator.fit(X, y)

"""scikit-learn estimators over mlr: fit learns the eigenspace of X and stores the
samples with their targets; predict recognises each query and answers what was stored.

``EigenspaceRegressor`` hands back the recorded target of the best match (or the
average of the k best); ``EigenspaceClassifier`` the label of the best match (or a vote
among the k best). Both follow scikit-learn's conventions, so they work in Pipeline,
GridSearchCV and cross_val_score. Requires scikit-learn (>= 1.3).
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, MultiOutputMixin, RegressorMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from mlr import _core
from mlr._learn import learn

try:
    from sklearn.utils.validation import validate_data
except ImportError:  # scikit-learn < 1.6: the same check as a method

    def validate_data(estimator, X="no_validation", y="no_validation", reset=True, **check_params):
        return estimator._validate_data(X, y, reset=reset, **check_params)


__all__ = ["EigenspaceClassifier", "EigenspaceRegressor"]

# what fit and predict ask of X: float32 rows, C order, the bytes mlr reads in place;
# NaN/Inf, complex, sparse and 1-D inputs are refused by scikit-learn's own checks
_X_CHECKS = {"dtype": np.float32, "order": "C"}


_PARAMETERS_DOC = """\
    n_components : int, default=10
        Eigenspace dimensions to keep. Clipped to what the data allows,
        min(n_samples - 1, n_features); the value used is ``n_components_``.
    metric : {"msd", "smsd", "mncs", "smcs"} or None, default="msd"
        How the k best stored samples are ranked (mlr.Recognizer's metrics):
        "msd" Euclidean distance of the eigenspace coordinates, "smsd" the same
        of the coordinates divided by the singular values, "mncs" their cosine
        similarity, "smcs" the dot product of the scaled coordinates.
        None: the consensus ``rule`` picks one stored sample from the four
        metrics' best matches, as ``mlr.Recognizer.recognize`` does; then k
        must be 1 and ``weights`` and ``temperature`` are not used.
    rule : str, default="vote"
        The consensus rule, used only when metric is None: "vote" (the sample
        most metrics chose; a tie goes to the earliest of msd, smsd, mncs,
        smcs) or a metric name. The "agree" rules, which choose no sample when
        the metrics disagree (the seed's stop rule), are refused with a
        ValueError: an estimator must answer every query. Use mlr.Recognizer
        directly for a controller that stops.
    k : int, default=1
        How many best stored samples answer a query; at most n_samples.
    weights : {"uniform", "softmax"}, default="uniform"
        The weights of the k best samples: equal, or exp(-distance /
        temperature) (exp(similarity / temperature) for "mncs" and "smcs"),
        relative to the best one.
    temperature : float, default=1.0
        The softmax temperature, in the metric's units; > 0."""

_ATTRIBUTES_DOC = """\
    eigenspace_ : mlr.Eigenspace
        The eigenspace learned from the training X.
    recognizer_ : mlr.Recognizer
        The memory: the training samples' coordinates and their targets.
    n_components_ : int
        The eigenspace dimensions used.
    n_features_in_ : int
        The number of features seen in fit.
    feature_names_in_ : ndarray of str, shape (n_features_in_,)
        The feature names seen in fit, when X had string column names."""

_NOTES_DOC = """\
    Ties between equally good stored samples go to the earliest in the training
    data. The memory holds the targets in float32. Recognizer's novelty gate is
    off: every query gets an answer. Data of zero variance (all training rows
    identical) has no eigenspace: fit raises ValueError, as ``mlr.learn`` does."""


class _EigenspaceMemory(BaseEstimator):
    """What both estimators share: the parameters, the memory and the recall of it."""

    def __init__(
        self,
        n_components: int = 10,
        metric: str | None = "msd",
        rule: str = "vote",
        k: int = 1,
        weights: str = "uniform",
        temperature: float = 1.0,
    ):
        self.n_components = n_components
        self.metric = metric
        self.rule = rule
        self.k = k
        self.weights = weights
        self.temperature = temperature

    def _store(self, X: np.ndarray, outputs: np.ndarray) -> None:
        """Learns the eigenspace of X (t, d) float32 and stores its rows with outputs (t, m)."""
        name = type(self).__name__
        if self.metric is None and self.k != 1:
            raise ValueError(
                f"{name}: k={self.k!r} needs a metric to rank the k best by; with metric=None "
                "the consensus rule picks one sample (k=1)"
            )
        n_components = self.n_components
        if isinstance(n_components, numbers.Integral) and not isinstance(n_components, bool):
            n_components = min(int(n_components), X.shape[0] - 1, X.shape[1])
        # learn checks n_components itself (type, >= 1) and refuses zero variance
        eigenspace = learn(X, n_components=n_components)
        recognizer = _core.Recognizer(
            eigenspace, inputs=X, outputs=outputs, rule=self.rule, novelty_threshold=None
        )
        if self.metric is None and recognizer.rule.startswith("agree"):
            raise ValueError(
                f"{name}: rule={self.rule!r} chooses no sample when the metrics disagree; an "
                "estimator must answer every query: use 'vote' or a metric name"
            )
        # one query now, so that a bad metric, k, weights or temperature fails in fit,
        # with the core's own message, rather than in predict
        self._recall(recognizer, X[:1])
        self.eigenspace_ = eigenspace
        self.recognizer_ = recognizer
        self.n_components_ = eigenspace.n_components

    def _recall(self, recognizer: _core.Recognizer, X: np.ndarray) -> np.ndarray:
        """The stored outputs that answer the queries X (m, d) float32: (m, outputs)."""
        if self.metric is None:
            # recognize() takes one query at a time; the consensus needs all four metrics
            return np.stack([recognizer.recognize(x).output for x in X])
        return recognizer.predict(
            X, k=self.k, metric=self.metric, weights=self.weights, temperature=self.temperature
        )


class EigenspaceRegressor(MultiOutputMixin, RegressorMixin, _EigenspaceMemory):
    __doc__ = f"""Regression by recognition: the recorded target of the most similar
    training sample in the eigenspace of the training inputs (or the average of the
    k most similar).

    ``fit`` learns the eigenspace of X (PCA, :func:`mlr.learn`) and stores the
    samples' coordinates with their targets in an :class:`mlr.Recognizer`;
    ``predict`` projects each query and hands back what was stored with its match.

    Parameters
    ----------
{_PARAMETERS_DOC}

    Attributes
    ----------
{_ATTRIBUTES_DOC}
    n_outputs_ : int
        The number of targets per sample.

    Notes
    -----
{_NOTES_DOC}

    Examples
    --------
    >>> import numpy as np
    >>> from mlr.sklearn import EigenspaceRegressor
    >>> X = np.random.default_rng(0).normal(size=(50, 8))
    >>> reg = EigenspaceRegressor(n_components=3).fit(X, X[:, 0])
    >>> float(reg.predict(X[:1])[0]) == float(np.float32(X[0, 0]))
    True
    """

    def fit(self, X, y):
        """Learns the eigenspace of X and stores X's samples with their targets.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
            Training inputs, at least 2 samples; converted to float32.
        y : array-like, shape (n_samples,) or (n_samples, n_outputs)
            The targets.

        Returns
        -------
        self : EigenspaceRegressor

        Raises
        ------
        ValueError
            Fewer than 2 samples, NaN or Inf, all samples identical (zero
            variance), or a bad parameter.
        TypeError
            Sparse X.
        """
        X, y = validate_data(
            self, X, y, multi_output=True, y_numeric=True, ensure_min_samples=2, **_X_CHECKS
        )
        self._store(X, y)
        self._single_output = y.ndim == 1
        self.n_outputs_ = 1 if y.ndim == 1 else y.shape[1]
        return self

    def predict(self, X):
        """The targets recorded with each query's best matches.

        Parameters
        ----------
        X : array-like, shape (n_queries, n_features)

        Returns
        -------
        y : ndarray, shape (n_queries,) or (n_queries, n_outputs), float64
            1-D when fit was given a 1-D y.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, **_X_CHECKS)
        y = self._recall(self.recognizer_, X).astype(np.float64)
        return y[:, 0] if self._single_output else y


class EigenspaceClassifier(ClassifierMixin, _EigenspaceMemory):
    __doc__ = f"""Classification by recognition: the label of the most similar training
    sample in the eigenspace of the training inputs (or a vote among the k most
    similar).

    ``fit`` learns the eigenspace of X (PCA, :func:`mlr.learn`) and stores the
    samples' coordinates with their labels in an :class:`mlr.Recognizer`;
    ``predict`` projects each query and hands back the label stored with its
    match. With k > 1 the k best samples vote, each with its ``weights`` weight;
    the most votes win, a tie goes to the smallest label, and ``predict_proba``
    gives each class's share of the votes.

    Parameters
    ----------
{_PARAMETERS_DOC}

    Attributes
    ----------
    classes_ : ndarray, shape (n_classes,)
        The labels seen in fit, sorted.
{_ATTRIBUTES_DOC}

    Notes
    -----
{_NOTES_DOC}
    The memory stores each label as a one-hot row of n_classes values, so that
    the vote is the recognizer's own k-NN average.

    Examples
    --------
    >>> import numpy as np
    >>> from mlr.sklearn import EigenspaceClassifier
    >>> X = np.random.default_rng(0).normal(size=(50, 8))
    >>> clf = EigenspaceClassifier(n_components=3, k=5).fit(X, X[:, 0] > 0)
    >>> clf.predict_proba(X[:2]).shape
    (2, 2)
    """

    def fit(self, X, y):
        """Learns the eigenspace of X and stores X's samples with their labels.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
            Training inputs, at least 2 samples; converted to float32.
        y : array-like, shape (n_samples,)
            The labels (any sortable values).

        Returns
        -------
        self : EigenspaceClassifier

        Raises
        ------
        ValueError
            Fewer than 2 samples, NaN or Inf, continuous targets, all samples
            identical (zero variance), or a bad parameter.
        TypeError
            Sparse X.
        """
        X, y = validate_data(self, X, y, ensure_min_samples=2, **_X_CHECKS)
        check_classification_targets(y)
        classes, labels = np.unique(y, return_inverse=True)
        one_hot = np.zeros((len(labels), len(classes)), dtype=np.float32)
        one_hot[np.arange(len(labels)), labels] = 1.0
        self._store(X, one_hot)
        self.classes_ = classes
        return self

    def predict_proba(self, X):
        """Each class's share of the votes of each query's k best matches.

        Parameters
        ----------
        X : array-like, shape (n_queries, n_features)

        Returns
        -------
        proba : ndarray, shape (n_queries, n_classes), float64
            Columns in the order of ``classes_``; rows sum to 1. With k = 1
            (or metric=None) a row is 1 for the match's label and 0 elsewhere.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, **_X_CHECKS)
        votes = self._recall(self.recognizer_, X).astype(np.float64)
        return votes / votes.sum(axis=1, keepdims=True)

    def predict(self, X):
        """The label of each query's best match, or the winner of its k best's vote.

        Parameters
        ----------
        X : array-like, shape (n_queries, n_features)

        Returns
        -------
        labels : ndarray, shape (n_queries,)
            Values of ``classes_``; a tied vote goes to the smallest label.
        """
        # classes_ is sorted and argmax takes the first of equal shares
        proba = self.predict_proba(X)
        return self.classes_[np.argmax(proba, axis=1)]

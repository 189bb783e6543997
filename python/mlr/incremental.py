"""Incremental learning: an eigenspace, or a model, with more samples added, without
relearning from the samples it was learned from.

``update(eigenspace, X)`` is the incremental SVD with a mean update (Ross, Lim, Lin and
Yang, "Incremental learning for robust visual tracking", 2008): with A = U S V^T the
kept part of the centred data of the t samples learned so far, and B the m new samples
with mean mu_B, the centred data of all t + m samples is, exactly,

    [A, B - mu_B 1^T, sqrt(t m / (t + m)) (mu_B - mu)]

so the SVD of [U S, B^] (B^ the last two blocks) gives the new eigenspace: B^ projected on
U, its rest orthonormalised (QR), and the SVD of a (k + m + 1)-column matrix. The total
variance is updated exactly, so what the model does not hold is known:

    discarded = total variance - sum of the kept eigenvalues.

The Gram of the kept part differs from the Gram of all the data by a positive
semi-definite matrix of that trace (the components left out, now and in every update
before), so by Weyl's inequality each kept eigenvalue is below the one relearning gives
by at most ``discarded``: the report's ``bound`` (relative to the smallest kept value).
It is tight when the eigenspace keeps nearly all of the variance, and loose when it
keeps a small share; the tests compare it with relearning.

``Model.add`` (python/mlr/model.py) updates a model this way with the samples of new
recordings and extends its memory index: the new samples are projected as the index
projects, the stored ones moved into the new eigenspace from their coordinates (their
own distance from the old eigenspace, which the index keeps, bounds what that misses).
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from mlr import _core


def update(
    eigenspace: _core.Eigenspace,
    X: np.ndarray,
    n_components: Optional[int] = None,
    *,
    retained_variance: Optional[float] = None,
    max_components: Optional[int] = None,
    return_report: bool = False,
) -> Union[_core.Eigenspace, Tuple[_core.Eigenspace, Dict[str, Any]]]:
    """The eigenspace of the samples it was learned from and the rows of X (m, d),
    uint8 or float32, computed from the eigenspace alone (see the module's docstring).

    n_components, retained_variance, max_components: how many components to keep, as in
    mlr.learn (default: as many as the eigenspace has, or fewer if the samples do not
    allow them). With return_report, also a dict: "method" ("incremental"), "added",
    "discarded_variance" and "bound", the certified relative error of the smallest kept
    eigenvalue against relearning from all the samples (0 when nothing was discarded;
    the stored float32 mean and components add about 1e-7 of their own).
    """
    if not isinstance(eigenspace, _core.Eigenspace):
        raise TypeError(f"update: expected an mlr.Eigenspace, got {type(eigenspace).__name__}")
    X = np.asarray(X)
    d = eigenspace.n_features
    if X.ndim != 2 or X.shape[1] != d or X.shape[0] < 1:
        raise ValueError(f"update: expected new samples (m, {d}) with m >= 1, got shape {X.shape}")
    if X.dtype not in (np.uint8, np.float32):
        raise ValueError(f"update: expected uint8 or float32 samples, got {X.dtype}")
    B = X.astype(np.float64)
    if not np.isfinite(B).all():
        raise ValueError("update: the new samples have values that are not finite")
    t, m = eigenspace.n_samples, B.shape[0]
    total = t + m
    U = eigenspace.components.T.astype(np.float64)  # d x k
    S = eigenspace.singular_values.astype(np.float64)
    mu = eigenspace.mean.astype(np.float64)
    mu_b = B.mean(axis=0)
    centred = (B - mu_b).T  # d x m
    shift = np.sqrt(t * m / total) * (mu_b - mu)
    extra = np.concatenate([centred, shift[:, None]], axis=1)  # d x (m + 1): B^
    variance = (eigenspace.total_variance + float(np.einsum("ij,ij->", centred, centred))
                + float(shift @ shift))
    P = U.T @ extra  # k x (m + 1)
    R = extra - U @ P
    R -= U @ (U.T @ R)  # once more: U's own rounding left in R
    Q, T = np.linalg.qr(R)  # d x r, r x (m + 1)
    k, r = U.shape[1], Q.shape[1]
    M = np.zeros((k + r, k + m + 1))
    M[:k, :k] = np.diag(S)
    M[:k, k:] = P
    M[k:, k:] = T
    W, sigma, _ = np.linalg.svd(M, full_matrices=False)
    keep = min(k + r, total - 1, d)
    components = np.concatenate([U, Q], axis=1) @ W[:, :keep]  # d x keep, orthonormal
    values = sigma[:keep] ** 2
    new_mean = mu + (m / total) * (mu_b - mu)
    if n_components is None and retained_variance is None:
        n_components = min(k, total - 1, d)
    # the single-machine rules (counts, caps, signs) through the Gram's second half: for
    # t <= d it takes the images phi v = components * sigma
    images = components * np.sqrt(values) if total <= d else components
    space = _core._eigenspace_from_gram(new_mean, images, values, variance, total, True,
                                        n_components=int(n_components or 0),
                                        retained_variance=float(retained_variance or 0.0),
                                        max_components=int(max_components or 0),
                                        preprocess=eigenspace.preprocess)
    discarded = max(variance - float(np.sum(space.eigenvalues)), 0.0)
    report = {"method": "incremental", "added": m, "discarded_variance": discarded,
              "bound": discarded / float(space.eigenvalues[-1]) if space.eigenvalues[-1] > 0 else float("inf")}
    return (space, report) if return_report else space


def moved_index(old: _core.Eigenspace, new: _core.Eigenspace, projections: np.ndarray,
                residuals: Optional[np.ndarray]) -> Tuple[np.ndarray, Optional[np.ndarray]]:
    """Stored samples' coordinates and distances in `new`, from those in `old`: each
    sample is taken as mu + U omega (plus its residual, orthogonal to U, whose share in
    the new components is not known: at most the residual itself)."""
    U = old.components.astype(np.float64)  # k x d
    V = new.components.astype(np.float64)  # k' x d
    delta = old.mean.astype(np.float64) - new.mean.astype(np.float64)
    w = projections.astype(np.float64)
    moved = w @ (V @ U.T).T + V @ delta
    out_residuals = None
    if residuals is not None:
        # |x - mu'|^2 = |omega|^2 + r^2 + |delta|^2 + 2 omega . U delta (r . delta taken as 0)
        norms = (np.einsum("ij,ij->i", w, w) + residuals.astype(np.float64) ** 2 + delta @ delta
                 + 2 * w @ (U @ delta))
        out_residuals = np.sqrt(np.maximum(norms - np.einsum("ij,ij->i", moved, moved), 0.0)).astype(np.float32)
    return moved.astype(np.float32), out_residuals


__all__ = ["update"]

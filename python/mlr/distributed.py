"""mlr.distributed: learning a model and searching it on a Dask cluster.

``learn(memory_or_paths, client)`` learns the same model as ``mlr.Model.learn``, its work
split across the cluster's workers, by the exact method (the Gram summed over the
cluster) or, for a smaller side above ``EXACT_SIDE_LIMIT`` (whose partial Grams would
not fit a worker), the randomized one (each block's products mapped over the cluster):

1. Each worker reads and preprocesses the recordings it is given, where they lie (the
   images are decoded there, never on the client), and keeps its rows in its memory.
2. The exactly centred Gram of the smaller side is summed over the workers with a tree
   reduction (``split_every`` partial sums at a time): for more samples than features
   (t > d), the d x d Gram of each partition of samples; otherwise the t x t Gram of
   each block of pixels (features), the rows rearranged into column blocks first.
   uint8 inputs give integer products, which float64 holds exactly (a product of two
   bytes is below 2^16, a block's sum below 2^53), and the centring is exact to one
   rounding, as on one machine; float inputs are centred block by block in float64.
3. The client finds the top eigenpairs (the single-machine solver and rules: counts,
   caps, signs); for the samples side each worker maps them back through its block of
   pixels.

   The randomized method instead takes a pass for the mean and the total variance, then
   runs the single-machine block Krylov iteration on the client with each block's
   product A U mapped over the pieces (pixel blocks, or partitions of samples): each
   worker reads its piece once a block and returns its share of A U (s x l, centred
   in float64 a slice of rows at a time), which a tree reduction sums. Nothing larger
   than s x l moves between machines, whatever t is; every kept eigenvalue is certified
   to ``tolerance`` by its residual, with the float64 products' and centring's rounding
   bounded and added.
4. Each worker projects its rows (the memory index), and the client assembles the model
   with the card, the outputs and provenance, as ``Model.learn`` does.

The client opens the memory's metadata (the recordings' journals: schema, numeric
channels, provenance), so every recording must be readable from the client and from
the workers under the same path: a shared file system, or the same folders on every
machine. ``workers={recording folder: worker address or addresses}`` keeps a
recording's reading on the machines that hold it.

``search(model, queries)`` is the recognizer's batch search as a Dask map over
partitions of the queries (rows), the model sent to each worker once.

On a real cluster the code is the same; only the client differs::

    from dask.distributed import Client
    client = Client("tcp://scheduler:8786")
    model = mlr.distributed.learn("/data/memory", client, resize=(30, 40))
    model.save("/data/model.mlr")

Needs ``dask[distributed]`` (``pip install mlr[distributed]``).
"""

from __future__ import annotations

import functools
import os
import time
import warnings
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from mlr import _core
from mlr.memory import Memory
from mlr.model import (DEFAULT_MAX_PIXELS, DEFAULT_WATCH_STEPS, DEFAULT_WATCH_THRESHOLD, InputSpec, Model, _plan,
                       _project_rows)

_PathLike = Union[str, "os.PathLike[str]"]

#: At most this many features in one block of pixels (samples side; by default the
#: features are split in at least two blocks a worker): a worker's t x t partial Gram
#: comes from t x block_features inputs.
MAX_BLOCK_FEATURES = 4096
#: method="auto" learns exactly while the smaller side min(t, d) is at most this (each
#: piece's partial Gram then takes at most 128 MiB), and by the randomized method above.
EXACT_SIDE_LIMIT = 4096
#: Bytes of float64 values a worker's task centres at a time (the randomized products).
_SLICE_BYTES = 32 << 20
#: At most this many rows in one partition of samples (the features side's partial
#: Grams, the projections; by default at least two partitions a worker).
MAX_PARTITION_ROWS = 8192


def _dask():
    try:
        import dask
        import dask.array as da
        from dask.distributed import Client
    except ImportError as e:  # pragma: no cover - the message is what a user without dask sees
        raise ImportError("mlr.distributed needs dask[distributed]: pip install 'mlr[distributed]'") from e
    return dask, da, Client


# --- what the workers run (module-level functions, so that they pickle by name) ---


def _read_rows(path: str, skip_damaged: bool, preprocess_json: str) -> np.ndarray:
    """One recording's input rows under the transform, read where the task runs."""
    memory = Memory.of([path], skip_damaged=skip_damaged)
    if memory.skipped:
        raise ValueError(f"mlr.distributed: cannot read {path} here: {'; '.join(memory.skipped)}")
    return np.ascontiguousarray(memory.inputs(_core.Preprocess.from_json(preprocess_json), cache=False))


def _feature_moments(x: np.ndarray) -> Tuple[int, np.ndarray, np.ndarray]:
    """A partition of samples' count, sums (d) and raw products (d x d), exact for uint8."""
    if x.dtype == np.uint8:
        f = x.astype(np.float64)
        return x.shape[0], x.sum(axis=0, dtype=np.int64), f.T @ f
    f = x.astype(np.float64)
    mean = f.mean(axis=0)
    c = f - mean
    return x.shape[0], mean, c.T @ c  # float: the mean and the centred products (Chan et al.)


def _combine_moments(parts: List[Tuple[int, np.ndarray, np.ndarray]], exact: bool):
    n, s, q = parts[0]
    s, q = s.copy(), q.copy()
    for n2, s2, q2 in parts[1:]:
        if exact:
            s += s2
            q += q2
        else:  # pairwise update of the mean and the centred products
            delta = s2 - s
            total = n + n2
            q += q2 + np.outer(delta, delta) * (n * n2 / total)
            s += delta * (n2 / total)
        n += n2
    return n, s, q


def _block_products(x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """A block of pixels (all t samples, b features): its sums (b) and its t x t Gram,
    raw for uint8 (exact integers in float64), centred by the block's own means for float."""
    f = x.astype(np.float64)
    if x.dtype == np.uint8:
        return x.sum(axis=0, dtype=np.int64), f @ f.T
    mean = f.mean(axis=0)
    c = f - mean
    return mean, c @ c.T


def _combine_blocks(parts: List[Tuple[np.ndarray, np.ndarray]]) -> Tuple[np.ndarray, np.ndarray]:
    """Blocks of pixels side by side, in order: their sums joined, their Grams added."""
    gram = parts[0][1].copy()
    for _, g in parts[1:]:
        gram += g
    return np.concatenate([s for s, _ in parts]), gram


def _slices(x: np.ndarray) -> List[slice]:
    """x's rows in slices of at most _SLICE_BYTES of float64 values."""
    rows = max(1, _SLICE_BYTES // (8 * max(x.shape[1], 1)))
    return [slice(i, min(i + rows, x.shape[0])) for i in range(0, x.shape[0], rows)]


def _block_images(x: np.ndarray, mean: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """The block's rows of phi v: (x - mean)^T V for the block's features (b x k)."""
    out = np.zeros((x.shape[1], vectors.shape[1]))
    for s in _slices(x):
        out += x[s].astype(np.float64).T @ vectors[s]
    return out - np.outer(mean, vectors.sum(axis=0))


def _piece_product(x: np.ndarray, mean: np.ndarray, u: np.ndarray, samples_side: bool) -> np.ndarray:
    """A piece's share of A u, the piece centred by the (global) mean of its features: a
    block of pixels (t x b) gives c (c^T u), a partition of samples (r x d) c^T (c u).
    Centred in float64 a slice of rows at a time (within _SLICE_BYTES), so that a task
    holds no float copy of its whole piece."""
    slices = _slices(x)
    if samples_side:  # w = c^T u (b x l), then c w (t x l)
        w = np.zeros((x.shape[1], u.shape[1]))
        for s in slices:
            w += (x[s].astype(np.float64) - mean).T @ u[s]
        out = np.empty((x.shape[0], u.shape[1]))
        for s in slices:
            out[s] = (x[s].astype(np.float64) - mean) @ w
        return out
    out = np.zeros((x.shape[1], u.shape[1]))
    for s in slices:
        c = x[s].astype(np.float64) - mean
        out += c.T @ (c @ u)
    return out


def _add(parts: List[np.ndarray]) -> np.ndarray:
    total = parts[0].copy()
    for part in parts[1:]:
        total += part
    return total


def _search_rows(x: np.ndarray, recognizer: _core.Recognizer, k: int, metric: str):
    indices, scores = recognizer.search(np.ascontiguousarray(x), k, metric)
    return np.asarray(indices, np.int64).reshape(x.shape[0], k), np.asarray(scores, np.float32).reshape(x.shape[0], k)


def _tree(delayed, leaves: list, combine: Callable[[list], Any], split_every: int):
    """Reduces delayed leaves split_every at a time, level by level, to one."""
    level = list(leaves)
    while len(level) > 1:
        level = [delayed(combine)(level[i:i + split_every]) for i in range(0, len(level), split_every)]
    return level[0]


# --- exact centring of uint8 Grams, to one rounding ---


def _centred_features_gram(t: int, sums: np.ndarray, products: np.ndarray) -> np.ndarray:
    """C = Q - S S^T / t for integer Q (products) and S (sums), exact to one rounding.
    With S = q t + r (0 <= r < t): S_i S_j / t = t q_i q_j + q_i r_j + r_i q_j + r_i r_j / t,
    every term an int64 (q <= 255) for t below 3e9; only r_i r_j mod t is divided."""
    q, r = np.divmod(sums.astype(np.int64), t)
    rr_whole, rr_rest = np.divmod(np.outer(r, r), t)
    whole = t * np.outer(q, q) + np.outer(q, r) + np.outer(r, q) + rr_whole
    return (np.rint(products).astype(np.int64) - whole).astype(np.float64) - rr_rest.astype(np.float64) / t


def _centred_samples_gram(t: int, gram: np.ndarray) -> np.ndarray:
    """K = H G H for the integer t x t Gram G (H the centring matrix), exact to one
    rounding: K_ij = G_ij - (r_i + r_j) / t + R / t^2 with r = G 1, R = 1^T r, the
    quotients taken exactly in integers and only the remainders divided."""
    g = np.rint(gram).astype(np.int64)
    r = g.sum(axis=1)
    q, e = np.divmod(r, t)
    big_r = int(sum(int(v) for v in r))  # may pass 2^63: Python's integers
    big_q, big_e = divmod(big_r, t * t)
    whole = g - q[:, None] - q[None, :] + np.int64(big_q)
    fraction = big_e / (t * t) - (e[:, None] + e[None, :]).astype(np.float64) / t
    return whole.astype(np.float64) + fraction


def _row_counts(memory: Memory) -> List[Tuple[str, int]]:
    """The recordings in the memory's order with their rows (as a worker will read them)."""
    out = []
    for recording in memory.recordings:
        rows = len(Memory.of([str(recording.path)], skip_damaged=memory.skip_damaged))
        out.append((str(recording.path), rows))
    if sum(rows for _, rows in out) != len(memory):
        raise RuntimeError("mlr.distributed: the recordings' rows changed while the memory was open")
    return out


def learn(
    memory_or_paths: Union[Memory, _PathLike, Sequence[_PathLike]],
    client,
    inputs: Optional[InputSpec] = None,
    outputs: Union[str, Sequence[str], None] = None,
    *,
    n_components: Optional[int] = None,
    retained_variance: Optional[float] = None,
    max_components: Optional[int] = None,
    resize: Optional[Tuple[int, int]] = None,
    max_pixels: Optional[int] = DEFAULT_MAX_PIXELS,
    crop=None,
    gray: bool = True,
    color: Optional[str] = None,
    normalize: bool = False,
    rule: str = "vote",
    novelty_threshold: Optional[float] = 3.0,
    watch=None,
    watch_threshold: float = DEFAULT_WATCH_THRESHOLD,
    watch_steps: int = DEFAULT_WATCH_STEPS,
    watch_clearance: float = float("inf"),
    seed: int = 0,
    method: str = "auto",
    tolerance: float = 1e-6,
    oversampling: int = 4,
    power_iterations: Optional[int] = None,
    block_features: Optional[int] = None,
    partition_rows: Optional[int] = None,
    split_every: int = 8,
    workers: Optional[Mapping[_PathLike, Union[str, Sequence[str]]]] = None,
) -> Model:
    """Learns a model from recordings on a Dask cluster (see the module's docstring).

    memory_or_paths: an mlr.Memory, its root folder, or a list of recording folders.
    client: a dask.distributed.Client. inputs, outputs, n_components, retained_variance,
    max_components, resize, max_pixels, crop, gray, color, normalize, rule,
    novelty_threshold, watch, watch_threshold, watch_steps, watch_clearance, seed: as in
    mlr.Model.learn. method: "exact" (the Gram of the smaller side summed over the
    cluster: min(t, d)^2 float64 values a piece), "randomized" (each block's products
    mapped over the cluster: s x l values a piece, certified to ``tolerance``, with
    ``oversampling`` and ``power_iterations`` as in mlr.learn), or "auto": exact while
    min(t, d) <= EXACT_SIDE_LIMIT, else randomized. block_features: features in one block of
    pixels (samples side; default: at least two blocks a worker, of at most
    MAX_BLOCK_FEATURES); partition_rows: rows in one partition of samples (default: at
    least two partitions a worker, of at most MAX_PARTITION_ROWS);
    split_every: partial sums added at each level of the tree reduction. workers:
    {recording folder: worker address(es)} to read a recording on the workers that hold it.

    Returns an mlr.Model equal to Model.learn(..., method="exact") on one machine to
    rounding (the randomized method: eigenvalues within their certified bounds, which
    card["learned"]["bound"] reports, and a warning where they could not be certified);
    its card records the cluster's share under learned["distributed"].
    """
    dask, da, Client = _dask()
    if not isinstance(client, Client):
        raise TypeError(f"mlr.distributed.learn: expected a dask.distributed.Client, got {type(client).__name__}")
    for name, value, low in (("block_features", block_features, 1), ("partition_rows", partition_rows, 1),
                             ("split_every", split_every, 2)):
        if value is None and name != "split_every":
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"mlr.distributed.learn: {name} must be an integer >= {low}, got {value!r}")
    if method not in ("auto", "exact", "randomized"):
        raise ValueError(f"mlr.distributed.learn: method must be 'auto', 'exact' or 'randomized', got {method!r}")
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not 0 < tolerance < 1:
        raise ValueError(f"mlr.distributed.learn: tolerance must be in (0, 1), got {tolerance!r}")
    for name, value, low in (("oversampling", oversampling, 0), ("power_iterations", power_iterations, 0)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < low):
            raise ValueError(f"mlr.distributed.learn: {name} must be an integer >= {low}, got {value!r}")
    started = time.perf_counter()
    if isinstance(memory_or_paths, Memory):
        memory = memory_or_paths
    elif isinstance(memory_or_paths, (str, os.PathLike)):
        memory = Memory.open(memory_or_paths)
    else:
        paths = [os.fspath(p) for p in memory_or_paths]
        if not paths:
            raise ValueError("mlr.distributed.learn: expected at least one recording folder, got none")
        memory = Memory.of(paths)
        if memory.skipped:
            raise ValueError(f"mlr.distributed.learn: not readable recordings: {'; '.join(memory.skipped)}")
    pinned = {os.path.realpath(os.fspath(k)): ([v] if isinstance(v, str) else list(v))
              for k, v in (workers or {}).items()}

    parts_of = _row_counts(memory) if memory.recordings else []
    delayed = dask.delayed

    def reader(path: str, preprocess: _core.Preprocess):
        # a task per recording, pinned where asked; its rows stay on the worker
        return client.submit(_read_rows, path, memory.skip_damaged, preprocess.to_json(),
                             workers=pinned.get(os.path.realpath(path)), pure=False)

    def matrix(preprocess: _core.Preprocess):
        dtype = np.float32 if memory._core.inputs_are_float(preprocess) else np.uint8
        d = preprocess.n_features
        blocks = [da.from_delayed(f, shape=(rows, d), dtype=dtype)
                  for f, (_, rows) in zip([reader(p, preprocess) for p, _ in parts_of], parts_of) if rows > 0]
        return da.concatenate(blocks, axis=0) if len(blocks) > 1 else blocks[0]

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    t_all = len(memory)
    rows_each = partition_rows or max(1, min(MAX_PARTITION_ROWS, -(-t_all // (2 * n_workers))))

    def variance_sum(preprocess: _core.Preprocess) -> float:
        # a fused image part's scale: the sum of its pixels' column variances, over the cluster
        x = matrix(preprocess).rechunk({0: rows_each, 1: -1})
        t = x.shape[0]
        leaves = [delayed(_column_moments)(b) for b in x.to_delayed().ravel()]
        n, s, q = client.compute(_tree(delayed, leaves, _combine_column_moments, split_every)).result()
        return float(q) / max(t - 1, 1)

    plan = _plan(memory, inputs, outputs, n_components=n_components, retained_variance=retained_variance,
                 max_components=max_components, resize=resize, max_pixels=max_pixels, crop=crop, gray=gray,
                 color=color, normalize=normalize, variance_sum=variance_sum, caller="mlr.distributed.learn")
    preprocess = plan.preprocess
    X = client.persist(matrix(preprocess))  # decoded once, where each recording is read
    t, d = X.shape
    if t < 2:
        raise ValueError(f"mlr.distributed.learn: expected at least 2 samples, got {t}")
    keep = {k: v for k, v in plan.keep.items() if v is not None}
    chosen = method if method != "auto" else ("exact" if min(t, d) <= EXACT_SIDE_LIMIT else "randomized")
    pieces_of = _Pieces(client, X, t, d, block_features or max(1, min(MAX_BLOCK_FEATURES, -(-d // (2 * n_workers)))),
                        rows_each, split_every, persist=chosen == "randomized")
    if chosen == "exact":
        values, components, mean, trace, learned = _exact(pieces_of, keep, seed)
    else:
        values, components, mean, trace, learned = _randomized(pieces_of, keep, seed, tolerance=tolerance,
                                                               oversampling=oversampling,
                                                               power_iterations=power_iterations)
    exact_gram = chosen == "exact" and (X.dtype == np.uint8 or t > d)
    eigenspace = _core._eigenspace_from_gram(mean, components, values, trace, t, exact_gram, preprocess=preprocess,
                                             **_rule(keep))
    del pieces_of  # the rearranged pieces leave the workers' memory before the index is built
    # the memory index: each partition of rows projected where it lies
    shared_space = client.scatter(eigenspace, broadcast=True)
    rows = X.rechunk({0: rows_each, 1: -1})
    indexed = client.gather(client.compute([delayed(_project_rows)(b, shared_space)
                                            for b in rows.to_delayed().ravel()]))
    projections = np.concatenate([p for p, _ in indexed], axis=0)
    residuals = np.concatenate([r for _, r in indexed], axis=0)
    del X
    if not learned["certified"]:
        warnings.warn(
            f"mlr.distributed.learn: the randomized method stopped at a certified relative eigenvalue error of "
            f"{learned['bound']:.2g} after {learned['blocks']} blocks, not the {tolerance:g} asked for",
            RuntimeWarning, stacklevel=2)
    extra = {"distributed": {"workers": n_workers, "side": "samples" if t <= d else "features",
                             "pieces": learned.pop("pieces"), "split_every": split_every}}
    return Model._assemble(plan, eigenspace, learned, chosen, started, projections=projections,
                           residuals=residuals, rule=rule, novelty_threshold=novelty_threshold, watch=watch,
                           watch_threshold=watch_threshold, watch_steps=watch_steps,
                           watch_clearance=watch_clearance, seed=seed, extra=extra)


class _Pieces:
    """The persisted inputs X (t x d) cut into the pieces each side's products read: the
    samples side (t <= d) into blocks of pixels (all samples, some features), the features
    side into partitions of samples (some rows, all features)."""

    def __init__(self, client, X, t: int, d: int, features_each: int, rows_each: int, split_every: int,
                 persist: bool):
        self.client, self.t, self.d, self.split_every = client, t, d, split_every
        self.samples_side = t <= d
        self.exact_inputs = X.dtype == np.uint8
        self.array = X.rechunk({0: -1, 1: features_each}) if self.samples_side else X.rechunk({0: rows_each, 1: -1})
        if persist:  # the randomized method reads its pieces once a block: rearranged once
            self.array = client.persist(self.array)
        self.leaves = self.array.to_delayed().ravel()
        self.offsets = np.cumsum([0, *self.array.chunks[1]]) if self.samples_side else None

    def __len__(self) -> int:
        return len(self.leaves)

    def reduce(self, function: Callable, combine: Callable, *args):
        """function(piece, *args) on every piece where it lies, summed by combine in a tree."""
        import dask

        leaves = [dask.delayed(function)(b, *args) for b in self.leaves]
        return self.client.compute(_tree(dask.delayed, leaves, combine, self.split_every)).result()

    def images(self, mean: np.ndarray, vectors: np.ndarray) -> np.ndarray:
        """phi V (d x k) for vectors on the samples side, each block's rows where it lies."""
        import dask

        shared = self.client.scatter(np.ascontiguousarray(vectors), broadcast=True)
        o = self.offsets
        return np.concatenate(self.client.gather(self.client.compute(
            [dask.delayed(_block_images)(b, mean[o[i]:o[i + 1]], shared) for i, b in enumerate(self.leaves)])), axis=0)


def _exact(pieces: _Pieces, keep: Dict[str, Any], seed: int):
    """The exact method: the centred Gram of the smaller side summed over the pieces."""
    t, d = pieces.t, pieces.d
    if pieces.samples_side:  # pixel blocks: each block holds every sample's share of its features
        sums, total = pieces.reduce(_block_products, _combine_blocks)
        if pieces.exact_inputs:
            mean = sums.astype(np.int64) / t
            gram = _centred_samples_gram(t, total)
        else:
            mean, gram = sums, total
    else:  # partitions of samples: each gives its d x d share
        n, s, q = pieces.reduce(_feature_moments, functools.partial(_combine_moments, exact=bool(pieces.exact_inputs)))
        if pieces.exact_inputs:
            mean = s / t
            gram = _centred_features_gram(t, s, q)
        else:
            mean, gram = s, q
    trace = float(np.trace(gram))
    values, vectors = _core._gram_eigenpairs(gram, trace, t, d, seed=seed, **_rule(keep))
    components = pieces.images(mean, vectors) if pieces.samples_side else vectors
    learned = {"method": "exact", "fell_back": False, "passes": 2 if pieces.samples_side else 1, "blocks": 0,
               "certified": True, "bound": 0.0, "pieces": len(pieces),
               "multiply_adds": float(min(t, d)) ** 2 * max(t, d) / 2 + (t * d * len(values) if pieces.samples_side
                                                                          else 0)}
    return values, components, mean, trace, learned


def _randomized(pieces: _Pieces, keep: Dict[str, Any], seed: int, *, tolerance: float, oversampling: int,
                power_iterations: Optional[int]):
    """The randomized method: a pass for the mean and the total variance, then the
    single-machine block Krylov iteration on the client, each block's A U a map over
    the pieces (and for the samples side a last pass mapping the vectors back)."""
    import dask

    t, d, client = pieces.t, pieces.d, pieces.client
    if pieces.samples_side:  # each block's column means, side by side, and its share of the variance
        parts = client.gather(client.compute([dask.delayed(_column_moments)(b) for b in pieces.leaves]))
        mean = np.concatenate([m for _, m, _ in parts])
        trace = float(sum(q for _, _, q in parts))
    else:
        _, mean, trace = pieces.reduce(_column_moments, _combine_column_moments)
    # the centred values the workers multiply, fl(x - mean), are within k eps |mean| (the
    # mean's rounding: k for each pairwise update on the way up the tree) plus eps |c| (the
    # subtraction's) of the exact ones, so their Gram within 2 |c| |E| + |E|^2 (Weyl)
    eps = np.finfo(np.float64).eps
    k = 4 + 2 * int(np.ceil(np.log2(len(pieces) + 1)))
    error = eps * (k * np.sqrt(t * float(mean @ mean)) + np.sqrt(trace))
    perturbation = 2 * np.sqrt(trace) * error + error ** 2
    o = pieces.offsets
    means = ([client.scatter(mean[o[i]:o[i + 1]]) for i in range(len(pieces))] if pieces.samples_side
             else [client.scatter(mean, broadcast=True)] * len(pieces))

    def apply(u: np.ndarray) -> np.ndarray:
        shared = client.scatter(np.ascontiguousarray(u), broadcast=True)
        leaves = [dask.delayed(_piece_product)(b, m, shared, pieces.samples_side) for b, m in zip(pieces.leaves, means)]
        return client.compute(_tree(dask.delayed, leaves, _add, pieces.split_every)).result()

    values, vectors, report = _core._gram_products_eigenpairs(
        apply, trace, t, d, oversampling=oversampling,
        power_iterations=-1 if power_iterations is None else power_iterations, tolerance=tolerance, seed=seed,
        perturbation=perturbation, **_rule(keep))
    components = pieces.images(mean, vectors) if pieces.samples_side else vectors
    learned = dict(report)
    learned["passes"] = 1 + report["passes"] + (1 if pieces.samples_side else 0)
    learned["multiply_adds"] = report["multiply_adds"] + (t * d * len(values) if pieces.samples_side else 0)
    learned["pieces"] = len(pieces)
    return values, components, mean, trace, learned


def _rule(keep: Dict[str, Any]) -> Dict[str, Any]:
    """Model.learn's rule as the binding's arguments (0: not given)."""
    return {"n_components": int(keep.get("n_components") or 0),
            "retained_variance": float(keep.get("retained_variance") or 0.0),
            "max_components": int(keep.get("max_components") or 0)}


def _column_moments(x: np.ndarray) -> Tuple[int, np.ndarray, float]:
    """A partition's count, column means and sum of squared deviations from them."""
    mean = x.mean(axis=0, dtype=np.float64)
    q = 0.0
    for s in _slices(x):
        c = x[s].astype(np.float64) - mean
        q += float(np.einsum("ij,ij->", c, c))
    return x.shape[0], mean, q


def _combine_column_moments(parts):
    n, mean, q = parts[0]
    mean = mean.copy()
    for n2, mean2, q2 in parts[1:]:
        delta = mean2 - mean
        total = n + n2
        q += q2 + float(delta @ delta) * (n * n2 / total)
        mean += delta * (n2 / total)
        n = total
    return n, mean, q


def search(model: Union[Model, _core.Recognizer], queries, k: int = 1, metric: str = "msd",
           partition_rows: int = MAX_PARTITION_ROWS):
    """The recognizer's batch search over a Dask array of raw queries (m, d), uint8 or
    float32 (a numpy array is split into partitions of ``partition_rows`` rows): a map
    over partitions of rows, the recognizer sent to each worker once. Returns lazy
    (indices int64, scores float32) Dask arrays (m, k), as Recognizer.search gives them:
    call ``dask.compute(indices, scores)`` for numpy arrays."""
    dask, da, _ = _dask()
    recognizer = model.recognizer if isinstance(model, Model) else model
    if not isinstance(recognizer, _core.Recognizer):
        raise TypeError(f"mlr.distributed.search: expected an mlr.Model or Recognizer, got {type(model).__name__}")
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= len(recognizer):
        raise ValueError(f"mlr.distributed.search: k must be in [1, {len(recognizer)}], got {k!r}")
    if not isinstance(queries, da.Array):
        queries = da.from_array(np.asarray(queries), chunks=(partition_rows, -1))
    d = recognizer.eigenspace.n_features
    if queries.ndim != 2 or queries.shape[1] != d:
        raise ValueError(f"mlr.distributed.search: expected queries (m, {d}), got shape {queries.shape}")
    queries = queries.rechunk({1: -1})
    shared = dask.delayed(recognizer, pure=True, traverse=False)
    found = [dask.delayed(_search_rows, nout=2)(b, shared, k, metric) for b in queries.to_delayed().ravel()]
    sizes = queries.chunks[0]
    indices = da.concatenate([da.from_delayed(f[0], shape=(m, k), dtype=np.int64) for f, m in zip(found, sizes)])
    scores = da.concatenate([da.from_delayed(f[1], shape=(m, k), dtype=np.float32) for f, m in zip(found, sizes)])
    return indices, scores


__all__ = ["learn", "search", "EXACT_SIDE_LIMIT", "MAX_BLOCK_FEATURES", "MAX_PARTITION_ROWS"]

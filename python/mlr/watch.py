"""The watch: what the recognised memory says other sensors should read now.

A model learned from the camera recognises where it is; the memory also holds what the
infra-red rangers read there. When they read something else now (an obstacle nearer
than the memory says, a place mistaken for another), the situation is not the one
recognised, whatever the camera's eigenspace says: the policy stops. The reference of
each watched value is the discrepancy the memory itself shows: every stored sample
(at most ``MAX_REFERENCE_QUERIES`` of them, drawn with a fixed seed) is matched by the
nearest stored sample of another recording (msd in the eigenspace; with one recording,
one more than ``SAME_RECORDING_GAP`` samples away), and the reference is the 99th
percentile of |value - matched value|, floored at 1e-3 of the value's spread (and
1e-6), so that a value that never varied still has one. A policy stops once the
largest discrepancy has been above the threshold for ``steps`` queries in a row: a
ranger that reads off once (a corner, an upright) is a glitch, an obstacle stays. With
a finite clearance it stops only once the value furthest off also reads below it: the
rangers see a box 4 m ahead, and the forklift need not stop there, only when it is near
(as a safety scanner's protective field, with the watch saying what is unexpected). The
watch is measured on the forklift's changed halls in docs/experiments.md.
"""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

from mlr import _core

MAX_REFERENCE_QUERIES = 5000
SAME_RECORDING_GAP = 50  # samples: 5 s at 10 Hz
BLOCK = 1024
# chosen on the route's changed halls (docs/experiments.md): 10 references, 2 steps in a row
DEFAULT_THRESHOLD = 10.0
DEFAULT_STEPS = 2


def _recording_ids(provenance) -> Tuple[np.ndarray, np.ndarray]:
    names, ids, index = {}, [], []
    for p in provenance:
        ids.append(names.setdefault(p.recording, len(names)))
        index.append(p.index)
    return np.asarray(ids), np.asarray(index)


def other_recording_matches(projections: np.ndarray, provenance, queries: np.ndarray) -> np.ndarray:
    """For each query sample, the nearest stored sample (Euclidean, in the eigenspace)
    of another recording; with a single recording, one more than SAME_RECORDING_GAP
    samples away. -1 where there is none."""
    P = np.asarray(projections, np.float32)
    ids, index = _recording_ids(provenance)
    single = len(np.unique(ids)) < 2
    norms = (P.astype(np.float64) ** 2).sum(1)
    out = np.full(len(queries), -1, np.int64)
    for start in range(0, len(queries), BLOCK):
        q = queries[start:start + BLOCK]
        d = norms[q][:, None] + norms[None, :] - 2.0 * (P[q].astype(np.float64) @ P.T.astype(np.float64))
        if single:
            d[np.abs(index[q][:, None] - index[None, :]) <= SAME_RECORDING_GAP] = np.inf
        else:
            d[ids[q][:, None] == ids[None, :]] = np.inf
        best = d.argmin(1)
        out[start:start + BLOCK] = np.where(np.isfinite(d[np.arange(len(q)), best]), best, -1)
    return out


def build_watch(values: np.ndarray, channels: Sequence[Tuple[str, int]], projections: np.ndarray, provenance,
                threshold: float = DEFAULT_THRESHOLD, steps: int = DEFAULT_STEPS, seed: int = 0,
                clearance: float = float("inf")) -> _core.Watch:
    """The watch of stored values (N, K) of the channels [(name, size), ...], with the
    references measured against the stored samples' matches in other recordings; a
    policy stops after ``steps`` queries in a row above ``threshold`` references, once
    the value furthest off reads below ``clearance``."""
    values = np.asarray(values, np.float32).reshape(len(values), -1)
    n = len(values)
    rng = np.random.default_rng(seed)
    queries = np.sort(rng.choice(n, MAX_REFERENCE_QUERIES, replace=False)) if n > MAX_REFERENCE_QUERIES else np.arange(n)
    matches = other_recording_matches(projections, provenance, queries)
    found = matches >= 0
    spread = values.astype(np.float64).std(0)
    floor = np.maximum(1e-3 * spread, 1e-6)
    if found.any():
        discrepancy = np.abs(values[queries[found]].astype(np.float64) - values[matches[found]])
        reference = np.maximum(np.percentile(discrepancy, 99, axis=0), floor)
    else:  # nothing to match against: the spread stands in
        reference = np.maximum(spread, floor)
    return _core.Watch([(str(c), int(k)) for c, k in channels], values, reference.astype(np.float32), float(threshold),
                       int(steps), float(clearance))


def watched_channels(spec, schema, outputs: List[str]) -> List[Tuple[str, int]]:
    """The channels Model.learn's watch= names (a name, a comma-separated list or a
    list), checked against the recordings: numeric, not the outputs."""
    names = [spec] if isinstance(spec, str) else list(spec)
    names = [n.strip() for name in names for n in str(name).split(",") if n.strip()]
    if not names:
        raise ValueError("Model.learn: watch= names no channel")
    out = []
    for name in names:
        try:
            channel = schema.channel(name)
        except ValueError as e:
            raise ValueError(f"Model.learn: watch {e}") from None
        if channel.kind == "image":
            raise ValueError(f"Model.learn: watch {name!r} is an image; the watch compares numeric channels")
        if name in outputs:
            raise ValueError(f"Model.learn: watch {name!r} is an output; it cannot be watched")
        if any(n == name for n, _ in out):
            raise ValueError(f"Model.learn: watch names {name!r} twice")
        out.append((name, int(channel.size)))
    return out

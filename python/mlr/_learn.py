"""mlr.learn: the eigenspace of recorded inputs (the paper's Learning)."""

from __future__ import annotations

import functools
import mmap
import numbers
import os
import re
import warnings
from typing import Any, Callable, Dict, Optional, Tuple, Union

import numpy as np

from mlr import _core
from mlr._progress import ProgressBar

_METHODS = ("auto", "exact", "randomized")


def learn(
    X: np.ndarray,
    n_components: Optional[int] = None,
    retained_variance: Optional[float] = None,
    method: str = "auto",
    max_components: Optional[int] = None,
    *,
    oversampling: int = 4,
    power_iterations: Optional[int] = None,
    tolerance: float = 1e-6,
    seed: int = 0,
    preprocess: Optional[_core.Preprocess] = None,
    progress: Union[bool, Callable[[float], None]] = False,
    return_report: bool = False,
    memory_limit: Union[int, str, None] = None,
) -> Union[_core.Eigenspace, Tuple[_core.Eigenspace, Dict[str, Any]]]:
    """Learn the eigenspace of t samples.

    Parameters
    ----------
    X : numpy.ndarray, shape (t, d), dtype uint8 or float32, or a path
        One sample per row: the same bytes as the paper's column-major d x t
        matrix, read in place. Rows may be any distance apart (a slice of a
        larger array is not copied); rows whose own values are not contiguous
        are copied first. The path of a .npy file of uint8 (t, d) in C order
        learns out of core (see memory_limit), never mapping the file.
    n_components : int, optional
        Components to keep, in [1, min(t - 1, d)].
    retained_variance : float, optional
        Keep the fewest components whose eigenvalues sum to at least this
        fraction (0, 1] of the total variance. With neither argument, 0.95.
    max_components : int, optional
        With retained_variance (or its default): keep at most this many
        components, whichever limit is reached first (the paper's rule). A cap
        above min(t - 1, d) is that bound. Not with n_components.
    method : {"auto", "exact", "randomized"}
        "exact" builds the Gram matrix of the smaller side of X (exactly
        centred; for uint8 in integer arithmetic), finds its top eigenpairs and
        maps them back; its cost is about min(t, d)**2 * max(t, d) / 2
        multiply-adds. "randomized" is block Krylov iteration: each block of l
        columns (the components wanted plus `oversampling`) costs two passes
        over the data, 3 * t * d * l multiply-adds (for uint8, exact integer
        products), with memory O((t + d) * l); blocks are added until every
        kept eigenvalue is certified to `tolerance`. "auto" predicts both costs
        and, for uint8 data on an AVX2 (or scalar) CPU where the randomized one
        is below half the exact one, tries it within that budget, falling back
        to exact if it is not certified by then; otherwise exact while
        min(t, d) <= 20000.
    oversampling : int
        Randomized: columns of a block beyond the components wanted.
    power_iterations : int, optional
        Randomized: stop after this many blocks beyond the first, certified or
        not. By default blocks are added until certified.
    tolerance : float
        Randomized: the relative eigenvalue error to certify, in (0, 1). For
        each kept eigenvalue its residual bounds |lambda - value| (Kato-Temple
        where the next value is separated, else Bauer-Fike), the products'
        rounding included. Below what that rounding allows, it stops
        uncertified and warns. The certificate assumes the space found every
        eigenvalue above the kept ones (a random start misses one only when it
        repeats more times than a block has columns).
    seed : int
        Seed of the random start vectors; results are reproducible.
    preprocess : mlr.Preprocess, optional
        The transform that produced the rows of X, saved with the model.
    progress : bool or callable
        True shows a progress bar on stderr; a callable receives the fraction
        done (it may raise to cancel). Ctrl-C cancels in any case.
    memory_limit : int or str, optional
        Bytes of working memory learning may take beyond the data and the
        model ("1GB", "512 MiB" or a number). For X memory-mapped from a file
        (np.load(path, mmap_mode="r"), which is what Memory.inputs returns from
        its cache, or np.memmap) of uint8, learning is **out of core**: the
        file is read a chunk at a time within the limit, never through the
        mapping, so data larger than RAM learns in bounded memory (randomized;
        each product one pass over the file; the same model as in memory). For
        data in memory it bounds the randomized method's space. None: no bound.
    return_report : bool
        Also return what learning did: a dict with "method" (the one that
        produced the model), "fell_back" (auto's randomized try was not
        certified in its budget), "passes" (over the data), "blocks",
        "certified", "bound" (the largest certified relative eigenvalue
        error; 0 for exact) and "multiply_adds" (of the passes over the data).

    Returns
    -------
    mlr.Eigenspace, or (mlr.Eigenspace, dict) with return_report

    Raises
    ------
    ValueError
        Naming expected and actual values: X empty or with fewer than 2 rows,
        wrong ndim or dtype, n_components out of range, retained_variance
        outside (0, 1], both given, tolerance outside (0, 1), NaN or Inf
        values, zero variance.
    """
    if n_components is not None and retained_variance is not None:
        raise ValueError(
            f"learn: give n_components or retained_variance, not both (got {n_components!r} "
            f"and {retained_variance!r})"
        )
    if n_components is not None:
        if isinstance(n_components, bool) or not isinstance(n_components, numbers.Integral):
            raise TypeError(f"learn: n_components must be an integer, got {n_components!r}")
        if n_components < 1:
            raise ValueError(f"learn: n_components must be >= 1, got {n_components}")
    if max_components is not None:
        if n_components is not None:
            raise ValueError(f"learn: max_components caps a retained_variance rule; give it without "
                             f"n_components (got {n_components!r} and {max_components!r})")
        if isinstance(max_components, bool) or not isinstance(max_components, numbers.Integral):
            raise TypeError(f"learn: max_components must be an integer, got {max_components!r}")
        if max_components < 1:
            raise ValueError(f"learn: max_components must be >= 1, got {max_components}")
    if retained_variance is not None:
        if isinstance(retained_variance, bool) or not isinstance(retained_variance, numbers.Real):
            raise TypeError(f"learn: retained_variance must be a number, got {retained_variance!r}")
        if not 0 < retained_variance <= 1:
            raise ValueError(f"learn: retained_variance must be in (0, 1], got {retained_variance}")
    if method not in _METHODS:
        raise ValueError(f"learn: method must be one of {_METHODS}, got {method!r}")
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real):
        raise TypeError(f"learn: tolerance must be a number, got {tolerance!r}")
    if not 0 < tolerance < 1:
        raise ValueError(f"learn: tolerance must be in (0, 1), got {tolerance}")
    if power_iterations is not None and power_iterations < 0:
        raise ValueError(f"learn: power_iterations must be >= 0, got {power_iterations}")
    limit = parse_bytes(memory_limit, "learn: memory_limit") if memory_limit is not None else 0
    if isinstance(X, (str, os.PathLike)):
        X = _npy_view(X)  # a header-only view: the file itself is read a chunk at a time
        stored = (X.path, X.offset)
    elif not isinstance(X, np.ndarray):
        raise TypeError(f"learn: X must be a numpy array or the path of a .npy file, got {type(X).__name__}")
    else:
        stored = file_layout(X) if memory_limit is not None else None
    bar = None
    callback = None
    if progress is True:
        bar = ProgressBar("learning")
        callback = bar.update
    elif callable(progress):
        callback = progress
    try:
        if stored is not None:
            path, offset = stored
            run = functools.partial(_core.learn_file, path, offset, X.shape[0], X.shape[1])
        else:
            run = functools.partial(_core.learn, X)
        space, report = run(
            n_components=int(n_components or 0),
            retained_variance=float(retained_variance or 0.0),
            max_components=int(max_components or 0),
            method=method,
            oversampling=int(oversampling),
            power_iterations=-1 if power_iterations is None else int(power_iterations),
            tolerance=float(tolerance),
            seed=int(seed),
            preprocess=preprocess,
            progress=callback,
            report=True,
            memory_limit=limit,
        )
    finally:
        if bar is not None:
            bar.close()
    if not report["certified"]:
        warnings.warn(
            f"learn: the randomized method stopped at a certified relative eigenvalue error of "
            f"{report['bound']:.2g} after {report['blocks']} blocks, not the {tolerance:g} asked for",
            RuntimeWarning,
            stacklevel=2,
        )
    return (space, report) if return_report else space


_UNITS = {"": 1, "B": 1, "KB": 10**3, "MB": 10**6, "GB": 10**9, "TB": 10**12,
          "KIB": 2**10, "MIB": 2**20, "GIB": 2**30, "TIB": 2**40}


def parse_bytes(value: Union[int, str], what: str) -> int:
    """A size in bytes: an integer, or a number with a unit ("1GB", "512 MiB")."""
    if isinstance(value, bool):
        raise TypeError(f"{what}: expected bytes (an integer or a text like '1GB'), got {value!r}")
    if isinstance(value, numbers.Integral):
        out = int(value)
    elif isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([A-Za-z]*)\s*", value)
        unit = match.group(2).upper() if match else None
        if not match or unit not in _UNITS:
            raise ValueError(f"{what}: expected a size like '1GB', '512MiB' or '1000000', got {value!r}")
        out = int(float(match.group(1)) * _UNITS[unit])
    else:
        raise TypeError(f"{what}: expected bytes (an integer or a text like '1GB'), got {type(value).__name__}")
    if out < 1:
        raise ValueError(f"{what}: expected at least 1 byte, got {value!r}")
    return out


def file_layout(X: np.ndarray) -> Optional[Tuple[str, int]]:
    """Where a memory-mapped uint8 X (rows contiguous, one after another) lies in its
    file: (path, byte offset of X[0, 0]); None for an array in memory."""
    if not isinstance(X, np.memmap) or X.dtype != np.uint8 or X.ndim != 2 or not X.flags.c_contiguous:
        return None
    mapping = getattr(X, "_mmap", None)
    if not isinstance(mapping, mmap.mmap) or not X.filename:
        return None
    # np.memmap maps from its offset rounded down to the allocation granularity
    start = X.offset - X.offset % mmap.ALLOCATIONGRANULARITY
    base = np.frombuffer(mapping, np.uint8).ctypes.data
    return os.fspath(X.filename), int(start + (X.ctypes.data - base))


class _NpyFile:
    """What learning needs of a .npy file without reading its data: path, data offset,
    shape and dtype."""

    def __init__(self, path: str, offset: int, shape: Tuple[int, int]):
        self.path, self.offset, self.shape = path, offset, shape
        self.dtype = np.dtype(np.uint8)


def npy_header(path: str) -> Tuple[Tuple[int, ...], bool, np.dtype, int, int]:
    """A .npy file's shape, Fortran order, dtype, data offset and file size, from its
    header alone. Raises OSError, and ValueError for what is not a .npy header."""
    with open(path, "rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        return tuple(shape), bool(fortran), dtype, f.tell(), os.fstat(f.fileno()).st_size


def _npy_view(path: Union[str, "os.PathLike[str]"]) -> _NpyFile:
    path = os.fspath(path)
    try:
        shape, fortran, dtype, offset, size = npy_header(path)
    except OSError as e:
        raise OSError(f"learn: cannot read {path}: {e.strerror or e}") from None
    except ValueError as e:
        raise ValueError(f"learn: {path} is not a .npy file: {e}") from None
    if dtype != np.uint8 or len(shape) != 2 or fortran:
        raise ValueError(f"learn: out of core learning reads uint8 samples (t, d) in C order; {path} holds "
                         f"{dtype} {shape}{' in Fortran order' if fortran else ''}")
    if size < offset + shape[0] * shape[1]:
        raise ValueError(f"learn: {path} is cut short: {size} bytes, expected {offset + shape[0] * shape[1]}")
    return _NpyFile(path, offset, (int(shape[0]), int(shape[1])))


"""Shared fixtures: seeded data, every CPU kernel level this machine runs, and the two
command-line programs (mlr, mlr-recognize) run as a user runs them."""

import os
import shutil
import subprocess
import sys

# scikit-learn runs its array-API input checks only where SciPy's array API is switched on,
# which must happen before SciPy is first imported (otherwise test_sklearn skips them)
os.environ.setdefault("SCIPY_ARRAY_API", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mlr import _core  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(params=_core.supported_isas())
def isa(request):
    """Runs a test once per kernel level (scalar, avx2, avx512, amx as available)."""
    _core.set_max_isa(request.param)
    yield request.param
    _core.set_max_isa("amx")


@pytest.fixture(scope="session")
def mlr_cli():
    """Runs the mlr command, `python -m mlr ARGS...` (each str()-ed), and returns the
    completed process, text out. With check=True (the default) a non-zero exit fails the
    test with the command's output; check=False leaves the exit status to the test."""

    def run(*args, check=True):
        command = [sys.executable, "-m", "mlr", *map(str, args)]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if check and result.returncode != 0:
            pytest.fail(f"mlr {' '.join(map(str, args))} failed:\n{result.stdout}\n{result.stderr}")
        return result

    return run


@pytest.fixture(scope="session")
def mlr_recognize():
    """Runs the standalone mlr-recognize binary on PATH with ARGS (each str()-ed), stdin
    bytes and env as given, and returns the completed process, bytes out; the exit status
    is the test's to check."""
    binary = shutil.which("mlr-recognize")
    assert binary is not None, "pip install . puts mlr-recognize on PATH"

    def run(*args, stdin=None, env=None):
        return subprocess.run([binary, *map(str, args)], input=stdin, env=env, capture_output=True, check=False)

    return run


def centred_svd(X):
    """The oracle: numpy float64 SVD of the centred (t, d) matrix."""
    A = np.asarray(X, dtype=np.float64)
    mean = A.mean(axis=0)
    _, s, vt = np.linalg.svd(A - mean, full_matrices=False)
    return mean, s, vt


def principal_angle(a, b):
    """Largest principal angle (radians) between the row spaces of a and b."""
    qa, _ = np.linalg.qr(np.asarray(a, np.float64).T)
    qb, _ = np.linalg.qr(np.asarray(b, np.float64).T)
    s = np.linalg.svd(qa.T @ qb, compute_uv=False)
    return float(np.arccos(np.clip(s.min(), -1.0, 1.0)))


def structured(rng, t, d, rank=12, noise=2.0, dtype=np.uint8):
    """Image-like data: a low-rank part with a decaying spectrum plus noise."""
    scales = np.geomspace(60.0, 3.0, rank)
    A = rng.standard_normal((t, rank)) @ (rng.standard_normal((rank, d)) * scales[:, None])
    A = 128 + A / np.sqrt(rank) + rng.normal(0, noise, (t, d))
    if dtype == np.uint8:
        return np.clip(np.rint(A), 0, 255).astype(np.uint8)
    return A.astype(np.float32)

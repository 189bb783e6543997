"""Learning reads the data in place: no hidden copy of the (t, d) matrix.

Each check runs in a fresh interpreter and compares its peak resident memory
with the input's size (a float copy alone would add 4x the uint8 input).
"""

import json
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent(
    """
    import json, resource, sys
    import numpy as np
    import mlr
    t, d, dtype, method = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
    rng = np.random.default_rng(0)
    X = np.empty((t, d), dtype)
    for i in range(t):
        X[i] = rng.integers(0, 255, d).astype(dtype)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    e = mlr.learn(X, n_components=5, method=method)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"input": X.nbytes, "before": before, "after": after}))
    """
)


@pytest.mark.parametrize(
    "t, d, dtype, method",
    [(400, 250_000, "uint8", "exact"), (100, 250_000, "float32", "exact"), (400, 250_000, "uint8", "randomized")],
)
def test_learning_adds_little_beyond_the_input(t, d, dtype, method):
    out = subprocess.run([sys.executable, "-c", CHILD, str(t), str(d), dtype, method],
                         capture_output=True, text=True, check=True)
    r = json.loads(out.stdout)
    extra = r["after"] - r["before"]
    # beyond the input: O(t^2) Gram buffers, O(d n) results; never a copy of X
    allowed = 0.5 * r["input"] + 16 * t * t + 64 * d * 8 + (32 << 20)
    assert extra <= allowed, f"learning added {extra / 1e6:.1f} MB for a {r['input'] / 1e6:.1f} MB input"

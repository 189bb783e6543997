"""The committed type stub, python/mlr/_core.pyi, is what scripts/make_stub.py writes from
mlr._core as built now: a binding added or changed without rerunning the script fails here."""

import difflib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "mlr" / "_core.pyi"


def make_stub(output, hash_seed):
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    command = [sys.executable, str(ROOT / "scripts" / "make_stub.py"), "--output", str(output)]
    result = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    assert result.returncode == 0, f"scripts/make_stub.py failed:\n{result.stdout}{result.stderr}"
    return output.read_text()


@pytest.mark.skipif(sys.version_info < (3, 10), reason="pybind11-stubgen 3 needs Python 3.10")
def test_committed_stub_is_the_built_modules(tmp_path):
    # two runs, the second with another hash seed: set and dict order must not leak in
    fresh = make_stub(tmp_path / "first" / "_core.pyi", 0)
    assert make_stub(tmp_path / "second" / "_core.pyi", 1) == fresh, "scripts/make_stub.py is not deterministic"
    committed = STUB.read_text()
    if committed != fresh:
        diff = "".join(difflib.unified_diff(committed.splitlines(keepends=True), fresh.splitlines(keepends=True),
                                            "python/mlr/_core.pyi (committed)", "from the built mlr._core", n=1))
        if len(diff) > 8000:
            diff = diff[:8000] + "\n... (diff cut)\n"
        pytest.fail("python/mlr/_core.pyi differs from the stub of the built mlr._core: "
                    f"run `python scripts/make_stub.py` and commit the result\n{diff}", pytrace=False)

#!/usr/bin/env python3
"""Writes python/mlr/_core.pyi, the type stubs of the compiled core, from mlr._core as this
Python imports it: pybind11-stubgen's stubs, with this project's header on top.

    python scripts/make_stub.py               # after a build that changed a binding
    python scripts/make_stub.py -o FILE.pyi   # somewhere else (tests/python/test_stub.py)

The output depends only on the module (and the pybind11-stubgen version, pinned in the
test extra): names come sorted, no paths or addresses are written. A stub is one file, so
each submodule of mlr._core (mlr._core.sim, the forklift simulation) is typed as Any.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
STUB = REPO / "python" / "mlr" / "_core.pyi"
MODULE = "mlr._core"

HEADER = """Type stubs of mlr._core, the compiled core (use the mlr package instead). Written by
scripts/make_stub.py (pybind11-stubgen) from the built module: rerun it, do not edit this."""


def generate() -> str:
    """The stub text of MODULE as imported now; raises RuntimeError with pybind11-stubgen's
    messages when it cannot write one (an unbound C++ type in a signature, say)."""
    with tempfile.TemporaryDirectory(prefix="mlr-stub-") as tmp:
        # --exit-code: an invalid expression in a signature is an error, not a silent "..."
        command = [sys.executable, "-m", "pybind11_stubgen", MODULE, "-o", tmp, "--exit-code"]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            if "No module named pybind11_stubgen" in result.stderr:
                raise RuntimeError(
                    "make_stub: pybind11-stubgen is not installed (pip install '.[test]')"
                )
            raise RuntimeError(
                f"make_stub: pybind11-stubgen failed on {MODULE} (exit {result.returncode}):\n"
                f"{result.stdout}{result.stderr}"
            )
        # a module with submodules comes as a package: mlr/_core/__init__.pyi, sim.pyi, ...
        package = Path(tmp, *MODULE.split("."))
        if package.is_dir():
            text = (package / "__init__.pyi").read_text()
            submodules = sorted(p.stem for p in package.glob("*.pyi") if p.stem != "__init__")
        else:
            text = package.with_suffix(".pyi").read_text()
            submodules = []
    return with_header(typed_as_any(text, submodules), submodules)


def typed_as_any(text: str, submodules: list) -> str:
    """The stub with each submodule's `from . import NAME` replaced by `NAME: typing.Any`."""
    for name in submodules:
        line = f"from . import {name}\n"
        if line not in text:
            raise RuntimeError(f"make_stub: expected {line.strip()!r} in pybind11-stubgen's stub")
        text = text.replace(line, "", 1)
    if submodules:
        if not re.search(r"^import typing$", text, re.MULTILINE):
            text = text.replace("from __future__ import annotations\n",
                                "from __future__ import annotations\nimport typing\n", 1)
        text = text.rstrip("\n") + "\n" + "".join(f"{name}: typing.Any\n" for name in submodules)
    return text


def with_header(text: str, submodules: list) -> str:
    """The stub with its module docstring (the C++ module's) replaced by HEADER, which names
    the submodules typed as Any."""
    if text.startswith('"""'):
        end = text.index('"""', 3) + 3
        text = text[end:].lstrip("\n")
    header = HEADER
    if submodules:
        names = ", ".join(f"{MODULE}.{name}" for name in submodules)
        header += f"\nSubmodules ({names}) are typed as Any here: a stub is one file."
    return f'"""{header}"""\n' + text


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=STUB,
                        help="where to write the stub (default python/mlr/_core.pyi)")
    args = parser.parse_args(argv)
    try:
        text = generate()
    except RuntimeError as error:
        print(error, file=sys.stderr)
        return 1
    args.output.parent.mkdir(parents=True, exist_ok=True)
    unchanged = args.output.is_file() and args.output.read_text() == text
    args.output.write_text(text)
    print(f"make_stub: {'unchanged' if unchanged else 'wrote'} {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

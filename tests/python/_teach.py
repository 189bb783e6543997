"""Starts `mlr teach` for the tests (loopback, a free port, stopping by itself when no
page is open) and opens Debian's chromium on it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mlr.teach.launch import TeachProcess, open_chromium


TeachServer = TeachProcess


def chromium():
    """A headless chromium; a missing browser fails the test (scripts/install.sh installs it)."""
    try:
        return open_chromium()
    except RuntimeError as e:
        pytest.fail(str(e))


def screenshot_dir(default: Path) -> Path:
    """Where the tests save their screenshots: $MLR_SCREENSHOTS, else `default`."""
    path = Path(os.environ.get("MLR_SCREENSHOTS") or default)
    path.mkdir(parents=True, exist_ok=True)
    return path

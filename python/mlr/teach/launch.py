"""Runs `mlr teach` as a child process and hands back its address: for notebooks,
scripts, the tests and the responsiveness benchmark, which want a station they can stop."""

from __future__ import annotations

import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional, Union

_PathLike = Union[str, "os.PathLike[str]"]


class TeachProcess:
    """`mlr teach MEMORY ARGS...` on loopback and a free port, stopping by itself once no
    page has been open for ``idle_exit`` seconds. ``url`` is the page, ``ws_url`` its
    WebSocket. stop() interrupts it like Ctrl-C and returns what it wrote to stderr.
    Raises RuntimeError (with that stderr) if it exits before it listens."""

    def __init__(self, memory: _PathLike, *args: str, idle_exit: float = 20.0, timeout: float = 60.0) -> None:
        self.memory = Path(memory)
        # stderr goes to a file: a pipe nobody reads would stall the server once full
        self._stderr = tempfile.TemporaryFile(mode="w+")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "mlr", "teach", str(memory), "--port", "0", "--idle-exit", str(idle_exit), *args],
            stdout=subprocess.PIPE, stderr=self._stderr, text=True)
        self.url: Optional[str] = None
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            while self.url is None and time.monotonic() < deadline:
                if not selector.select(timeout=max(0.0, deadline - time.monotonic())):
                    continue
                line = self.process.stdout.readline()
                if not line:
                    break
                match = re.search(r"(http://\S+)", line)
                if match:
                    self.url = match.group(1)
        if self.url is None:
            self.process.kill()
            self.process.wait()
            raise RuntimeError(f"mlr teach did not start: {self._read_stderr()}")
        self.ws_url = self.url.replace("http://", "ws://") + "ws"

    def _read_stderr(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()

    def stop(self) -> str:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self._read_stderr()

    def __enter__(self) -> "TeachProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def open_chromium(width: int = 1500, height: int = 1000):
    """A headless chromium driven by selenium through chromium-driver (Debian's
    `chromium` and `chromium-driver`; `pip install selenium`), for tests and benchmarks
    that check the page in a real browser. Raises RuntimeError naming what is missing."""
    import shutil

    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        raise RuntimeError("open_chromium needs selenium: pip install selenium") from None
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver")
                                              else None)
    if binary is None or driver is None:
        raise RuntimeError("open_chromium needs Debian's chromium and chromium-driver "
                           "(apt-get install chromium chromium-driver; scripts/install.sh does)")
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={int(width)},{int(height)}", "--disable-background-timer-throttling",
                "--disable-renderer-backgrounding"):
        options.add_argument(arg)
    return webdriver.Chrome(options=options, service=Service(driver))

"""A dependency-free progress bar for long work, drawn on stderr when it is a terminal."""

from __future__ import annotations

import sys
import time
from typing import Callable, Optional, TextIO, Union


class ProgressBar:
    """Call update(fraction) as work proceeds and close() at the end.

    On a terminal it redraws one line at most 10 times a second; elsewhere (logs,
    CI) it stays silent, so captured output holds only results.
    """

    def __init__(self, label: str, stream: Optional[TextIO] = None, width: int = 30) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.start = time.perf_counter()
        self.last_draw = 0.0
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.fraction = 0.0

    def update(self, fraction: float) -> None:
        self.fraction = min(max(fraction, 0.0), 1.0)
        now = time.perf_counter()
        if self.enabled and (now - self.last_draw >= 0.1 or self.fraction >= 1.0):
            self.last_draw = now
            filled = int(self.width * self.fraction)
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(
                f"\r{self.label} [{bar}] {100 * self.fraction:5.1f}%  {now - self.start:6.1f} s"
            )
            self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\r" + " " * (len(self.label) + self.width + 24) + "\r")
            self.stream.flush()


class reporting:
    """A `progress` argument as a callback, for a with-block: True draws a ProgressBar
    (closed at the end), a callable is called with the fraction done, False gives None."""

    def __init__(self, label: str, progress: Union[bool, Callable[[float], None]]) -> None:
        self.bar = ProgressBar(label) if progress is True else None
        self.report = self.bar.update if self.bar else (progress if callable(progress) else None)

    def __enter__(self) -> Optional[Callable[[float], None]]:
        return self.report

    def __exit__(self, *exc) -> bool:
        if self.bar:
            self.bar.close()
        return False

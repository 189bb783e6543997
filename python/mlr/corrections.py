"""Corrections: the commands a teacher gave where the model drove, recorded into the
memory beside the demonstrations, so that a re-learn folds them in.

One recording per episode or take-over, named ``<label>-<time>`` and marked in its
source JSON: ``{"kind": "correction", "mode": ..., "model": ..., ...}``. Every sample
of such a recording is a correction; a memory's provenance names its recording, so a
recognised correction is told apart from a demonstration by that name and mark.
"""

from __future__ import annotations

import json
import os
import time
from typing import Dict, Optional, Union

import numpy as np

from mlr.memory import Recording, Schema

_PathLike = Union[str, "os.PathLike[str]"]
MODES = ("dagger", "intervention", "takeover")


def is_correction(source: str) -> bool:
    """Whether a recording's source JSON marks it as corrections."""
    try:
        value = json.loads(source) if source else {}
    except ValueError:
        return False
    return isinstance(value, dict) and value.get("kind") == "correction"


class CorrectionRecorder:
    """Appends corrections (an observation and the teacher's command for it) to a
    memory root. The recording is created at the first append, so a take-over that
    records nothing leaves nothing behind.

    schema: the memory's schema (the observation's channels and "action"). mode: how
    the corrections came: "dagger" (the teacher labels every state the model visits),
    "intervention" (only where the model strayed or its gate fired) or "takeover" (a
    person grabbed control). model: the model file or name that drove. extra: more
    fields for the source JSON (environment, seed, round).
    """

    def __init__(self, root: _PathLike, schema: Schema, *, mode: str, label: str = "correction",
                 model: Optional[str] = None, rate_hz: float = 0.0, extra: Optional[Dict] = None,
                 durability: Union[str, int] = 10) -> None:
        if mode not in MODES:
            raise ValueError(f"CorrectionRecorder: mode must be one of {MODES}, got {mode!r}")
        if "action" not in schema.names:
            raise ValueError("CorrectionRecorder: the schema needs an 'action' channel for the command")
        self.root = root
        self.schema = schema
        self.mode = mode
        self.label = label
        self.rate_hz = float(rate_hz)
        self.durability = durability
        self.source = dict(extra or {}, kind="correction", mode=mode)
        if model is not None:
            self.source["model"] = str(model)
        self._recording: Optional[Recording] = None
        self._count = 0

    @property
    def path(self):
        """The recording's folder (None before the first append)."""
        return None if self._recording is None else self._recording.path

    def __len__(self) -> int:
        return self._count

    def append(self, observation: Dict[str, np.ndarray], action, *, time_stamp: Optional[float] = None) -> int:
        """Records one correction; returns its index once it is as durable as the
        recording's policy says. Raises ValueError (nothing written) on a value that
        does not fit the schema."""
        if self._recording is None:
            stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time_ns() // 1000) % 1000000:06d}"
            self._recording = Recording.create(self.root, self.schema, label=f"{self.label}-{stamp}",
                                               rate_hz=self.rate_hz, source=json.dumps(self.source),
                                               durability=self.durability)
        values = {name: observation[name] for name in self.schema.names if name != "action"}
        index = self._recording.append(time_stamp=time_stamp, action=action, **values)
        self._count += 1
        return index

    def close(self) -> None:
        """Closes the recording (idempotent)."""
        if self._recording is not None:
            self._recording.close()

    def __enter__(self) -> "CorrectionRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

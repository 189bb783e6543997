"""MLRPolicy: observation -> action by recognition, for any gymnasium loop.

The observation goes through the model's own preprocessing (saved inside the model),
is projected into the eigenspace and matched against the memory; the action recorded
with the match (or the k best matches) is what the policy gives. When the novelty gate
fires (the observation is unlike anything in the memory), the policy gives the safe
action instead: by default, stop.
"""

from __future__ import annotations

import collections
import copy
import os
import time
from typing import NamedTuple, Optional, Union

import numpy as np

from mlr import _core

_PathLike = Union[str, "os.PathLike[str]"]

LATENCY_WINDOW = 10_000  # calls whose latency stats["latencies"] keeps


class _Loaded(NamedTuple):
    """A model as a policy drives with it: replaced whole by MLRPolicy.swap."""
    model: "object"  # mlr.Model
    recognizer: _core.Recognizer
    watch: Optional[_core.Watch]
    watch_threshold: Optional[float]
    watch_steps: Optional[int]
    watch_clearance: Optional[float]


def _reads(model) -> str:
    """What a model reads: its channels and their shapes (_core.LiveModel's rule)."""
    return _core.LiveModel.reads(model._core)


class MLRPolicy:
    """A policy that recognises the stored situation most like the present one and
    replays the command recorded with it.

    model: an mlr.Model or a model file (an Eigenspace with its Recognizer as
    ``index`` works too). rule: the consensus rule
    of the four metrics for k = 1 (default: the index's own). k > 1: the average of the
    k best matches' actions under `metric` (weights "uniform" or "softmax"), or, with
    weights "local_linear", a locally weighted linear fit of their actions on their
    eigenspace coordinates, evaluated at the present one (``ridge`` on its slopes,
    relative to the neighbours' spread): it interpolates a feedback law where copying
    the nearest command copies its error too (measured on the pallet task:
    docs/pallet-task.md); for discrete actions, a vote among them. novelty_threshold: the gate (None: the index's;
    float("inf"): off). safe_action: what the gate gives (default: the index's safe
    output, zeros: stop). watch_threshold: where the model watches other channels
    (Model.learn's watch=), the discrepancy above which the policy stops too, once it
    has been above it for ``watch_steps`` calls in a row, and, with a finite
    ``watch_clearance``, the value furthest off reads below that (None: the watch's own;
    float("inf"): off, for the threshold; wherever, for the clearance); ``reset()`` starts
    the count again (mlr.evaluate calls it at each episode's start). discrete: actions are integers (a Discrete action space).

    After each call, ``last`` holds the Recognition, ``gated`` whether the gate fired
    (the novelty gate, no agreement, or the watch), ``discrepancy`` the watch's
    (discrepancy, value, reading) for the match (None without a watch or a match), and ``stats``
    counts steps, gate fires, watch alarms and recognition time (``latencies``: the
    seconds of each of the last 10,000 calls).

    ``swap(model)`` drives with another model from the next call on, with these options,
    while the policy is in use (from another thread: each call uses one whole model).
    """

    def __init__(
        self,
        model,
        index=None,
        *,
        rule: Optional[str] = None,
        k: int = 1,
        metric: str = "msd",
        weights: str = "uniform",
        temperature: float = 1.0,
        ridge: float = 0.01,
        novelty_threshold: Optional[float] = None,
        watch_threshold: Optional[float] = None,
        watch_steps: Optional[int] = None,
        watch_clearance: Optional[float] = None,
        safe_action=None,
        discrete: bool = False,
    ) -> None:
        if weights not in ("uniform", "softmax", "local_linear"):
            raise ValueError(f"MLRPolicy: weights must be 'uniform', 'softmax' or 'local_linear', got {weights!r}")
        if weights == "local_linear" and not (np.isfinite(ridge) and ridge > 0):
            raise ValueError(f"MLRPolicy: expected a ridge > 0, got {ridge!r}")
        if watch_threshold is not None and not (float(watch_threshold) > 0):
            raise ValueError(f"MLRPolicy: expected a watch_threshold > 0 (inf: off), got {watch_threshold!r}")
        if watch_steps is not None and not (isinstance(watch_steps, (int, np.integer)) and watch_steps >= 1):
            raise ValueError(f"MLRPolicy: expected watch_steps >= 1, got {watch_steps!r}")
        if watch_clearance is not None and np.isnan(float(watch_clearance)):
            raise ValueError(f"MLRPolicy: expected a watch_clearance (inf: stop wherever), got {watch_clearance!r}")
        self.k = int(k)
        self.metric = metric
        self.weights = weights
        self.temperature = float(temperature)
        self.ridge = float(ridge)
        self.discrete = bool(discrete)
        # the policy's own options, applied to each model it drives with (swap() too)
        self._options = {"rule": rule, "novelty_threshold": novelty_threshold, "safe_action": safe_action,
                         "watch_threshold": watch_threshold, "watch_steps": watch_steps,
                         "watch_clearance": watch_clearance}
        self._loaded = self._load(model, index)
        self._off = 0  # calls in a row with the watch above its threshold
        self.last = None
        self.gated = False
        self.discrepancy = None
        self.reset_stats()

    @classmethod
    def load(cls, model_path: _PathLike, **options) -> "MLRPolicy":
        """The policy of a model file."""
        return cls(model_path, **options)

    def reset(self, observation=None) -> None:
        """A new episode: the watch's count of calls in a row above its threshold starts again."""
        self._off = 0

    def reset_stats(self) -> None:
        # the last LATENCY_WINDOW calls' seconds only: a controller that runs for days keeps bounded statistics
        self.stats = {"steps": 0, "gated": 0, "watch_alarms": 0, "seconds": 0.0,
                      "latencies": collections.deque(maxlen=LATENCY_WINDOW)}

    def _load(self, model, index=None) -> "_Loaded":
        """A model with the policy's options applied: what one call drives with."""
        from mlr.model import Model

        if isinstance(model, (str, os.PathLike)):
            model = Model.load(model)
        elif isinstance(model, _core.Eigenspace):
            if isinstance(index, (str, os.PathLike)):
                index = _core.Recognizer.load(str(index), model)
            if not isinstance(index, _core.Recognizer):
                raise ValueError("MLRPolicy: an Eigenspace needs its memory index (a Recognizer) as index=")
            model = Model.from_recognizer(index)
        elif not isinstance(model, Model):
            raise TypeError(f"MLRPolicy: expected an mlr.Model or a model file, got {type(model).__name__}")
        index = model.recognizer
        if self.k < 1 or self.k > len(index):
            raise ValueError(f"MLRPolicy: expected k in [1, {len(index)}], got {self.k}")
        o = self._options
        if o["rule"] is not None or o["novelty_threshold"] is not None or o["safe_action"] is not None:
            # the policy's own options: a copy, so the model (and other policies of it) keep theirs
            index = copy.copy(index)
            threshold = index.novelty_threshold if o["novelty_threshold"] is None else o["novelty_threshold"]
            index.configure(o["rule"] if o["rule"] is not None else index.rule,
                            float("inf") if threshold is None else float(threshold),
                            None if o["safe_action"] is None else np.asarray(o["safe_action"], np.float32))
        watch = model.watch
        if watch is None:
            return _Loaded(model, index, None, None, None, None)
        given = {k: o[k] for k in ("watch_threshold", "watch_steps", "watch_clearance")}
        return _Loaded(model, index, watch,
                       float(watch.threshold if given["watch_threshold"] is None else given["watch_threshold"]),
                       int(watch.steps if given["watch_steps"] is None else given["watch_steps"]),
                       float(watch.clearance if given["watch_clearance"] is None else given["watch_clearance"]))

    # what the policy drives with now: each call reads these once, through _loaded
    model = property(lambda self: self._loaded.model, doc="The mlr.Model the policy drives with.")
    recognizer = property(lambda self: self._loaded.recognizer,
                          doc="The memory index, with the policy's rule, novelty threshold and safe action.")
    watch = property(lambda self: self._loaded.watch, doc="The model's watch, or None.")
    watch_threshold = property(lambda self: self._loaded.watch_threshold)
    watch_steps = property(lambda self: self._loaded.watch_steps)
    watch_clearance = property(lambda self: self._loaded.watch_clearance)

    def swap(self, model) -> "object":
        """Drives with another model from the next call on (an mlr.Model or a model
        file), with this policy's options; returns the model it replaces. Safe to call
        from another thread while the policy is called: each call uses one whole model,
        the one current when it started. The new model must read the same inputs
        (ValueError otherwise, and the policy keeps its model); the watch's count of
        calls in a row starts again."""
        loaded = self._load(model)
        now = self._loaded
        if _reads(loaded.model) != _reads(now.model):
            raise ValueError(f"MLRPolicy.swap: the new model reads {_reads(loaded.model)}, the current one "
                             f"{_reads(now.model)}")
        self._loaded = loaded  # one assignment: a call under way keeps the model it read
        self._off = 0
        return now.model

    def features(self, observation) -> np.ndarray:
        """The model's input vector for an observation."""
        return self._loaded.model.features(observation)

    def __call__(self, observation):
        start = time.perf_counter()
        now = self._loaded  # one model for the whole call, whatever swap() does meanwhile
        x = now.model.features(observation)
        recognition = now.recognizer.recognize(x)
        self.gated = not recognition.matched  # novel, or no agreement under an "agree" rule
        self.discrepancy = None
        alarm = False
        if now.watch is not None and recognition.matched:
            self.discrepancy = now.watch.judge(observation, int(recognition.consensus))
            self._off = self._off + 1 if self.discrepancy[0] > now.watch_threshold else 0
            alarm = self._off >= now.watch_steps and self.discrepancy[2] < now.watch_clearance
            self.gated = alarm
        if alarm:
            action = np.asarray(now.recognizer.safe_output, np.float32)
        elif self.gated or self.k == 1:
            action = np.asarray(recognition.output, np.float32)
        elif self.discrete:
            indices, _ = now.recognizer.search(x, self.k, self.metric)
            votes = np.asarray(now.recognizer.outputs)[indices].reshape(self.k, -1)[:, 0].astype(np.int64)
            values, counts = np.unique(votes, return_counts=True)
            action = np.asarray([values[np.argmax(counts)]], np.float32)  # ties: the smallest
        else:
            parameter = self.ridge if self.weights == "local_linear" else self.temperature
            action = np.asarray(now.recognizer.predict(x, self.k, self.metric, self.weights, parameter), np.float32)
        elapsed = time.perf_counter() - start
        self.last = recognition
        self.stats["steps"] += 1
        self.stats["gated"] += int(self.gated)
        self.stats["watch_alarms"] += int(alarm)
        self.stats["seconds"] += elapsed
        self.stats["latencies"].append(elapsed)
        if self.discrete:
            return int(round(float(action.reshape(-1)[0])))
        return action

    def __repr__(self) -> str:
        return (f"mlr.MLRPolicy({self.model.eigenspace.n_components} components, {len(self.recognizer)} samples, "
                f"rule={self.recognizer.rule!r}, k={self.k})")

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
from typing import Optional, Union

import numpy as np

from mlr import _core

_PathLike = Union[str, "os.PathLike[str]"]

LATENCY_WINDOW = 10_000  # calls whose latency stats["latencies"] keeps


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
        if int(k) < 1 or int(k) > len(index):
            raise ValueError(f"MLRPolicy: expected k in [1, {len(index)}], got {k}")
        if weights not in ("uniform", "softmax", "local_linear"):
            raise ValueError(f"MLRPolicy: weights must be 'uniform', 'softmax' or 'local_linear', got {weights!r}")
        if weights == "local_linear" and not (np.isfinite(ridge) and ridge > 0):
            raise ValueError(f"MLRPolicy: expected a ridge > 0, got {ridge!r}")
        self.model = model
        self.recognizer = index
        self.k = int(k)
        self.metric = metric
        self.weights = weights
        self.temperature = float(temperature)
        self.ridge = float(ridge)
        self.discrete = bool(discrete)
        if rule is not None or novelty_threshold is not None or safe_action is not None:
            # the policy's own options: a copy, so the model (and other policies of it) keep theirs
            index = copy.copy(index)
            threshold = index.novelty_threshold if novelty_threshold is None else novelty_threshold
            index.configure(rule if rule is not None else index.rule,
                            float("inf") if threshold is None else float(threshold),
                            None if safe_action is None else np.asarray(safe_action, np.float32))
            self.recognizer = index
        self.watch = model.watch
        if watch_threshold is not None and not (float(watch_threshold) > 0):
            raise ValueError(f"MLRPolicy: expected a watch_threshold > 0 (inf: off), got {watch_threshold!r}")
        self.watch_threshold = (None if self.watch is None else
                                float(self.watch.threshold if watch_threshold is None else watch_threshold))
        if watch_steps is not None and not (isinstance(watch_steps, (int, np.integer)) and watch_steps >= 1):
            raise ValueError(f"MLRPolicy: expected watch_steps >= 1, got {watch_steps!r}")
        self.watch_steps = None if self.watch is None else int(self.watch.steps if watch_steps is None else watch_steps)
        if watch_clearance is not None and np.isnan(float(watch_clearance)):
            raise ValueError(f"MLRPolicy: expected a watch_clearance (inf: stop wherever), got {watch_clearance!r}")
        self.watch_clearance = (None if self.watch is None else
                                float(self.watch.clearance if watch_clearance is None else watch_clearance))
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

    def features(self, observation) -> np.ndarray:
        """The model's input vector for an observation."""
        return self.model.features(observation)

    def __call__(self, observation):
        start = time.perf_counter()
        x = self.features(observation)
        recognition = self.recognizer.recognize(x)
        self.gated = not recognition.matched  # novel, or no agreement under an "agree" rule
        self.discrepancy = None
        alarm = False
        if self.watch is not None and recognition.matched:
            self.discrepancy = self.watch.judge(observation, int(recognition.consensus))
            self._off = self._off + 1 if self.discrepancy[0] > self.watch_threshold else 0
            alarm = self._off >= self.watch_steps and self.discrepancy[2] < self.watch_clearance
            self.gated = alarm
        if alarm:
            action = np.asarray(self.recognizer.safe_output, np.float32)
        elif self.gated or self.k == 1:
            action = np.asarray(recognition.output, np.float32)
        elif self.discrete:
            indices, _ = self.recognizer.search(x, self.k, self.metric)
            votes = np.asarray(self.recognizer.outputs)[indices].reshape(self.k, -1)[:, 0].astype(np.int64)
            values, counts = np.unique(votes, return_counts=True)
            action = np.asarray([values[np.argmax(counts)]], np.float32)  # ties: the smallest
        else:
            parameter = self.ridge if self.weights == "local_linear" else self.temperature
            action = np.asarray(self.recognizer.predict(x, self.k, self.metric, self.weights, parameter), np.float32)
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

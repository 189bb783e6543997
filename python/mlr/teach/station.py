"""The teaching station: one thread that owns the environment (and its GL context), the
recording, the model's policy and the corrections, and steps them at the control rate.

A person drives through ``command``; the model drives through mlr.MLRPolicy; a
take-over records the person's commands as corrections (mlr.corrections); learning
runs mlr.Model.learn beside the loop. Whatever the station does is published after
every step as a state dict and JPEG/PNG frames, for the server to pass on.
"""

from __future__ import annotations

import json
import math
import os
import queue
import threading
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple, Union

import numpy as np

from mlr import _core
from mlr.collect import _values, _write_json, schema_of
from mlr.corrections import CorrectionRecorder
from mlr.evaluate import EpisodeOutcome
from mlr.memory import Memory, Recording
from mlr.teach import protocol

_PathLike = Union[str, "os.PathLike[str]"]
FORKLIFT = "mlr/Forklift-v0"
COMMAND_TIMEOUT_S = 1.0  # a driver silent this long (a frozen tab, a lost network) stops the robot
FORK_SPEED = 0.3         # m/s, the simulated fork's own speed: the fork control moves its target as fast
METRICS = ("msd", "smsd", "mncs", "smcs")

Frames = List[Tuple[int, bytes]]


class StationError(ValueError):
    """A request the station cannot carry out now (its text goes to the page)."""


def _time_label() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time_ns() // 1000) % 1000000:06d}"


class MemoryFrames:
    """Reads stored samples' images and values by (recording, index), keeping readers open."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._readers: Dict[str, Recording] = {}

    def recording(self, label: str) -> Recording:
        path = (self.root / label).resolve()
        if path.parent != self.root.resolve() or not path.is_dir():
            raise StationError(f"no recording {label!r} in {self.root}")
        reader = self._readers.get(label)
        if reader is None:
            reader = self._readers[label] = Recording.open(path)
        return reader

    def sample(self, label: str, index: int, *, reopen: bool = True) -> Tuple[Dict, Optional[np.ndarray]]:
        reader = self.recording(label)
        if index >= len(reader) and reopen:  # a recording still being written has grown
            self._readers.pop(label, None)
            reader = self.recording(label)
        if index >= len(reader):
            raise StationError(f"recording {label!r} has {len(reader)} samples; asked for sample {index}")
        values, image = {}, None
        for channel in reader.schema.channels:
            if channel.kind == "image":
                if image is None:
                    image = reader.image(channel.name, index)
            else:
                values[channel.name] = [float(v) for v in np.asarray(reader.numeric(channel.name)[index]).reshape(-1)]
        values["time_stamp"] = float(reader.time_stamps[index])
        return values, image


class Station:
    """The environment, the recording, the model and the corrections, stepped in one
    thread at ``control_hz``.

    memory: the memory root that recordings and corrections go into. model_path: where
    a model learned from the page is saved (default: beside the memory, ROOT.mlr);
    ``model``: a model file to drive with from the start. task, size (height, width),
    control_hz: the forklift's. publish(state, frames): called from the station's thread
    after every step. jpeg_quality: of the camera stream.
    """

    def __init__(self, memory: _PathLike, *, model: Optional[_PathLike] = None,
                 model_path: Optional[_PathLike] = None, task: str = "route", size: Tuple[int, int] = (120, 160),
                 control_hz: float = 10.0, record_rate_hz: Optional[float] = None, seed: int = 0,
                 jpeg_quality: int = 80, publish: Optional[Callable[[dict, Frames], None]] = None,
                 env_kwargs: Optional[dict] = None) -> None:
        self.root = Path(memory)
        self.root.mkdir(parents=True, exist_ok=True)
        self.model_path = Path(model_path) if model_path is not None else self.root.with_suffix(".mlr")
        self.task = task
        self.size = (int(size[0]), int(size[1]))
        self.control_hz = float(control_hz)
        self.record_rate_hz = self.control_hz if record_rate_hz is None else float(record_rate_hz)
        self.jpeg_quality = int(jpeg_quality)
        self.publish = publish or (lambda state, frames: None)
        self.env_kwargs = dict(env_kwargs or {})
        self._initial_model = model
        self._requests: "queue.Queue[Tuple[Callable, threading.Event, list]]" = queue.Queue()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._ready = threading.Event()
        self._startup_error: Optional[BaseException] = None
        self._lock = threading.Lock()  # guards the driver's command and the frames handed over
        self._halted = False
        self._halt_requested = False
        self._command = {"linear": 0.0, "angular": 0.0, "fork": 0.0, "takeover": False, "seq": 0, "at": 0.0}
        self.seed = int(seed)
        self.mode = "drive"
        self.help = False
        self.message = ""
        self.error = ""
        self.steps_total = 0
        self.learn_state: dict = {"running": False, "stage": "", "fraction": 0.0, "error": "", "result": None}
        self.model_info: Optional[dict] = None
        self._policy = None
        self._provenance: list = []
        self._last_match: Optional[Tuple[str, int]] = None
        self._recording: Optional[Recording] = None
        self._record_state = {"active": False, "samples": 0, "path": "", "rate_hz": self.record_rate_hz,
                              "error": "", "last": ""}
        self._corrections: Optional[CorrectionRecorder] = None
        self._correction_count = 0
        self._frames = MemoryFrames(self.root)
        self._extra_frames: Frames = []

    # ---- lifecycle ----

    def start(self) -> "Station":
        """Starts the station's thread; returns once the environment is made (raising
        what making it raised)."""
        self._thread = threading.Thread(target=self._run, name="mlr-teach-station", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._startup_error is not None:
            raise self._startup_error
        return self

    def close(self) -> None:
        """Stops the loop and closes any recording, so everything acknowledged stays."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def call(self, fn: Callable, *args, timeout: float = 30.0):
        """Runs fn(*args) in the station's thread before its next step and returns its
        result (raising what it raised)."""
        done, box = threading.Event(), []
        if self._thread is None or not self._thread.is_alive():
            raise StationError(f"the station has stopped{': ' + self.error if self.error else ''}")
        self._requests.put((lambda: fn(*args), done, box))
        deadline = time.monotonic() + timeout
        while not done.wait(0.25):
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise StationError("the station did not answer" + ("" if self._thread.is_alive() else
                                                                   f": it stopped ({self.error})"))
        ok, value = box[0]
        if not ok:
            raise value
        return value

    # ---- requests from the server (any thread) ----

    def command(self, linear: float, angular: float, fork: float, takeover: bool, seq: int) -> None:
        """The driver's command: fractions of the speed ranges, fork -1/0/+1, and
        whether the person takes over from the model."""
        with self._lock:
            idle = linear == 0 and angular == 0 and fork == 0 and not takeover
            if self._halted and not idle:  # after a stop, nothing moves until every control is let go
                self._command = dict(self._command, seq=int(seq), at=time.monotonic())
                return
            self._halted = False
            self._command = {"linear": float(linear), "angular": float(angular), "fork": float(fork),
                             "takeover": bool(takeover), "seq": int(seq), "at": time.monotonic()}

    def halt(self) -> None:
        """The stop button (any thread, returns at once): the robot stands still, the
        person has control, and commands stay ignored until the driver lets go of
        every control (an all-zero command), so a held key cannot undo a stop."""
        with self._lock:
            self._command = dict(self._command, linear=0.0, angular=0.0, fork=0.0, takeover=False,
                                 at=time.monotonic())
            self._halted = True
            self._halt_requested = True

    def driver_left(self) -> None:
        """The driving client went away: stop the robot and close the recording."""
        with self._lock:
            self._command = dict(self._command, linear=0.0, angular=0.0, fork=0.0, takeover=False, at=0.0)
        self.call(self._driver_left)

    # ---- the loop (the station's thread) ----

    def _run(self) -> None:
        try:
            import gymnasium

            import mlr.envs  # noqa: F401  (registers mlr/Forklift-v0)

            self.env = None
            self._make_env(self.task, self.size)
            self._reset(self.seed)
            if self._initial_model is not None:
                self._load_model(self._initial_model)
        except BaseException as e:  # noqa: BLE001  (handed to start())
            self._startup_error = e
            self._ready.set()
            return
        self._ready.set()
        period = 1.0 / self.control_hz
        deadline = time.monotonic()
        try:
            while not self._stop.is_set():
                self._serve_requests()
                if self._halt_requested:
                    self._halt_requested = False
                    self._halt()
                try:
                    self._tick()
                except Exception as e:  # noqa: BLE001  (shown on the page; the station stops the robot and goes on)
                    self.error = f"the last step failed ({type(e).__name__}: {e}): stopped"
                    self._end_recording()
                    self._end_corrections()
                    self.mode, self.help = "drive", False
                    with self._lock:
                        self._command = dict(self._command, linear=0.0, angular=0.0, fork=0.0, takeover=False)
                    time.sleep(period)
                deadline += period
                now = time.monotonic()
                if deadline < now - period:  # fell behind: do not try to catch up
                    deadline = now
                self._serve_requests(until=deadline)
        finally:
            self._end_recording()
            self._end_corrections()
            self.env.close()

    def _serve_requests(self, until: Optional[float] = None) -> None:
        while True:
            timeout = None if until is None else until - time.monotonic()
            try:
                if timeout is None:
                    fn, done, box = self._requests.get_nowait()
                elif timeout <= 0:
                    return
                else:
                    fn, done, box = self._requests.get(timeout=timeout)
            except queue.Empty:
                return
            try:
                box.append((True, fn()))
            except Exception as e:  # noqa: BLE001  (handed to call())
                box.append((False, e))
            done.set()
            if self._stop.is_set():
                return

    def _person_action(self, command: dict) -> np.ndarray:
        fresh = time.monotonic() - command["at"] <= COMMAND_TIMEOUT_S
        linear = command["linear"] if fresh else 0.0
        angular = command["angular"] if fresh else 0.0
        fork = command["fork"] if fresh else 0.0
        self._fork_target = float(np.clip(self._fork_target + fork * FORK_SPEED / self.control_hz,
                                          self._low[2], self._high[2]))
        v = linear * (self._high[0] if linear >= 0 else -self._low[0])
        return np.array([v, angular * self._high[1], self._fork_target], np.float32)

    def _tick(self) -> None:
        if self._ended is not None:
            self._publish(None, None)
            return
        with self._lock:
            command = dict(self._command)
        observation = self._observation
        recognition, gated, took_over = None, False, False
        if self.mode == "auto" and command["takeover"] and time.monotonic() - command["at"] <= COMMAND_TIMEOUT_S:
            took_over = True
            self.help = False
            action = self._person_action(command)
        elif self.mode == "auto":
            self._end_corrections()
            # recognition runs while the robot waits for help too, so the page shows why
            action = np.asarray(self._policy(observation), np.float32).reshape(-1)
            recognition = self._policy.last
            gated = bool(self._policy.gated)
            if gated and not self.help:  # the gate: stop and ask for help
                self.help = True
                self.message = "the robot does not recognise this place: take over, or stop"
            if self.help:
                action = np.array([0.0, 0.0, self._fork_target], np.float32)
            else:
                self._fork_target = float(action[2])
        else:
            action = self._person_action(command)
        action = np.clip(action, self._low, self._high).astype(np.float32)
        if self.mode == "auto":
            self.message = ("you drive: every step is recorded as a correction; let go and the model drives again"
                            if took_over else self.message if self.help else
                            "the model drives: take over with the arrow keys or the joystick")
        record = self._recording is not None and (self._step - self._record_start) % self._record_every == 0
        recorded_step = self._step
        observation, _, terminated, truncated, info = self.env.step(action)
        previous, self._observation = self._observation, observation
        self._step += 1
        self.steps_total += 1
        self._outcome.update(self._step, info)
        self._info = info
        self._action = action
        self._applied_seq = command["seq"]
        self._took_over = took_over
        if terminated or truncated:
            self._append(previous, action, recorded_step, record, took_over)
            self._finish_episode("terminated" if terminated else "truncated")
            self._publish(recognition, gated)
        else:
            # the page hears of the step first; the sample (PNGs to encode) is appended after
            self._publish(recognition, gated)
            self._append(previous, action, recorded_step, record, took_over)

    def _append(self, observation, action, step: int, record: bool, correction: bool) -> None:
        if record:
            self._record(observation, action, step)
        if correction:
            self._record_correction(observation, action, step)

    def _make_env(self, task: str, size: Tuple[int, int]) -> None:
        import gymnasium

        env = gymnasium.make(FORKLIFT, task=task, height=int(size[0]), width=int(size[1]),
                             control_hz=self.control_hz, **self.env_kwargs)
        if self.env is not None:
            self.env.close()
        self.env, self.task, self.size = env, task, (int(size[0]), int(size[1]))
        self._memory_fits = False  # checked again at the next recording
        self.schema = schema_of(self.env)
        space = self.env.action_space
        self._low, self._high = space.low.astype(np.float64), space.high.astype(np.float64)

    def _configure(self, task: str, size: Tuple[int, int], seed: Optional[int]) -> None:
        """Another task or camera size: a new environment (the recording and any
        take-over end first); a model that does not fit the new one is put aside."""
        if (task, tuple(size)) == (self.task, self.size):
            self._reset(seed)
            return
        self._end_recording()
        self._end_corrections()
        self._make_env(task, size)
        self._frames = MemoryFrames(self.root)
        self._reset(seed)
        if self._policy is not None:
            try:
                self._load_model(self.model_info["path"])
            except StationError as e:
                self._policy, self.model_info = None, None
                self.error = f"the model was put aside: {e}"
        self.mode = "drive"

    # ---- the episode ----

    def _reset(self, seed: Optional[int]) -> None:
        self._end_recording()
        self._end_corrections()
        if seed is not None:
            self.seed = int(seed)
        self._observation, self._info = self.env.reset(seed=self.seed)
        self._step = 0
        self._outcome = EpisodeOutcome()
        self._ended: Optional[dict] = None
        self._action = np.zeros(3, np.float32)
        self._fork_target = float(self._observation["fork"].reshape(-1)[0])
        self._applied_seq = self._command["seq"]
        self._took_over = False
        self.help = False
        self.message = ""
        self.error = ""
        self._return = 0.0

    def _finish_episode(self, end: str) -> None:
        self._ended = {"end": end, "success": self._outcome.success, "collision": self._outcome.collision,
                       "steps": self._step}
        recording = self._recording
        self._end_recording()
        if recording is not None:
            _write_json(Path(recording.path) / "episode.json",
                        {"recording": str(recording.path), "seed": self.seed, "steps": self._step,
                         "success": self._outcome.success, "success_step": self._outcome.success_step,
                         "collision": self._outcome.collision, "end": end, "teacher": "person"})
        self._end_corrections()
        if self.mode == "auto":
            self.mode = "drive"
        result = "success" if self._outcome.success else ("collision" if self._outcome.collision else end)
        self.message = f"episode over ({result} after {self._step} steps): reset to drive again"

    def _halt(self) -> None:
        self.mode = "drive"
        self.help = False
        self._end_corrections()
        self.message = "stopped"

    def _driver_left(self) -> None:
        self._end_recording()
        self._end_corrections()
        self.mode = "drive"
        self.help = False
        self.message = "the driver left: stopped"

    # ---- recording ----

    def _start_recording(self, rate_hz: float) -> None:
        if self.mode != "drive":
            raise StationError("record: recording is for driving by hand; the model drives now (stop first)")
        if self._ended is not None:
            raise StationError("record: the episode is over: reset first")
        if self._recording is not None:
            return
        self._check_memory_schema()
        self.record_rate_hz = float(rate_hz)
        self._record_every = max(1, int(round(self.control_hz / self.record_rate_hz)))
        source = json.dumps({"env": FORKLIFT, "env_kwargs": {"task": self.task, "height": self.size[0],
                                                             "width": self.size[1]},
                             "seed": self.seed, "expert": "person", "teacher": "person"})
        self._recording = Recording.create(self.root, self.schema, label=f"teach-{_time_label()}",
                                           rate_hz=self.control_hz / self._record_every, source=source,
                                           durability=1)
        self._record_state = {"active": True, "samples": 0, "path": str(self._recording.path),
                              "rate_hz": self.control_hz / self._record_every, "error": "",
                              "last": self._recording.path.name}
        self._record_start = self._step

    def _check_memory_schema(self) -> None:
        """A memory learns from one schema: recordings of another camera size or task
        layout go into another memory root. Checked once per environment (the station
        itself only adds recordings of its own schema)."""
        if self._memory_fits:
            return
        for path in sorted(p for p in self.root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            try:
                schema = Recording.open(path).schema
            except (ValueError, OSError):
                continue
            if schema.to_json() != self.schema.to_json():
                raise StationError(f"record: the memory {self.root} holds recordings of another layout "
                                   f"({path.name}: {', '.join(f'{c.name} {list(c.shape)}' for c in schema.channels)}); "
                                   f"this camera is {self.size[1]} x {self.size[0]}: go back to that size, "
                                   "or start mlr teach with another memory")
            break
        self._memory_fits = True

    def _record(self, observation, action, step: int) -> None:
        try:
            self._recording.append(time_stamp=step / self.control_hz, action=action,
                                   **_values(observation, self.schema))
            self._record_state["samples"] += 1
        except (ValueError, OSError) as e:
            self._record_state["error"] = f"recording stopped: {e}"
            self._end_recording()

    def _end_recording(self) -> None:
        if self._recording is not None:
            recording, self._recording = self._recording, None
            try:
                recording.close()
            except OSError as e:
                self._record_state["error"] = f"closing the recording: {e}"
            self._record_state["active"] = False

    def _record_correction(self, observation, action, step: int) -> None:
        if self._corrections is None:
            try:
                self._check_memory_schema()
            except StationError as e:
                self.error = str(e).replace("record:", "take-over:") + " (this take-over is not recorded)"
                return
            self._corrections = CorrectionRecorder(
                self.root, self.schema, mode="takeover", model=str(self.model_info and self.model_info["path"]),
                rate_hz=self.control_hz, durability=1,
                extra={"env": FORKLIFT, "env_kwargs": {"task": self.task, "height": self.size[0],
                                                       "width": self.size[1]}, "seed": self.seed})
        try:
            self._corrections.append(observation, action, time_stamp=step / self.control_hz)
            self._correction_count += 1
        except (ValueError, OSError) as e:
            self.error = f"a correction could not be recorded: {e}"
            self._end_corrections()

    def _end_corrections(self) -> None:
        if self._corrections is not None:
            corrections, self._corrections = self._corrections, None
            try:
                corrections.close()
            except OSError as e:
                self.error = f"closing the corrections: {e}"

    # ---- the model ----

    def _load_model(self, path: _PathLike) -> None:
        from mlr.model import Model
        from mlr.policy import MLRPolicy

        try:
            model = Model.load(path)
        except (ValueError, OSError) as e:
            raise StationError(f"cannot load the model {path}: {e}") from None
        try:  # the model must read this environment's observations
            x = model.features(self._observation)
            model.recognizer.recognize(x)
        except (ValueError, KeyError) as e:
            raise StationError(f"the model {path} does not fit {FORKLIFT} ({self.task}, "
                               f"{self.size[1]} x {self.size[0]}): {e}") from None
        self._policy = MLRPolicy(model)
        self.error = ""
        self._provenance = list(model.recognizer.provenance)
        card = model.card
        memory_root = Path(card.get("memory") or self.root)
        self._match_frames = MemoryFrames(memory_root) if memory_root.resolve() != self.root.resolve() \
            else self._frames
        self.model_info = {"path": str(path), "samples": len(model), "n_components": model.eigenspace.n_components,
                           "inputs": card.get("inputs"), "memory": str(memory_root),
                           "novelty_threshold": float(model.recognizer.novelty_threshold),
                           "watch": None if model.watch is None else
                           {"channels": [name for name, _ in model.watch.channels],
                            "threshold": float(model.watch.threshold), "steps": int(model.watch.steps),
                            "clearance": _finite_or_none(model.watch.clearance)}}
        self._last_match = None

    def _set_mode(self, mode: str) -> None:
        if mode == "auto":
            if self._policy is None:
                raise StationError("mode: no model yet: learn one, or start with --model")
            if self._ended is not None:
                raise StationError("mode: the episode is over: reset first")
            self._end_recording()
            self.help = False
        else:
            self._end_corrections()
        self.mode = mode
        self.message = "the model drives: take over with the arrow keys or the joystick" if mode == "auto" else ""

    def learn(self, inputs: str = "") -> None:
        """Learns a model from the memory beside the loop (progress in the state), saves
        it to model_path and drives with it from then on."""
        if self.learn_state["running"]:
            raise StationError("learn: already learning")
        self.call(self._end_recording)
        self.learn_state = {"running": True, "stage": "starting", "fraction": 0.0, "error": "", "result": None}
        threading.Thread(target=self._learn, args=(inputs,), name="mlr-teach-learn", daemon=True).start()

    def _learn(self, inputs: str) -> None:
        from mlr.model import Model

        def progress(stage: str, fraction: float) -> None:
            self.learn_state.update(stage=stage, fraction=float(fraction))

        try:
            memory = Memory.open(self.root)
            if len(memory) < 2:
                raise StationError(f"learn: the memory {self.root} holds {len(memory)} samples; record some first")
            model = Model.learn(memory, inputs=inputs.strip() or None, progress=progress)
            tmp = self.model_path.with_name(self.model_path.name + ".tmp")
            model.save(tmp)
            os.replace(tmp, self.model_path)
            self.call(self._load_model, self.model_path)
            self.learn_state.update(running=False, stage="done", fraction=1.0, result=self._learned(model))
            frames = self._eigen_frames(model)
            with self._lock:
                self._extra_frames.extend(frames)
        except Exception as e:  # noqa: BLE001  (shown on the page; the loop goes on)
            self.learn_state.update(running=False, stage="failed", error=str(e))

    @staticmethod
    def _learned(model) -> dict:
        e = model.eigenspace
        return {"n_components": e.n_components, "retained_variance": float(np.sum(e.explained_variance_ratio)),
                "eigenvalues": [float(v) for v in e.eigenvalues], "samples": len(model),
                "explained": [float(v) for v in e.explained_variance_ratio],
                "seconds": model.card.get("learned", {}).get("seconds")}

    @staticmethod
    def _eigen_frames(model, count: int = 8) -> Frames:
        """The mean image and the first eigen-images, where the model's one input is an
        image (a fused input shows its spectrum only)."""
        e, preprocess = model.eigenspace, model.preprocess
        shape = tuple(preprocess.output_shape)
        if preprocess.kind != "image" or len(shape) < 2:
            return []
        mean = np.asarray(e.mean).reshape(shape)
        frames = [(protocol.FRAME_MEAN, _core.encode_image(_squeeze(np.clip(mean, 0, 255).astype(np.uint8)), "png"))]
        components = np.asarray(e.components)
        for i in range(min(count, e.n_components)):
            c = components[i].reshape(shape)
            span = float(np.max(np.abs(c))) or 1.0
            image = np.clip(127.5 + 127.5 * c / span, 0, 255).astype(np.uint8)
            frames.append((protocol.FRAME_EIGEN, bytes([i]) + _core.encode_image(_squeeze(image), "png")))
        return frames

    # ---- what the page sees ----

    def recordings(self) -> List[dict]:
        """The memory's recordings: name, samples, kind (demonstration or correction)."""
        from mlr.corrections import is_correction

        out = []
        for path in sorted(p for p in self.root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            try:
                reader = Recording.open(path)
                info = reader.info
                out.append({"recording": path.name, "samples": len(reader),
                            "kind": "correction" if is_correction(info.get("source", "")) else "demonstration"})
            except (ValueError, OSError) as e:
                out.append({"recording": path.name, "samples": 0, "kind": "unreadable", "error": str(e)})
        return out

    def browse(self, label: str, index: int) -> Tuple[dict, Frames]:
        values, image = self._frames.sample(label, index)
        frames = [] if image is None else [(protocol.FRAME_BROWSE, _core.encode_image(image, "jpeg",
                                                                                       self.jpeg_quality))]
        return {"recording": label, "index": index, "samples": len(self._frames.recording(label)),
                "values": values}, frames

    def _publish(self, recognition, gated) -> None:
        frames: Frames = [(protocol.FRAME_CAMERA, _core.encode_image(self._observation["camera"], "jpeg",
                                                                     self.jpeg_quality))]
        with self._lock:
            extra, self._extra_frames = self._extra_frames, []
        frames.extend(extra)
        state = {
            "type": "state", "step": self._step, "time": self._step / self.control_hz, "seed": self.seed,
            "task": self.task, "size": list(self.size), "control_hz": self.control_hz,
            "mode": self.mode, "help": self.help, "message": self.message, "error": self.error,
            "command": [float(v) for v in self._action], "command_seq": self._applied_seq,
            "took_over": self._took_over, "corrections": self._correction_count,
            "ir": [float(v) for v in self._observation["ir"]],
            "pose": [float(v) for v in self._observation["pose"]],
            "fork": float(self._observation["fork"].reshape(-1)[0]),
            "info": {k: (v if isinstance(v, (bool, str)) else float(v)) for k, v in self._info.items()
                     if isinstance(v, (bool, int, float, str))},
            "episode_end": self._ended, "recording": dict(self._record_state),
            "learn": {k: v for k, v in self.learn_state.items() if k != "result"},
            "learned": self.learn_state["result"],
            "model": self.model_info,
        }
        if recognition is not None:
            state["recognition"] = self._recognition(recognition, gated)
            match = state["recognition"].get("match")
            if match is not None and (match["recording"], match["index"]) != self._last_match:
                self._last_match = (match["recording"], match["index"])
                try:
                    _, image = self._match_frames.sample(match["recording"], match["index"])
                    if image is not None:
                        frames.append((protocol.FRAME_MATCH, _core.encode_image(image, "jpeg", self.jpeg_quality)))
                except (StationError, ValueError, OSError) as e:
                    state["recognition"]["match_error"] = str(e)
        self.publish(state, frames)

    def _recognition(self, r, gated: bool) -> dict:
        def where(index: int) -> dict:
            p = self._provenance[index]
            return {"index": int(p.index), "recording": p.recording,
                    "time_stamp": None if math.isnan(p.time_stamp) else float(p.time_stamp)}

        metrics = {}
        for name in METRICS:
            index, score = getattr(r, name)
            metrics[name] = {"sample": int(index), "score": float(score), **where(int(index))}
        novelty = float(r.novelty)
        out = {"metrics": metrics, "agreement": int(r.agreement), "reason": str(r.reason.name),
               "novelty": None if math.isnan(novelty) else novelty,
               "threshold": self.model_info["novelty_threshold"] if self.model_info else None,
               "gated": gated, "output": [float(v) for v in r.output], "consensus": None, "match": None}
        if r.consensus is not None:
            out["consensus"] = int(r.consensus)
            out["match"] = where(int(r.consensus))
        discrepancy = getattr(self._policy, "discrepancy", None)
        if discrepancy is not None:  # the watch: other sensors against the recognised sample's
            out["watch"] = {"discrepancy": float(discrepancy[0]), "value": str(discrepancy[1]),
                            "reading": float(discrepancy[2]), "threshold": float(self._policy.watch_threshold),
                            "clearance": _finite_or_none(self._policy.watch_clearance)}
            if gated and r.matched:
                out["reason"] = "WATCH"
        return out


def _finite_or_none(value: float):
    """A number for the page's JSON, None where it is infinite (a watch without clearance)."""
    return float(value) if math.isfinite(value) else None


def _squeeze(image: np.ndarray) -> np.ndarray:
    return image[:, :, 0] if image.ndim == 3 and image.shape[2] == 1 else np.ascontiguousarray(image)

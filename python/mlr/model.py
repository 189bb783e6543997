"""mlr.Model: the eigenspace, the memory index and the card (where it came from) in one
file, learned from a memory with any mix of image and numeric channels as inputs."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from mlr import _core
from mlr._learn import _NpyFile, _npy_view, file_layout, learn, parse_bytes
from mlr.memory import Memory
from mlr.view import View
from mlr.watch import DEFAULT_STEPS as DEFAULT_WATCH_STEPS
from mlr.watch import DEFAULT_THRESHOLD as DEFAULT_WATCH_THRESHOLD
from mlr.watch import build_watch, watched_channels

_PathLike = Union[str, "os.PathLike[str]"]
InputSpec = Union[str, Sequence[Union[str, Tuple[str, float], View]], Mapping[str, float]]

CARD_FORMAT = 1

# The defaults of Model.learn (and so of `mlr learn ROOT`), chosen by measurement
# (bench/defaults_sweep.py and the CartPole runs in the README): images are reduced to
# at most 300 pixels (120 x 160 -> 15 x 20) and keep 95 % of the variance in at most 20
# components; numeric inputs alone, already standardised, keep every component up to 20.
DEFAULT_MAX_PIXELS = 300
DEFAULT_IMAGE_RULE = {"retained_variance": 0.95, "max_components": 20}
DEFAULT_NUMERIC_RULE = {"retained_variance": 1.0, "max_components": 20}


def parse_inputs(spec: Optional[InputSpec]) -> Optional[List[View]]:
    """Channels and weights: "camera,ir:0.3,pose:0.05", a list of names, (name,
    weight) pairs or mlr.View, or a dict name -> weight, as a list of View. A name
    without a weight has weight None (1 in a fused input). A channel may come twice
    only as views that differ (an image seen two ways)."""
    if spec is None:
        return None
    if isinstance(spec, (str, View)):
        items: list = [spec] if isinstance(spec, View) else [s.strip() for s in spec.split(",") if s.strip()]
    elif isinstance(spec, Mapping):
        items = list(spec.items())
    else:
        items = list(spec)
    out: List[View] = []
    for item in items:
        if isinstance(item, View):
            if item in out or any(v.channel == item.channel and not (v.shapes_image or item.shapes_image) for v in out):
                raise ValueError(f"Model.learn: channel {item.channel!r} is named twice in the inputs")
            out.append(item)
            continue
        if isinstance(item, str):
            name, _, weight = item.partition(":")
            pair = (name.strip(), weight.strip() if weight else None)
        else:
            pair = tuple(item)
            if len(pair) != 2:
                raise ValueError(f"Model.learn: expected inputs as names or (name, weight) pairs, got {item!r}")
        name, weight = pair
        try:
            value = None if weight is None else float(weight)
        except ValueError:
            raise ValueError(f"Model.learn: input {name!r}: expected a number as its weight, got {weight!r}") from None
        if not name or (value is not None and not (np.isfinite(value) and value >= 0)):
            raise ValueError(f"Model.learn: expected CHANNEL[:WEIGHT] with a weight >= 0, got {item!r}")
        if any(name == v.channel for v in out):
            raise ValueError(f"Model.learn: channel {name!r} is named twice in the inputs")
        out.append(View(name, value))
    if not out:
        raise ValueError(f"Model.learn: expected at least one input channel, got {spec!r}")
    return out


def _column_variance_sum(X: np.ndarray, chunk: int = 4096) -> float:
    """The sum over columns of each column's variance, in float64, chunk by chunk."""
    t = X.shape[0]
    total, mean = 0.0, np.zeros(X.shape[1])
    for start in range(0, t, chunk):
        mean += X[start:start + chunk].sum(axis=0, dtype=np.float64)
    mean /= t
    for start in range(0, t, chunk):
        block = X[start:start + chunk].astype(np.float64) - mean
        total += float(np.einsum("ij,ij->", block, block))
    return total / max(t - 1, 1)


def reduced_size(height: int, width: int, max_pixels: Optional[int]) -> Tuple[int, int]:
    """An image size of at most max_pixels pixels with the same aspect (never larger
    than the image itself): 120 x 160 with 1200 pixels gives 30 x 40."""
    if not max_pixels or height * width <= max_pixels:
        return height, width
    f = (max_pixels / (height * width)) ** 0.5
    return max(1, int(height * f + 0.5)), max(1, int(width * f + 0.5))


def _crops(crop, inputs) -> Dict[str, Tuple[int, int, int, int]]:
    """Model.learn's crop as {image channel: (top, left, height, width)}."""
    if crop is None:
        return {}
    if isinstance(crop, Mapping):
        return {str(k): tuple(int(v) for v in r) for k, r in crop.items()}
    try:
        rectangle = tuple(int(v) for v in crop)
    except (TypeError, ValueError):
        raise ValueError(f"Model.learn: expected crop=(top, left, height, width) or {{channel: rectangle}}, "
                         f"got {crop!r}") from None
    return {name: rectangle for name, _ in inputs}  # checked against each image channel below


def _standardised(memory: Memory, schema, inputs: List[View], outputs: List[str], color: str,
                  resize: Optional[Tuple[int, int]], max_pixels: Optional[int], crop=None,
                  normalize: bool = False,
                  variance_sum: Optional[Callable[[_core.Preprocess], float]] = None) -> _core.Preprocess:
    """The transform of the inputs: one image alone stays bytes (cropped, its colour
    converted, resized) unless it is normalised; any other mix is fused, each view
    scaled by the recorded data to a total variance of 1 (numeric channels column by
    column), then multiplied by its weight. A view's own colour, crop, size and
    normalisation come before Model.learn's. variance_sum(preprocess): the sum of the
    column variances of an image view's pixels (default: read here from the memory)."""
    if variance_sum is None:
        def variance_sum(pre: _core.Preprocess) -> float:
            return _column_variance_sum(memory.inputs(pre))
    crops = _crops(crop, [(v.channel, v.weight) for v in inputs])

    def image(channel, view: View, **weights):
        h, w, c = channel.shape
        rectangle = view.crop if view.crop is not None else crops.get(channel.name)
        ch, cw = (rectangle[2], rectangle[3]) if rectangle else (h, w)
        height, width = view.resize or resize or reduced_size(ch, cw, max_pixels)
        conversion = view.color if view.color is not None else color if c == 3 else "none"
        return dict(channel=channel.name, source_height=h, source_width=w, source_channels=c,
                    color=conversion, height=height, width=width, crop=rectangle, **weights)

    channels = []
    for view in inputs:
        try:
            channel = schema.channel(view.channel)
        except ValueError as e:
            raise ValueError(f"Model.learn: input {e}") from None
        if view.channel in outputs:
            raise ValueError(f"Model.learn: channel {view.channel!r} is the output; it cannot be an input too")
        if channel.kind != "image" and view.shapes_image:
            raise ValueError(f"Model.learn: input {view.channel!r} is numeric ({channel.size} values); colour, crop "
                             "and resize are for images")
        channels.append((channel, view))
    unknown = [name for name in crops if name not in {c.name for c, _ in channels if c.kind == "image"}]
    if unknown and isinstance(crop, Mapping):
        raise ValueError(f"Model.learn: crop names {', '.join(unknown)}, which is not an image input")
    def normalized(view: View) -> bool:
        return normalize if view.normalize is None else view.normalize

    if (len(channels) == 1 and channels[0][0].kind == "image" and channels[0][1].weight is None
            and not normalized(channels[0][1])):
        return _core.Preprocess.image(**image(*channels[0]))
    parts = []
    for channel, view in channels:
        weight = 1.0 if view.weight is None else view.weight
        if channel.kind == "image":
            seen = dict(image(channel, view), normalize=normalized(view))
            spread = np.sqrt(variance_sum(_core.Preprocess.fused([_core.Preprocess.image_part(**seen, scale=1.0)])))
            parts.append(_core.Preprocess.image_part(**seen, scale=1.0 / spread if spread > 0 else 1 / 255,
                                                     weight=weight))
        else:
            values = memory.outputs(channel.name).astype(np.float64)
            mean, sd = values.mean(axis=0), values.std(axis=0, ddof=1) if len(values) > 1 else np.zeros(values.shape[1])
            varying = max(int(np.count_nonzero(sd > 0)), 1)
            scale = np.where(sd > 0, 1.0 / np.where(sd > 0, sd, 1.0), 1.0) / np.sqrt(varying)
            parts.append(_core.Preprocess.vector_part(channel.name, channel.size, scale=scale, weight=weight,
                                                      offset=mean))
    return _core.Preprocess.fused(parts)


def _card_input(part) -> dict:
    """One input as the card records it."""
    out = {"channel": part.channel, "kind": part.kind, "weight": part.weight}
    if part.kind == "image":
        out.update(color=part.color, size=list(part.output_shape[:2]), crop=part.crop and list(part.crop))
        if part.normalize:
            out["normalize"] = True
    return out


def _project_rows(x: np.ndarray, eigenspace: _core.Eigenspace) -> Tuple[np.ndarray, np.ndarray]:
    """Rows' coordinates and distances from the eigenspace, computed as the memory index
    computes its stored samples'."""
    index = _core.Recognizer(eigenspace, inputs=x, outputs=np.zeros((x.shape[0], 1), np.float32),
                             novelty_threshold=None)
    return np.array(index.projections), np.asarray(index.residuals, np.float32)


def _index_in_chunks(eigenspace: _core.Eigenspace, X: Union[np.ndarray, _NpyFile], limit: int) -> Tuple[np.ndarray, np.ndarray]:
    """The memory index's coordinates and distances of X's rows, a chunk at a time within
    about a quarter of `limit` bytes; a memory-mapped X, or a .npy file's view, is read
    from its file, so that its pages are not kept."""
    t, d = X.shape
    rows = max(1, limit // 4 // max(d * X.dtype.itemsize, 1))
    stored = (X.path, X.offset) if isinstance(X, _NpyFile) else file_layout(X)
    projections = np.empty((t, eigenspace.n_components), np.float32)
    residuals = np.empty(t, np.float32)
    for first in range(0, t, rows):
        count = min(rows, t - first)
        if stored is not None:
            chunk = np.fromfile(stored[0], np.uint8, count * d, offset=stored[1] + first * d).reshape(count, d)
        else:
            chunk = np.ascontiguousarray(X[first:first + count])
        projections[first:first + count], residuals[first:first + count] = _project_rows(chunk, eigenspace)
    return projections, residuals


@dataclass
class _Plan:
    """What Model.learn decided before reading the inputs: the memory, its schema, the
    outputs, the transform of the inputs and the rule of how many components to keep."""

    memory: Memory
    schema: _core.Schema
    output_names: List[str]
    preprocess: _core.Preprocess
    keep: Dict[str, Optional[float]]


def _plan(memory: Union[Memory, _PathLike], inputs: Optional[InputSpec], outputs: Union[str, Sequence[str], None], *,
          n_components: Optional[int], retained_variance: Optional[float], max_components: Optional[int],
          resize: Optional[Tuple[int, int]], max_pixels: Optional[int], crop, gray: bool, color: Optional[str],
          normalize: bool, variance_sum: Optional[Callable[[_core.Preprocess], float]] = None,
          caller: str = "Model.learn") -> _Plan:
    """Model.learn's choices from its arguments and the memory's schema (see there)."""
    if not isinstance(memory, Memory):
        memory = Memory.open(memory)
    if not memory.recordings:
        where = memory.root if memory.root is not None else "the recordings given"
        raise ValueError(f"{caller}: {where} holds no readable recordings"
                         + (f" ({'; '.join(memory.skipped)})" if memory.skipped else ""))
    schema = memory.recordings[0].schema
    names = [c.name for c in schema.channels]
    if outputs is None:
        outputs = next((n for n in ("action", "command") if n in names), None)
        if outputs is None:
            raise ValueError(f"{caller}: no output channel (action or command) in {', '.join(names)}: "
                             "name it with outputs=")
    output_names = [outputs] if isinstance(outputs, str) else list(outputs)
    for name in output_names:
        if name not in names:
            raise ValueError(f"{caller}: no output channel {name!r}: the recordings have {', '.join(names)}")
    chosen = parse_inputs(inputs)
    if chosen is None:
        images = [c.name for c in schema.channels if c.kind == "image"]
        chosen = [View(n) for n in images] if images else [
            View(c.name) for c in schema.channels if c.kind != "image" and c.name not in output_names]
        if not chosen:
            raise ValueError(f"{caller}: no input channels besides the outputs in {', '.join(names)}")
    if color is None:
        color = "gray" if gray else "none"
    preprocess = _standardised(memory, schema, chosen, output_names, color, resize, max_pixels, crop,
                               bool(normalize), variance_sum)
    keep = dict(n_components=n_components, retained_variance=retained_variance, max_components=max_components)
    if all(v is None for v in keep.values()):
        images = any(p.kind == "image" for p in preprocess.parts)
        keep = dict(DEFAULT_IMAGE_RULE if images else DEFAULT_NUMERIC_RULE)
    return _Plan(memory, schema, output_names, preprocess, keep)


class Model:
    """A learned model: the eigenspace, the memory index (the stored samples' coordinates,
    their recorded outputs and provenance) and the card, in one file.

    Learn one with ``Model.learn(memory)``; ``save`` and ``load`` it; drive with
    ``model.policy()``. ``mlr-recognize --model FILE`` reads the same file. A model
    saved as three files (model.mlr, model.idx and model.json beside it) loads too, and
    ``save`` writes it as one.
    """

    def __init__(self, core: _core.Model) -> None:
        if not isinstance(core, _core.Model):
            raise TypeError(f"Model: expected a compiled model (use Model.learn or Model.load), got {type(core).__name__}")
        self._core = core
        self._card = json.loads(core.card)

    @classmethod
    def from_recognizer(cls, recognizer: _core.Recognizer, card: Optional[dict] = None) -> "Model":
        """A model of a recognizer built by hand (and its eigenspace), with a card."""
        card = {"format": CARD_FORMAT, **(card or {})}
        return cls(_core.Model(recognizer, json.dumps(card, sort_keys=True)))

    @classmethod
    def learn(
        cls,
        memory: Union[Memory, _PathLike],
        inputs: Optional[InputSpec] = None,
        outputs: Union[str, Sequence[str], None] = None,
        *,
        n_components: Optional[int] = None,
        retained_variance: Optional[float] = None,
        max_components: Optional[int] = None,
        resize: Optional[Tuple[int, int]] = None,
        max_pixels: Optional[int] = DEFAULT_MAX_PIXELS,
        crop=None,
        gray: bool = True,
        color: Optional[str] = None,
        normalize: bool = False,
        rule: str = "vote",
        novelty_threshold: Optional[float] = 3.0,
        watch=None,
        watch_threshold: float = DEFAULT_WATCH_THRESHOLD,
        watch_steps: int = DEFAULT_WATCH_STEPS,
        watch_clearance: float = float("inf"),
        method: str = "auto",
        seed: int = 0,
        progress: Union[bool, Callable[[str, float], None]] = False,
        memory_limit: Union[int, str, None] = None,
    ) -> "Model":
        """Learns a model from a memory (an mlr.Memory or its root folder).

        inputs: the channels learned from, with weights: "camera", "camera,ir:0.3,pose",
        ["ir", "pose"], {"camera": 1, "ir": 0.5}. Default: the recordings' image channels,
        or, if they have none, every numeric channel but the outputs. One image alone
        (no weight) is learned as gray bytes, resized to ``resize`` (height, width), or
        if None reduced to at most ``max_pixels`` pixels with its aspect kept (default
        300: 120 x 160 becomes 15 x 20; None: the recorded size). crop: the rectangle
        (top, left, height, width) of each image that is read, before gray and resize
        (one for every image input, or {channel: rectangle}; None: the whole image).
        color: the colour conversion of images ("none", "gray", "red_excess",
        "key:R,G,B,TOLERANCE"; see mlr.Preprocess.image); None: gray where ``gray``.
        normalize: standardise each image's channels per sample (mean 0, standard
        deviation 1), so that a change of the light's level or colour (a gain per
        channel) does not move the image in the eigenspace; an image alone is then
        fused (float values), not bytes.
        An mlr.View among the inputs sees its image its own way (colour, crop, size),
        and one image may be seen several ways: [View("camera", 1, color="key:..."),
        View("camera", 1, color="red_excess", crop=(70, 40, 50, 80), resize=(50, 80))].
        Any other mix is fused: each channel is first scaled by the recorded data to a
        total variance of 1 (numeric channels standardised column by column, an image
        by one factor for all its pixels), then multiplied by its weight, so that
        weights say how much each channel counts whatever its units or size: a
        channel's share of the input's variance is weight**2 / sum(weights**2).
        outputs: the channel(s) recognition hands back (default "action", else
        "command"). n_components, retained_variance, max_components, method, seed: as
        in mlr.learn (the paper's rule: retained_variance and max_components together,
        whichever limit comes first). With none of the three: 95 % in at most 20
        components where an image is among the inputs, every component up to 20 for
        numeric inputs alone (their few standardised values all count). rule, novelty_threshold: the memory index's
        consensus rule and novelty gate (None: no gate). watch: numeric channels (a name,
        "ir,pose" or a list) whose recorded values the model keeps, to compare with what
        they read when a sample is recognised (mlr.watch): the policy stops where one is
        more than ``watch_threshold`` times further off than the memory's own matches are
        (its 99th percentile) for ``watch_steps`` queries in a row, and, where
        ``watch_clearance`` is finite, the value furthest off reads below it (in its units:
        with the rangers, 1.5 stops the forklift within about a metre of what it did not
        expect, not where it first sees it); they need not be inputs. A camera model
        watching "ir" stops before an obstacle the camera's eigenspace does not tell from
        the hall. progress: True draws bars on
        stderr; a callable receives (stage, fraction) with stage "loading" or "learning".
        memory_limit: learn out of core (see mlr.learn): the memory's input cache is
        built (Memory.input_file) and read from its file a chunk at a time, for learning
        and for the memory index, within this many bytes ("1GB") of working memory.
        This holds for uint8 inputs (images, uint8 channels) of a memory with a root;
        float32 inputs (fused ones) and a Memory.of(...) are still held in memory whole.
        """
        started = time.perf_counter()
        plan = _plan(memory, inputs, outputs, n_components=n_components, retained_variance=retained_variance,
                     max_components=max_components, resize=resize, max_pixels=max_pixels, crop=crop, gray=gray,
                     color=color, normalize=normalize)
        if callable(progress):
            report = progress
            load_progress, learn_progress = (lambda f: report("loading", f)), (lambda f: report("learning", f))
        else:
            load_progress = learn_progress = bool(progress)
        if (memory_limit is not None and plan.memory.root is not None and
                not plan.memory._core.inputs_are_float(plan.preprocess)):
            # the cache built and read a chunk at a time, never mapped: the bound holds throughout
            path = plan.memory.input_file(plan.preprocess, memory_limit=memory_limit, progress=load_progress)
            X = _npy_view(path)
            eigenspace, learned = learn(path, method=method, seed=seed, preprocess=plan.preprocess,
                                        progress=learn_progress, return_report=True, memory_limit=memory_limit,
                                        **plan.keep)
        else:
            X = plan.memory.inputs(plan.preprocess, progress=load_progress)
            eigenspace, learned = learn(X, method=method, seed=seed, preprocess=plan.preprocess,
                                        progress=learn_progress, return_report=True, memory_limit=memory_limit,
                                        **plan.keep)
        index: dict = {"inputs": X}
        if memory_limit is not None:
            projections, residuals = _index_in_chunks(eigenspace, X, parse_bytes(memory_limit, "Model.learn"))
            index = {"projections": projections, "residuals": residuals}
        return cls._assemble(plan, eigenspace, learned, method, started, **index, rule=rule,
                             novelty_threshold=novelty_threshold, watch=watch, watch_threshold=watch_threshold,
                             watch_steps=watch_steps, watch_clearance=watch_clearance, seed=seed)

    @classmethod
    def _assemble(cls, plan: "_Plan", eigenspace: _core.Eigenspace, learned: dict, method: str, started: float, *,
                  inputs: Optional[np.ndarray] = None, projections: Optional[np.ndarray] = None,
                  residuals: Optional[np.ndarray] = None, rule: str, novelty_threshold: Optional[float], watch,
                  watch_threshold: float, watch_steps: int, watch_clearance: float, seed: int,
                  extra: Optional[dict] = None) -> "Model":
        """The model of a plan's memory and the eigenspace learned from its inputs: the
        memory index (of the inputs, or of their projections and residuals computed
        elsewhere), the watch and the card. Model.learn and mlr.distributed.learn end here."""
        memory = plan.memory
        Y = memory.outputs(plan.output_names)
        threshold = float("inf") if novelty_threshold is None else float(novelty_threshold)
        if inputs is not None:
            recognizer = _core.Recognizer(eigenspace, inputs=inputs, outputs=Y, provenance=memory.provenance, rule=rule,
                                          novelty_threshold=threshold)
        else:
            recognizer = _core.Recognizer(eigenspace, projections=projections, residuals=residuals, outputs=Y,
                                          provenance=memory.provenance, rule=rule, novelty_threshold=threshold)
        watcher = None
        if watch is not None:
            channels = watched_channels(watch, plan.schema, plan.output_names)
            watcher = build_watch(memory.outputs([name for name, _ in channels]), channels, recognizer.projections,
                                  memory.provenance, watch_threshold, watch_steps, seed,
                                  clearance=watch_clearance)
        source: dict = {}
        try:
            source = json.loads(memory.recordings[0].info["source"])
        except (ValueError, TypeError):
            pass
        env_kwargs = source.get("env_kwargs") or {}
        card = {
            "memory": str(memory.root.resolve()) if memory.root is not None else None,
            "recordings": len(memory.recordings),
            "samples": len(memory),
            "inputs": [_card_input(p) for p in plan.preprocess.parts],
            "outputs": plan.output_names,
            "env": source.get("env"),
            "env_kwargs": env_kwargs,
            "task": env_kwargs.get("task"),
            "learned": {"n_components": eigenspace.n_components,
                        "retained_variance": float(eigenspace.explained_variance_ratio.sum()),
                        "method": method, "seconds": round(time.perf_counter() - started, 3),
                        "report": {k: None if isinstance(v, float) and not math.isfinite(v) else v
                                   for k, v in learned.items()},
                        **(extra or {})},
            "mlr_version": _core.__version__,
        }
        if watcher is not None:
            card["watch"] = {"channels": [name for name, _ in watcher.channels], "threshold": watcher.threshold,
                             "steps": watcher.steps,
                             "clearance": watcher.clearance if math.isfinite(watcher.clearance) else None}
        model = cls.from_recognizer(recognizer, card)
        if watcher is not None:
            model._core.set_watch(watcher)
        return model

    def add(self, recordings: Union[Memory, _PathLike, Sequence[_PathLike]], *,
            n_components: Optional[int] = None) -> "Model":
        """A model with the samples of more recordings (an mlr.Memory, its root, or a list
        of recording folders) added, without relearning: the eigenspace updated by the
        incremental SVD with a mean update (mlr.update), the memory index extended by
        the new samples and the stored ones moved into the new eigenspace. The card's
        learned["updates"] lists each addition with its certified bound against
        relearning. n_components: components to keep (default: as many as now).
        A model with a watch is learned again instead (Model.learn)."""
        from mlr.incremental import moved_index, update

        if self.watch is not None:
            raise ValueError("Model.add: a model with a watch keeps each stored sample's watched values; learn it "
                             "again with Model.learn")
        if isinstance(recordings, Memory):
            added = recordings
        elif isinstance(recordings, (str, os.PathLike)):
            added = Memory.open(recordings)
        else:
            added = Memory.of(list(recordings))
        if not added.recordings or len(added) == 0:
            raise ValueError(f"Model.add: no samples to add ({'; '.join(added.skipped) or 'no recordings'})")
        outputs = self._card.get("outputs") or []
        X = added.inputs(self.preprocess, cache=False)
        Y = added.outputs(outputs)
        old = self.recognizer
        if Y.shape[1] != old.outputs.shape[1]:
            raise ValueError(f"Model.add: the recordings' outputs {outputs} have {Y.shape[1]} values, the model's "
                             f"{old.outputs.shape[1]}")
        eigenspace, report = update(self.eigenspace, X, n_components, return_report=True)
        moved, residuals = moved_index(self.eigenspace, eigenspace, np.asarray(old.projections), old.residuals)
        fresh, fresh_residuals = _project_rows(np.ascontiguousarray(X), eigenspace)
        residuals = None if residuals is None else np.concatenate([residuals, fresh_residuals])
        threshold = old.novelty_threshold
        recognizer = _core.Recognizer(
            eigenspace, projections=np.concatenate([moved, fresh]), residuals=residuals,
            outputs=np.concatenate([np.asarray(old.outputs), Y]), provenance=list(old.provenance) + added.provenance,
            rule=old.rule, novelty_threshold=None if threshold is None else float(threshold),
            safe_output=np.asarray(old.safe_output))
        card = self.card
        card["samples"] = int(card.get("samples", len(old))) + len(added)
        card["recordings"] = int(card.get("recordings", 0)) + len(added.recordings)
        learned = card.setdefault("learned", {})
        learned["n_components"] = eigenspace.n_components
        learned["retained_variance"] = float(eigenspace.explained_variance_ratio.sum())
        learned.setdefault("updates", []).append(
            {"recordings": [r.label for r in added.recordings], "samples": len(added),
             "bound": report["bound"] if math.isfinite(report["bound"]) else None,
             "discarded_variance": report["discarded_variance"]})
        card.pop("format", None)
        return Model.from_recognizer(recognizer, card)

    @classmethod
    def load(cls, path: _PathLike) -> "Model":
        """Reads a model file (or the three-file layout: model.mlr, model.idx, model.json)."""
        return cls(_core.Model.load(os.fspath(path)))

    def save(self, path: _PathLike) -> Path:
        """Writes the model as one file (checksummed, written atomically); returns the path."""
        self._core.save(os.fspath(path))
        return Path(path)

    @property
    def eigenspace(self) -> _core.Eigenspace:
        return self._core.eigenspace

    @property
    def recognizer(self) -> _core.Recognizer:
        """The memory index; its rule and gate may be changed with ``configure``."""
        return self._core.recognizer

    @property
    def preprocess(self) -> _core.Preprocess:
        return self._core.eigenspace.preprocess

    @property
    def card(self) -> Dict:
        """Where the model came from: memory, recordings, samples, inputs (channel, kind,
        weight), outputs, env, env_kwargs, task, learned (components, retained variance,
        the method asked for, seconds, and mlr.learn's report: the method used, passes over
        the data, certified bound). A copy."""
        return json.loads(json.dumps(self._card))

    @property
    def inputs(self) -> List[str]:
        """The channels the model reads, in order ("" for an unnamed one)."""
        return [p.channel for p in self.preprocess.parts]

    def features(self, observation) -> np.ndarray:
        """The model's input vector for an observation: a dict of channels, or one array
        for a model that reads one channel."""
        pre = self.preprocess
        if not isinstance(observation, dict) and len(pre.parts) == 1 and pre.parts[0].channel:
            observation = {pre.parts[0].channel: observation}
        return pre.apply_sample(observation)

    def recognize(self, observation) -> _core.Recognition:
        """Recognises one observation: each metric's match, the consensus, the novelty,
        the output to give and its provenance."""
        return self.recognizer.recognize(self.features(observation))

    @property
    def watch(self) -> Optional[_core.Watch]:
        """The watch over other channels (Model.learn's watch=), or None."""
        return self._core.watch

    def policy(self, **options):
        """An MLRPolicy driving by this model (options: rule, k, metric, weights,
        temperature, ridge, novelty_threshold, safe_action, discrete)."""
        from mlr.policy import MLRPolicy

        return MLRPolicy(self, **options)

    def __len__(self) -> int:
        return len(self.recognizer)

    def __repr__(self) -> str:
        e = self.eigenspace
        where = f", env={self._card['env']!r}" if self._card.get("env") else ""
        return (f"mlr.Model({e.n_components} components of {e.n_features} features, {len(self)} samples, "
                f"inputs={self.inputs}{where})")

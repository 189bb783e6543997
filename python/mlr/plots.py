"""The paper's figures as files: what a model learned (the mean image and eigen-images,
those of the smallest kept eigenvalues, the eigenvalue spectrum, a query beside each
metric's best match) and what happened in a run (the recognised command against the
expert's at the same states, and where the forklift thought it was along the route
against where it was). `mlr plot eigenspace MODEL` and `mlr plot run RESULT` write them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np

from mlr import _core
from mlr.memory import Memory
from mlr.model import Model

_PathLike = Union[str, "os.PathLike[str]"]
METRICS = ("msd", "smsd", "mncs", "smcs")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _image_part(model: Model):
    """The first image part of the model's transform and where its values start."""
    start = 0
    for part in model.preprocess.parts:
        if part.kind == "image":
            return part, start
        start += part.n_features
    raise ValueError("plot eigenspace: the model has no image input: its eigen-images cannot be drawn")


def _as_image(values: np.ndarray, shape) -> np.ndarray:
    """Values of one image part as an image scaled to [0, 1] for display."""
    h, w, c = shape
    v = np.asarray(values, np.float64).reshape(h, w, c)
    lo, hi = float(v.min()), float(v.max())
    v = (v - lo) / (hi - lo) if hi > lo else np.zeros_like(v)
    return v[:, :, 0] if c == 1 else v


def _grid(plt, images: List[np.ndarray], titles: List[str], path: Path, columns: int = 4) -> None:
    rows = max(1, -(-len(images) // columns))
    fig, axes = plt.subplots(rows, columns, figsize=(3.0 * columns, 2.9 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, image, title in zip(axes.ravel(), images, titles):
        ax.imshow(image, cmap="gray" if image.ndim == 2 else None, interpolation="nearest")
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def eigenspace_figures(model: Union[Model, _PathLike], out: _PathLike, *, count: int = 7,
                       memory: Optional[_PathLike] = None, query: Optional[int] = None) -> Dict[str, Path]:
    """Writes OUT/eigen_images.png (the mean and the first `count` eigen-images, the
    paper's Fig. 9), OUT/smallest_eigen_images.png (those of the smallest kept
    eigenvalues, Fig. 10), OUT/spectrum.png (the eigenvalues and the retained variance,
    Fig. 11) and, when the model's memory (or `memory`) can be read, OUT/search.png (a
    stored sample as the query beside each metric's best match among the other
    recordings, Fig. 12; `query`: its index, default the middle of the last recording).
    Returns the paths written."""
    model = model if isinstance(model, Model) else Model.load(model)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    part, start = _image_part(model)
    shape = part.output_shape
    size = part.n_features
    e = model.eigenspace
    components = np.asarray(e.components)
    n = components.shape[0]
    paths: Dict[str, Path] = {}

    mean = np.asarray(e.mean)[start:start + size]
    first = [_as_image(mean, shape)] + [_as_image(components[k, start:start + size], shape) for k in range(min(count, n))]
    paths["eigen_images"] = out / "eigen_images.png"
    _grid(plt, first, ["mean"] + [f"eigen-image {k + 1}" for k in range(min(count, n))], paths["eigen_images"])

    last = list(range(max(0, n - count), n))
    paths["smallest_eigen_images"] = out / "smallest_eigen_images.png"
    _grid(plt, [_as_image(components[k, start:start + size], shape) for k in last],
          [f"eigen-image {k + 1} of {n}" for k in last], paths["smallest_eigen_images"])

    values = np.asarray(e.singular_values, np.float64) ** 2
    ratio = np.asarray(e.explained_variance_ratio, np.float64)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
    left.semilogy(np.arange(1, n + 1), values, "o-", markersize=3)
    left.set_xlabel("component")
    left.set_ylabel("eigenvalue (singular value squared)")
    right.plot(np.arange(1, n + 1), 100 * np.cumsum(ratio), "o-", markersize=3)
    right.set_xlabel("components kept")
    right.set_ylabel("retained variance (%)")
    right.set_ylim(0, 100)
    fig.tight_layout()
    paths["spectrum"] = out / "spectrum.png"
    fig.savefig(paths["spectrum"], dpi=90)
    plt.close(fig)

    root = Path(memory) if memory is not None else Path(model.card.get("memory") or "")
    if root.is_dir():
        paths["search"] = _search_figure(model, Memory.open(root), part, out / "search.png", query)
    return paths


def _search_figure(model: Model, memory: Memory, part, path: Path, query: Optional[int]) -> Path:
    plt = _pyplot()
    provenance = memory.provenance
    names = np.array([p.recording for p in provenance])
    if query is None:
        last = np.flatnonzero(names == names[-1])
        query = int(last[len(last) // 2])
    if not 0 <= query < len(provenance):
        raise ValueError(f"plot eigenspace: expected a query sample in [0, {len(provenance)}), got {query}")
    x = model.features(_observation(memory, provenance[query]))
    others = names != names[query]
    frame = _frame(memory, part.channel, provenance[query])
    images, titles = [frame], [f"query: {provenance[query].recording} #{provenance[query].index}"]
    for metric in METRICS:
        indices, scores = model.recognizer.search(x, min(len(provenance), 64), metric)
        chosen = next((int(i) for i, ok in zip(np.ravel(indices), others[np.ravel(indices)]) if ok), None)
        if chosen is None:
            continue
        score = float(np.ravel(scores)[list(np.ravel(indices)).index(chosen)])
        images.append(_frame(memory, part.channel, provenance[chosen]))
        titles.append(f"{metric}: {provenance[chosen].recording} #{provenance[chosen].index}\nscore {score:.3g}")
    _grid(plt, images, titles, path, columns=len(images))
    return path


def _recording(memory: Memory, provenance):
    for recording in memory.recordings:
        if recording.label == provenance.recording:
            return recording
    raise ValueError(f"plot: no recording {provenance.recording!r} in {memory.root}")


def _observation(memory: Memory, provenance) -> dict:
    """A stored sample as an observation: each channel's value at its index."""
    recording = _recording(memory, provenance)
    out = {}
    for c in recording.schema.channels:
        out[c.name] = (recording.image(c.name, provenance.index) if c.kind == "image"
                       else recording.numeric(c.name)[provenance.index])
    return out


def _frame(memory: Memory, channel: str, provenance) -> np.ndarray:
    return _recording(memory, provenance).image(channel, provenance.index)


def route_position(route, points) -> np.ndarray:
    """How far along a route (its (x, y) waypoints) each point (n, 2) is: the arc length
    of its closest point on the route, measured by the simulation's own Route (C++)."""
    return _core.sim.route_position([(float(x), float(y)) for x, y in np.asarray(route, np.float64)],
                                    np.asarray(points, np.float64).reshape(-1, 2))


def run_figures(result: _PathLike, out: _PathLike, *, memory: Optional[_PathLike] = None,
                episodes: int = 4) -> Dict[str, Path]:
    """Writes, for the model's episodes in an evaluation's result.json (`mlr evaluate`):
    OUT/commands.png, each command the model gave beside the expert's at the same
    states (the paper's Fig. 13; the episodes keep both where the evaluation had an
    expert), and for the forklift OUT/where_am_i.png: how far along the route the
    recognised memory sample was (from its recorded pose) against how far the forklift
    was. `memory`: the demonstrations' root (default: the model's, from its card).
    Returns the paths written; a figure without its data is left out with a reason in
    ``paths["skipped"]``."""
    data = json.loads(Path(result).read_text())
    runs = [r for r in data["results"] if r.get("recognizes")]
    if not runs:
        raise ValueError(f"plot run: {result} holds no run of a model (mlr evaluate writes one)")
    run = runs[0]
    chosen = run["episodes"][:episodes]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    paths: Dict[str, Path] = {}
    skipped: List[str] = []

    with_labels = [e for e in chosen if e.get("expert_actions")]
    if with_labels:
        width = len(with_labels[0]["actions"][0])
        fig, axes = plt.subplots(width, len(with_labels), figsize=(4 * len(with_labels), 2.2 * width), squeeze=False)
        names = ["velocity (m/s)", "angular velocity (rad/s)", "fork (m)"] if width == 3 else \
            [f"action {k}" for k in range(width)]
        for column, e in enumerate(with_labels):
            a, x = np.asarray(e["actions"]), np.asarray(e["expert_actions"])
            for k in range(width):
                ax = axes[k, column]
                ax.plot(x[:, k], color="#555555", linewidth=1.2, label="expert")
                ax.plot(a[:, k], color="#1f77b4", linewidth=0.9, label="recognised")
                ax.set_ylabel(names[k], fontsize=8)
                if k == 0:
                    ax.set_title(f"seed {e['seed']}", fontsize=9)
                    ax.legend(fontsize=7)
            axes[-1, column].set_xlabel("step")
        fig.tight_layout()
        paths["commands"] = out / "commands.png"
        fig.savefig(paths["commands"], dpi=90)
        plt.close(fig)
    else:
        skipped.append("commands: the episodes hold no expert commands (evaluate with an expert)")

    setup = data.get("setup", {})
    model_path = setup.get("model")
    root = Path(memory) if memory is not None else None
    if root is None and model_path and Path(model_path).is_file():
        card_memory = Model.load(model_path).card.get("memory")
        root = Path(card_memory) if card_memory else None
    if setup.get("env") in (None, "mlr/Forklift-v0") and root is not None and root.is_dir() and \
            all(e.get("matched") and e.get("trajectory") for e in chosen):
        import gymnasium

        import mlr.envs  # noqa: F401

        poses = Memory.open(root).outputs("pose")[:, :2].astype(np.float64)
        env = gymnasium.make("mlr/Forklift-v0", task=setup.get("task") or "route", camera=False)
        fig, ax = plt.subplots(figsize=(6, 5))
        for e in chosen:
            env.reset(seed=int(e["seed"]))
            route = env.unwrapped.sim.route
            own = route_position(route, np.asarray(e["trajectory"], np.float64)[: len(e["matched"])])
            recognised = route_position(route, poses[np.asarray(e["matched"], int)])
            ax.plot(own, recognised, linewidth=1, label=f"seed {e['seed']}")
        top = float(ax.get_xlim()[1])
        ax.plot([0, top], [0, top], color="#999999", linewidth=0.8, linestyle="--", label="where it was")
        ax.set_xlabel("the forklift's own position along the route (m)")
        ax.set_ylabel("the recognised sample's position (m)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        paths["where_am_i"] = out / "where_am_i.png"
        fig.savefig(paths["where_am_i"], dpi=90)
        plt.close(fig)
        env.close()
    else:
        skipped.append("where_am_i: needs a forklift run with its matched samples and the memory's poses "
                       "(--memory ROOT)")
    if skipped:
        paths["skipped"] = skipped  # type: ignore[assignment]
    return paths

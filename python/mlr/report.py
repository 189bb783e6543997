"""The evaluation report: a JSON result and a Markdown page with plots (success per
seed, each trajectory on the map beside the demonstrations, the recognised memory index
over time)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import List, Optional

import numpy as np

from mlr.evaluate import table


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _color(episode: dict) -> str:
    """green: success, red: collision, yellow: neither (time out), grey: the
    environment reports no success."""
    if episode["success"]:
        return "#2a9d46"
    if episode["collision"]:
        return "#c0392b"
    return "#9e9e9e" if episode["success"] is None else "#e0a800"


def write_report(out: Path, results: List[dict], *, title: str, setup: dict, env=None,
                 demonstrations: Optional[List[np.ndarray]] = None) -> dict:
    """Writes OUT/result.json, OUT/report.md and its plots; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "result.json", "markdown": out / "report.md"}
    (out / "result.json").write_text(json.dumps({"setup": setup, "results": results}, indent=2))
    plt = _pyplot()
    figures = []

    # success per seed, one row per policy
    fig, ax = plt.subplots(figsize=(9, 0.9 + 0.45 * len(results)))
    for row, r in enumerate(results):
        seeds = [e["seed"] for e in r["episodes"]]
        colors = [_color(e) for e in r["episodes"]]
        ax.scatter(range(len(seeds)), [row] * len(seeds), c=colors, marker="s", s=60)
    ax.set_yticks(range(len(results)), [r["name"] for r in results])
    ax.set_xlabel("held-out episode\n(green: success, red: collision, yellow: time out, grey: success not reported)")
    ax.set_ylim(-0.7, len(results) - 0.3)
    fig.tight_layout()
    fig.savefig(out / "success.png", dpi=100)
    plt.close(fig)
    figures.append(("Success per seed", "success.png"))

    # trajectories on the map
    if env is not None and hasattr(env.unwrapped, "render_map"):
        size = 600
        image = env.unwrapped.render_map(size, size)
        scale = size / 20.0
        fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 4.4))
        axes = np.atleast_1d(axes)
        for ax, r in zip(axes, results):
            ax.imshow(image)
            for d in demonstrations or []:
                ax.plot(d[:, 0] * scale, size - d[:, 1] * scale, color="white", alpha=0.5, linewidth=1)
            for e in r["episodes"]:
                t = np.asarray(e["trajectory"])
                if len(t):
                    color = _color(e)
                    ax.plot(t[:, 0] * scale, size - t[:, 1] * scale, color=color, linewidth=1.2)
            ax.set_title(r["name"], fontsize=10)
            ax.axis("off")
        fig.tight_layout()
        fig.savefig(out / "trajectories.png", dpi=90)
        plt.close(fig)
        figures.append(("Trajectories (white: the demonstrations)", "trajectories.png"))

    # the recognised memory index over time
    recognizing = [r for r in results if r.get("recognizes") and any(e["matched"] for e in r["episodes"])]
    if recognizing:
        r = recognizing[0]
        fig, ax = plt.subplots(figsize=(8, 3))
        for e in r["episodes"][:6]:
            ax.plot(e["matched"], linewidth=1, label=f"seed {e['seed']}")
        ax.set_xlabel("step")
        ax.set_ylabel("recognised memory sample")
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        fig.savefig(out / "memory_index.png", dpi=100)
        plt.close(fig)
        figures.append((f"The recognised memory index over time ({r['name']})", "memory_index.png"))

    lines = [f"# {title}", ""]
    lines += [f"- {k}: {v}" for k, v in setup.items()]
    lines += ["", table(results), ""]
    for caption, name in figures:
        lines += [f"## {caption}", "", f"![{caption}]({name})", ""]
    (out / "report.md").write_text("\n".join(lines))
    return paths

"""mlr plot: the paper's figures as files, from a model (eigenspace) or an evaluation
(run); mlr.plots draws them."""

from __future__ import annotations

import argparse
from pathlib import Path

from mlr.cli.args import CliError


def cmd_eigenspace(args: argparse.Namespace) -> int:
    from mlr import plots

    model = Path(args.model)
    if not model.is_file():
        raise CliError(f"{model}: no such model file")
    out = Path(args.out) if args.out else model.with_suffix("").parent / (model.stem + "-figures")
    paths = plots.eigenspace_figures(model, out, count=args.count, memory=args.memory, query=args.query)
    for name, path in paths.items():
        print(f"{name:22s} {path}")
    if "search" not in paths:
        print("search                 (not drawn: the model's memory is not here; give --memory ROOT)")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from mlr import plots

    result = Path(args.result)
    if result.is_dir():
        result = result / "result.json"
    if not result.is_file():
        raise CliError(f"{args.result}: no result.json (mlr evaluate writes one in its report folder)")
    out = Path(args.out) if args.out else result.parent
    paths = plots.run_figures(result, out, memory=args.memory, episodes=args.episodes)
    for name, path in paths.items():
        if name == "skipped":
            for reason in path:
                print(f"not drawn: {reason}")
        else:
            print(f"{name:22s} {path}")
    return 0


def add_plot_parser(sub) -> None:
    plot = sub.add_parser("plot", help="the paper's figures: a model's eigen-images and spectrum, a run's commands")
    verbs = plot.add_subparsers(dest="verb", required=True, metavar="WHAT")
    e = verbs.add_parser("eigenspace", help="mean image, eigen-images, spectrum, a query and each metric's match")
    e.add_argument("model", help="a model file")
    e.add_argument("-o", "--out", help="folder for the PNG files (default MODEL-figures/ beside it)")
    e.add_argument("--memory", help="the memory the query and matches come from (default: the model's)")
    e.add_argument("--count", type=int, default=7, help="eigen-images per figure (default 7)")
    e.add_argument("--query", type=int, help="the stored sample used as the query (default: mid last recording)")
    e.set_defaults(run=cmd_eigenspace)
    r = verbs.add_parser("run", help="recognised against expert commands, and where the forklift thought it was")
    r.add_argument("result", help="an evaluation's result.json or its folder (mlr evaluate -o)")
    r.add_argument("-o", "--out", help="folder for the PNG files (default: the result's)")
    r.add_argument("--memory", help="the demonstrations' root, for their poses (default: the model's)")
    r.add_argument("--episodes", type=int, default=4, help="episodes drawn (default 4)")
    r.set_defaults(run=cmd_run)

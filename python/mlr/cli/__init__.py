"""The mlr command line. Each module registers its commands (learn: models; memory:
recordings; run: collect, evaluate, demo; improve: corrections; teach: the browser
station; plot: the paper's figures; interop: import and export) and calls the library; main() turns errors into messages and exit statuses."""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

import mlr
from mlr.cli.args import CliError
from mlr.cli.improve import add_improve_parser
from mlr.cli.interop import add_interop_parsers
from mlr.cli.learn import add_learn_parsers
from mlr.cli.memory import add_memory_parser
from mlr.cli.plot import add_plot_parser
from mlr.cli.run import add_run_parsers
from mlr.cli.teach import add_teach_parser

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mlr", description="Memory, Learning and Recognition: learning from demonstration.")
    parser.add_argument("--version", action="version", version=f"mlr {mlr.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_learn_parsers(sub)
    add_memory_parser(sub)
    add_interop_parsers(sub)
    add_run_parsers(sub)
    add_teach_parser(sub)
    add_improve_parser(sub)
    add_plot_parser(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    name = f"{args.command} {args.verb}" if getattr(args, "verb", None) else args.command
    try:
        return args.run(args)
    except CliError as e:
        print(f"mlr {name}: {e}", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError, ImportError) as e:
        print(f"mlr {name}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"mlr {name}: interrupted", file=sys.stderr)
        return 130

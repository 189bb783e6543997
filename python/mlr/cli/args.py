"""What the mlr command's parts share: the user-error exception and argument types."""

from __future__ import annotations

import argparse
import re
from typing import List


class CliError(Exception):
    """A user error: printed without a traceback, exit status 2."""


def size(text: str) -> tuple:
    """HEIGHTxWIDTH, e.g. 60x80."""
    match = re.fullmatch(r"(\d+)x(\d+)", text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected HEIGHTxWIDTH such as 60x80, got {text!r}")
    return int(match.group(1)), int(match.group(2))


def crop(text: str) -> tuple:
    """TOP,LEFT,HEIGHT,WIDTH in pixels, e.g. 70,40,50,80."""
    match = re.fullmatch(r"(\d+),(\d+),(\d+),(\d+)", text.replace(" ", ""))
    if not match or int(match.group(3)) < 1 or int(match.group(4)) < 1:
        raise argparse.ArgumentTypeError(f"expected TOP,LEFT,HEIGHT,WIDTH such as 70,40,50,80, got {text!r}")
    return tuple(int(g) for g in match.groups())


def floats(text: str) -> List[float]:
    """Numbers separated by commas."""
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def fusion(text: str) -> List[tuple]:
    """CHANNEL[:WEIGHT],... as (channel, weight) pairs (weight 1 if left out)."""
    try:
        out = []
        for item in text.split(","):
            name, _, weight = item.partition(":")
            out.append((name.strip(), float(weight) if weight else 1.0))
        return out
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected CHANNEL[:WEIGHT],..., got {text!r}") from None


def inputs(text: str) -> List[tuple]:
    """CHANNEL[:WEIGHT],... as (channel, weight or None) pairs: mlr.Model.learn's inputs."""
    from mlr.model import parse_inputs

    try:
        return parse_inputs(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).replace("Model.learn: ", "")) from None

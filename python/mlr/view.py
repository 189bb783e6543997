"""mlr.View: one input of Model.learn, a channel seen one way, with its weight.

An image channel can be seen several ways at once: the pallet task learns from the
camera's colour key at 30 x 40 (where the pallet is, from across the hall) beside a
full-resolution crop of the image's lower centre in red excess (the pockets' offset to
the centimetre). Each view is a part of the fused transform
(``mlr.Preprocess.image_part``); each is scaled to a total variance of 1 by the data
and then multiplied by its weight, as every fused input is."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from mlr import _core


@dataclass(frozen=True)
class View:
    """A channel as an input of Model.learn.

    channel: the recording channel read. weight: its weight in a fused input (None:
    unweighted, which for one image alone means it is learned as bytes). For image
    channels: color, the conversion ("none", "gray", "red_excess" or
    "key:R,G,B,TOLERANCE"; see mlr.Preprocess.image), crop, the rectangle (top, left,
    height, width) read, resize, the (height, width) it is resized to, normalize,
    whether each of its channels is standardised per image (mean 0, standard deviation
    1: a light's level and colour, gains per channel, cancel; see
    mlr.Preprocess.image_part); None takes Model.learn's own gray, crop, resize (or
    max_pixels) and normalize options.
    """

    channel: str
    weight: Optional[float] = None
    color: Optional[str] = None
    crop: Optional[Tuple[int, int, int, int]] = None
    resize: Optional[Tuple[int, int]] = None
    normalize: Optional[bool] = None

    def __post_init__(self) -> None:
        if not isinstance(self.channel, str) or not self.channel:
            raise ValueError(f"View: expected a channel name, got {self.channel!r}")
        if self.weight is not None:
            try:
                weight = float(self.weight)
            except (TypeError, ValueError):
                raise ValueError(f"View {self.channel!r}: expected a number as its weight, got {self.weight!r}") from None
            if not (np.isfinite(weight) and weight >= 0):
                raise ValueError(f"View {self.channel!r}: expected a weight >= 0, got {self.weight!r}")
            object.__setattr__(self, "weight", weight)
        if self.normalize is not None and not isinstance(self.normalize, (bool, np.bool_)):
            raise ValueError(f"View {self.channel!r}: expected normalize True or False, got {self.normalize!r}")
        if self.normalize is not None:
            object.__setattr__(self, "normalize", bool(self.normalize))
        if self.color is not None:
            try:  # the one parser of conversion names is the C++ one
                _core.Preprocess.image(1, 1, 3, color=self.color)
            except (TypeError, ValueError) as e:
                raise ValueError(f"View {self.channel!r}: {e}".replace("Preprocess: ", "")) from None
        for name, value, n in (("crop", self.crop, 4), ("resize", self.resize, 2)):
            if value is None:
                continue
            try:
                numbers = tuple(int(v) for v in value)
            except (TypeError, ValueError):
                numbers = ()
            if len(numbers) != n or min(numbers) < 0 or (name == "resize" and min(numbers) < 1):
                shape = "(top, left, height, width)" if name == "crop" else "(height, width) of at least 1"
                raise ValueError(f"View {self.channel!r}: expected {name} {shape}, got {value!r}")
            object.__setattr__(self, name, numbers)

    @property
    def shapes_image(self) -> bool:
        """Whether it says how to see an image (colour, crop, size or normalisation)."""
        return (self.color is not None or self.crop is not None or self.resize is not None
                or self.normalize is not None)

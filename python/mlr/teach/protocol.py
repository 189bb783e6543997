"""The teaching page's messages: what a client may send, checked before anything acts
on it, and the tags of the binary frames the station sends back.

Every client message is a JSON object with a "type"; anything else (binary data, text
that is not JSON, an unknown type, a field of the wrong type or out of range, a message
over MAX_MESSAGE_BYTES) becomes a ProtocolError whose text goes back to the client.
Nothing a client sends reaches the station unchecked.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Dict

MAX_MESSAGE_BYTES = 16 * 1024
LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")  # a recording's folder name

# binary frames to the page: one tag byte, then the image's bytes (JPEG or PNG)
FRAME_CAMERA = 1   # the live camera
FRAME_MATCH = 2    # the memory frame recognition matched
FRAME_BROWSE = 3   # a recording's sample, for the recording browser
FRAME_MEAN = 4     # the learned mean image
FRAME_EIGEN = 5    # an eigen-image: the tag byte, then one byte of its index, then PNG


class ProtocolError(ValueError):
    """A client message that is malformed or not allowed; its text goes to the client."""


def _number(message: Dict[str, Any], key: str, low: float, high: float, default=None) -> float:
    value = message.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"{message['type']}: expected a number for {key!r}, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value) or value < low or value > high:
        raise ProtocolError(f"{message['type']}: expected {key!r} in [{low:g}, {high:g}], got {value!r}")
    return value


def _integer(message: Dict[str, Any], key: str, low: int, high: int, default=None) -> int:
    value = message.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ProtocolError(f"{message['type']}: expected an integer for {key!r}, got {type(value).__name__}")
    if value < low or value > high:
        raise ProtocolError(f"{message['type']}: expected {key!r} in [{low}, {high}], got {value}")
    return value


def _flag(message: Dict[str, Any], key: str, default: bool = False) -> bool:
    value = message.get(key, default)
    if not isinstance(value, bool):
        raise ProtocolError(f"{message['type']}: expected true or false for {key!r}, got {type(value).__name__}")
    return value


def _text(message: Dict[str, Any], key: str, limit: int = 200, default: str = "") -> str:
    value = message.get(key, default)
    if not isinstance(value, str) or len(value) > limit:
        raise ProtocolError(f"{message['type']}: expected a string of at most {limit} characters for {key!r}")
    return value


def _label(message: Dict[str, Any]) -> str:
    value = _text(message, "recording", 128)
    if not LABEL.match(value):
        raise ProtocolError(f"{message['type']}: expected a recording name (letters, digits, . _ -), got {value!r}")
    return value


def _command(m):
    return {"linear": _number(m, "linear", -1.0, 1.0), "angular": _number(m, "angular", -1.0, 1.0),
            "fork": _number(m, "fork", -1.0, 1.0, 0.0), "takeover": _flag(m, "takeover"),
            "seq": _integer(m, "seq", 0, 2**53, 0)}


# type -> the checked fields (None: a message without fields)
_FIELDS = {
    # linear and angular are fractions of the action space's range; fork: -1 lower,
    # +1 raise, 0 hold. takeover: the person drives while the model would.
    "command": _command,
    "claim": None,                                          # become the driver if nobody is
    "reset": lambda m: {"seed": None if m.get("seed") is None else _integer(m, "seed", 0, 2**62),
                        "task": _text(m, "task", 16, "") or None,
                        "height": _integer(m, "height", 8, 2048, 0) if "height" in m else None,
                        "width": _integer(m, "width", 8, 2048, 0) if "width" in m else None},
    "record": lambda m: {"on": _flag(m, "on"), "rate_hz": _number(m, "rate_hz", 0.05, 100.0, 10.0)},
    "learn": lambda m: {"inputs": _text(m, "inputs", 200)},
    "mode": lambda m: {"mode": _text(m, "mode", 16)},
    "stop": None,
    "recordings": None,
    "browse": lambda m: {"recording": _label(m), "index": _integer(m, "index", 0, 2**31)},
    "ping": lambda m: {"t": _number(m, "t", -1e300, 1e300, 0.0)},
}
MODES = ("drive", "auto")
TASKS = ("route", "pallet")


def parse(text) -> Dict[str, Any]:
    """The checked message of one text frame from a client. Raises ProtocolError."""
    if not isinstance(text, str):
        raise ProtocolError("expected a JSON text message, got binary data")
    if len(text) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"expected a message of at most {MAX_MESSAGE_BYTES} bytes, got {len(text)}")
    try:
        message = json.loads(text)
    except ValueError as e:
        raise ProtocolError(f"expected JSON, got {text[:40]!r}: {e}") from None
    except RecursionError:
        raise ProtocolError("expected a flat JSON object, got one nested too deeply") from None
    if not isinstance(message, dict):
        raise ProtocolError(f"expected a JSON object, got {type(message).__name__}")
    kind = message.get("type")
    if not isinstance(kind, str) or kind not in _FIELDS:
        raise ProtocolError(f"expected a type among {', '.join(sorted(_FIELDS))}, got {kind!r}")
    fields = _FIELDS[kind]
    out = {"type": kind}
    if fields is not None:
        out.update(fields(message))
    if kind == "reset" and out["task"] is not None and out["task"] not in TASKS:
        raise ProtocolError(f"reset: expected a task among {', '.join(TASKS)}, got {out['task']!r}")
    if kind == "reset" and (out["height"] is None) != (out["width"] is None):
        raise ProtocolError("reset: expected both height and width, or neither")
    if kind == "mode" and out["mode"] not in MODES:
        raise ProtocolError(f"mode: expected one of {', '.join(MODES)}, got {out['mode']!r}")
    return out

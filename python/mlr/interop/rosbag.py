"""ROS 1 bags and ROS 2 bags (sqlite3 and MCAP) read into a memory, without a ROS
installation, by the rosbags library.

One bag becomes one recording. Its samples follow an image topic (sensor_msgs/Image,
honouring the encoding, the row padding ``step`` and the byte order, or
CompressedImage): each image, or with ``rate_hz`` the first image at or after each
tick of that rate, is one sample, and every other chosen topic contributes the
message nearest to it in time, if one is within ``tolerance_s``; an image with a topic
that has none is dropped and counted. A message's time is its header's stamp where it
has a header with a stamp (``clock="header"``), else, and with ``clock="bag"``, the
time the bag recorded it.

Topics become numeric channels by fields: a Twist's command is (linear.x, angular.z),
a TwistStamped's the same inside ``twist``, a Range's its ``range``, an Odometry's (x,
y, yaw), std_msgs Float32/Float64 their ``data``, a JointState its ``position``; any
message's fields can be named instead, dotted and indexed ("pose.pose.position.x",
"axes[1]").
"""

from __future__ import annotations

import bisect
import math
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from mlr import _core
from mlr.interop.staging import Episode, RequestError, positive_rate, safe_label, write_episodes

_PathLike = Union[str, "os.PathLike[str]"]

DEFAULT_TOLERANCE_S = 0.05
# what each known message type contributes when no fields are named
DEFAULT_FIELDS = {
    "geometry_msgs/msg/Twist": ["linear.x", "angular.z"],
    "geometry_msgs/msg/TwistStamped": ["twist.linear.x", "twist.angular.z"],
    "sensor_msgs/msg/Range": ["range"],
    "nav_msgs/msg/Odometry": ["pose.pose.position.x", "pose.pose.position.y", "yaw(pose.pose.orientation)"],
    "std_msgs/msg/Float32": ["data"],
    "std_msgs/msg/Float64": ["data"],
    "std_msgs/msg/Float32MultiArray": ["data"],
    "std_msgs/msg/Float64MultiArray": ["data"],
    "sensor_msgs/msg/JointState": ["position"],
}
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
# sensor_msgs/Image encodings: (channels, dtype, whether RGB order is to be reversed)
ENCODINGS = {"rgb8": (3, "u1", False), "bgr8": (3, "u1", True), "rgba8": (4, "u1", False),
             "bgra8": (4, "u1", True), "mono8": (1, "u1", False), "8UC1": (1, "u1", False),
             "8UC3": (3, "u1", True)}
SIXTEEN_BIT = ("mono16", "16UC1", "16SC1", "32FC1")  # depth: not an 8-bit image channel


def _rosbags():
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError:
        raise ImportError("mlr: ROS bags need rosbags: pip install 'mlr[ros]'") from None
    return rosbags


def _open(path: Path):
    _rosbags()
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise FileNotFoundError(f"{path}: no such bag")
    reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    try:
        reader.open()
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{path}: not a bag ({e})") from None
    except ImportError:  # a compression library rosbags needs for this bag
        raise
    except Exception as e:  # AnyReaderError, and whatever the storage readers raise on damaged data
        raise _core.FormatError(f"{path}: not a readable bag ({type(e).__name__}: {e})") from None
    return reader


def _field(message, path: str, where: str) -> List[float]:
    """A dotted, indexed field of a message as numbers: 'linear.x', 'axes[1]', 'position',
    'yaw(pose.pose.orientation)' (a quaternion's heading). ValueError naming the field
    where it is not there or not numbers."""
    try:
        return _numbers(message, path, where)
    except (AttributeError, TypeError, ValueError) as e:
        if isinstance(e, ValueError) and str(e).startswith(where):
            raise
        raise ValueError(f"{where}: field {path!r} is not numbers ({type(e).__name__}: {e})") from None


def _numbers(message, path: str, where: str) -> List[float]:
    if path.startswith("yaw(") and path.endswith(")"):
        q = message
        for part in path[4:-1].split("."):
            q = getattr(q, part)
        return [math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))]
    value = message
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if not hasattr(value, name):
            fields = ", ".join(getattr(value, "__dataclass_fields__", {}) or dir(value))
            raise ValueError(f"{where}: no field {name!r} in {path!r} (there are {fields})")
        value = getattr(value, name)
        while rest:
            index, _, rest = rest.partition("]")
            rest = rest.lstrip("[")
            try:
                value = value[int(index)]
            except (ValueError, IndexError, TypeError):
                raise ValueError(f"{where}: {path!r}: no element [{index}]") from None
    values = np.asarray(value, dtype=np.float64).reshape(-1) if not isinstance(value, (int, float, bool)) \
        else np.asarray([value], np.float64)
    return values.tolist()


def _stamp(message, bag_ns: int, clock: str) -> float:
    header = getattr(message, "header", None)
    if clock == "header" and header is not None:
        stamp = header.stamp
        t = int(stamp.sec) * 10 ** 9 + int(getattr(stamp, "nanosec", getattr(stamp, "nsec", 0)))
        if t > 0:
            return t / 1e9
    return bag_ns / 1e9


def _image(message, msgtype: str, where: str) -> np.ndarray:
    if msgtype.endswith("CompressedImage"):
        import io

        from PIL import Image

        try:
            with Image.open(io.BytesIO(bytes(message.data))) as picture:
                if picture.mode not in ("L", "1", "P", "RGB", "RGBA", "CMYK", "YCbCr", "LA", "PA"):
                    raise _core.FormatError(f"{where}: a {picture.mode} image (16-bit or float, e.g. depth); mlr's "
                                            "image channels hold 8-bit gray or RGB")
                image = np.asarray(picture.convert("L" if picture.mode in ("L", "1", "LA") else "RGB"))
        except _core.FormatError:
            raise
        except Exception as e:  # Pillow's errors, its decompression-bomb guard included
            raise _core.FormatError(f"{where}: not a readable {message.format!r} image ({type(e).__name__}: "
                                    f"{e})") from None
        return image[:, :, None] if image.ndim == 2 else image
    encoding = str(message.encoding)
    if encoding in SIXTEEN_BIT:
        raise _core.FormatError(f"{where}: a {encoding} image (depth); mlr's image channels hold 8-bit gray or RGB, "
                                "and a depth image is not imported by reducing it to 8 bits")
    if encoding not in ENCODINGS:
        raise _core.FormatError(f"{where}: image encoding {encoding!r} is not one of {', '.join(ENCODINGS)}")
    channels, dtype, reverse = ENCODINGS[encoding]
    h, w, step = int(message.height), int(message.width), int(message.step)
    item = np.dtype(dtype).itemsize
    data = np.asarray(message.data, np.uint8)
    if h < 1 or w < 1 or step < w * channels * item or data.size < step * (h - 1) + w * channels * item:
        raise _core.FormatError(f"{where}: a {w} x {h} {encoding} image with step {step} needs "
                                f"{step * h} bytes, got {data.size}")
    rows = np.lib.stride_tricks.as_strided(data, (h, w * channels * item), (step, 1))  # the row padding left out
    pixels = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder(">" if message.is_bigendian else "<"))
    image = pixels.reshape(h, w, channels)
    if reverse:
        image = image[:, :, [2, 1, 0, 3][:channels]]
    return np.ascontiguousarray(image[:, :, :3] if channels == 4 else image)


def _parse_topic(spec: str) -> Tuple[str, str, Optional[List[str]]]:
    """'NAME=TOPIC' or 'NAME=TOPIC:FIELD,FIELD' -> (name, topic, fields or None)."""
    name, sep, rest = spec.partition("=")
    if not sep or not name or not rest:
        raise RequestError(f"import rosbag: expected a topic as NAME=TOPIC[:FIELD,...], got {spec!r}")
    topic, _, fields = rest.partition(":")
    return name, topic, [f.strip() for f in fields.split(",") if f.strip()] or None


def import_rosbag(source: _PathLike, root: _PathLike, *, image: str, command: Optional[str] = None,
                  topics: Sequence[str] = (), tolerance_s: float = DEFAULT_TOLERANCE_S,
                  rate_hz: Optional[float] = None, clock: str = "header", label: Optional[str] = None,
                  image_channel: str = "camera", progress: bool = False) -> dict:
    """Imports one bag (a ROS 1 .bag file, a ROS 2 bag folder, or a .mcap or .db3 file)
    into the memory at root as one recording.

    image: the image topic the samples follow. command: the topic recorded as "action"
    ("TOPIC" with its type's fields, or "TOPIC:FIELD,..."). topics: more channels, each
    "NAME=TOPIC[:FIELD,...]" (e.g. "ir=/range", "pose=/odom"). See the module's
    docstring for alignment and clocks. Raises FileNotFoundError, mlr.FormatError for
    an unreadable bag or message (naming the topic and message), ValueError for a topic
    or field that is not there (naming what is); the memory is left as it was. Returns
    {"recordings": [path], "samples": count, "dropped": {reason: count}}.
    """
    path = Path(source)
    if clock not in ("header", "bag"):
        raise RequestError(f"import rosbag: expected clock 'header' or 'bag', got {clock!r}")
    if rate_hz is not None:
        rate_hz = positive_rate(rate_hz, "import rosbag")
    if not (isinstance(tolerance_s, (int, float)) and 0 < tolerance_s < 1e6):
        raise RequestError(f"import rosbag: expected a tolerance > 0 s, got {tolerance_s!r}")
    wanted: List[Tuple[str, str, Optional[List[str]]]] = []
    if command is not None:
        topic, _, fields = command.partition(":")
        wanted.append(("action", topic, [f.strip() for f in fields.split(",") if f.strip()] or None))
    wanted += [_parse_topic(t) for t in topics]
    names = [image_channel] + [n for n, _, _ in wanted]
    if len(set(names)) != len(names):
        raise RequestError(f"import rosbag: a channel is named twice in {', '.join(names)}")
    reader = _open(path)
    try:
        available = {c.topic: c.msgtype for c in reader.connections}

        def connections(topic: str):
            chosen = [c for c in reader.connections if c.topic == topic]
            if not chosen:
                listed = ", ".join(f"{t} ({m})" for t, m in sorted(available.items())) or "none"
                raise RequestError(f"import rosbag: {path} has no topic {topic!r}; it has {listed}")
            return chosen

        image_connections = connections(image)
        image_type = image_connections[0].msgtype
        if image_type not in IMAGE_TYPES:
            raise RequestError(f"import rosbag: {image!r} is {image_type}, expected one of {', '.join(IMAGE_TYPES)}")
        # pass 1: the other topics' values and times (small), kept in time order
        series: Dict[str, Tuple[List[float], List[List[float]]]] = {}
        used: Dict[str, set] = {}
        for name, topic, fields in wanted:
            chosen = connections(topic)
            msgtype = chosen[0].msgtype
            fields = fields or DEFAULT_FIELDS.get(msgtype)
            if not fields:
                raise RequestError(f"import rosbag: name the fields of {topic!r} ({msgtype}), e.g. {name}={topic}:FIELD")
            times, values = [], []
            for number, (connection, bag_ns, raw) in enumerate(_messages(reader, chosen, path, topic)):
                where = f"{path}: {topic} message {number}"
                message = _deserialize(reader, raw, connection.msgtype, where)
                row = [v for f in fields for v in _field(message, f, where)]
                if values and len(row) != len(values[0]):
                    raise _core.FormatError(f"{where}: {len(row)} values, the messages before had {len(values[0])}")
                if not all(math.isfinite(v) for v in row):
                    raise _core.FormatError(f"{where}: a value that is not finite in {fields}")
                times.append(_stamp(message, bag_ns, clock))
                values.append(row)
            if not values:
                raise RequestError(f"import rosbag: {path}: topic {topic!r} has no messages")
            order = np.argsort(times, kind="stable")
            series[name] = ([times[i] for i in order], [values[i] for i in order])
            used[name] = set()
        # pass 2: the images, each matched with the nearest message of every other topic
        total = sum(c.msgcount for c in image_connections)
        first = _first_image(reader, image_connections, image_type, path, image)
        h, w, c = first.shape
        channels = [_core.Channel.image(image_channel, h, w, c)]
        channels += [_core.Channel.numeric(name, [len(series[name][1][0])], "float64") for name, _, _ in wanted]
        channels.append(_core.Channel.numeric("image_index", [1], "int64"))
        dropped: Dict[str, int] = {}
        counts = {"images": 0}

        def samples():
            due = None
            for number, (connection, bag_ns, raw) in enumerate(_messages(reader, image_connections, path, image)):
                counts["images"] += 1
                where = f"{path}: {image} message {number}"
                message = _deserialize(reader, raw, connection.msgtype, where)
                t = _stamp(message, bag_ns, clock)
                if rate_hz is not None:
                    if due is not None and t < due - 1e-6:  # 1 us: above float64's resolution of epoch times
                        dropped["images between the rate's ticks"] = dropped.get("images between the rate's ticks", 0) + 1
                        continue
                    due = (t if due is None else due) + 1.0 / rate_hz
                    while due <= t + 1e-6:
                        due += 1.0 / rate_hz
                values = {}
                for name, _, _ in wanted:
                    times, rows = series[name]
                    k = bisect.bisect_left(times, t)
                    best = min((j for j in (k - 1, k) if 0 <= j < len(times)), key=lambda j: abs(times[j] - t))
                    if abs(times[best] - t) > tolerance_s:
                        reason = f"images with no {name} message within {tolerance_s:g} s"
                        dropped[reason] = dropped.get(reason, 0) + 1
                        values = None
                        break
                    values[name] = np.asarray(rows[best], np.float64)
                    used[name].add(best)
                if values is None:
                    continue
                picture = _image(message, connection.msgtype, where)
                if picture.shape != (h, w, c):
                    raise _core.FormatError(f"{where}: an image of {picture.shape}, the first was {(h, w, c)}")
                values[image_channel] = picture
                values["image_index"] = np.asarray([number], np.int64)
                yield t, values
            for name, topic, _ in wanted:
                unused = len(series[name][0]) - len(used[name])
                if unused:
                    dropped[f"{topic} messages nearest to no image"] = unused

        source = {"format": "rosbag", "bag": str(path.resolve()), "ros": 2 if reader.is2 else 1,
                  "image": {"topic": image, "type": image_type},
                  "topics": {name: {"topic": topic, "type": available[topic],
                                    "fields": fields or DEFAULT_FIELDS.get(available[topic])}
                             for name, topic, fields in wanted},
                  "clock": clock, "tolerance_s": tolerance_s, "rate_hz": rate_hz}
        episode = Episode(safe_label(label or path.name.removesuffix(".bag")), channels, samples(), source,
                          rate_hz=float(rate_hz) if rate_hz else _rate(reader, image_connections), length=total,
                          dropped=dropped)
        try:
            report = write_episodes(root, [episode], what=path.name, total=total, labels=[episode.label],
                                    progress=progress)
        except _core.FormatError as e:
            if "no sample to record" in str(e) and clock == "header" and wanted:
                raise _core.FormatError(f"{e}; where a topic has no header (a Twist) its time is the bag's while "
                                        "the images' is their stamp: if those clocks differ, use clock='bag'") from None
            raise
        report["images"] = counts["images"]
        return report
    finally:
        reader.close()


def _messages(reader, connections, path: Path, topic: str):
    """The topic's messages in time order; anything the storage readers raise on torn
    data (their own errors, struct, overflow, decoding) is a FormatError naming where."""
    iterator = reader.messages(connections=connections)
    number = 0
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            return
        except Exception as e:
            raise _core.FormatError(f"{path}: {topic} message {number}: damaged bag ({type(e).__name__}: {e})") from None
        bag_ns = item[1]  # sqlite3 stores whatever a damaged file holds, bytes included
        if not isinstance(bag_ns, int) or isinstance(bag_ns, bool):
            raise _core.FormatError(f"{path}: {topic} message {number}: damaged bag (its time is a "
                                    f"{type(bag_ns).__name__}, expected whole nanoseconds)")
        number += 1
        yield item


def _deserialize(reader, raw, msgtype: str, where: str):
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as e:  # AnyReaderError, KeyError for unknown types, struct errors on short data
        raise _core.FormatError(f"{where}: cannot decode {msgtype} ({type(e).__name__}: {e})") from None


def _first_image(reader, connections, msgtype: str, path: Path, topic: str) -> np.ndarray:
    for connection, _, raw in _messages(reader, connections, path, topic):
        return _image(_deserialize(reader, raw, connection.msgtype, f"{path}: {topic} message 0"),
                      connection.msgtype, f"{path}: {topic} message 0")
    raise RequestError(f"import rosbag: {path}: topic {topic!r} has no messages")


def _rate(reader, connections) -> float:
    """The image topic's rate, about: its messages over the bag's span (the recording's
    nominal rate; each sample keeps its own time stamp)."""
    count = sum(c.msgcount for c in connections)
    seconds = (reader.end_time - 1 - reader.start_time) / 1e9  # end_time is the last message's time + 1 ns
    return float((count - 1) / seconds) if count > 1 and seconds > 0 else 0.0

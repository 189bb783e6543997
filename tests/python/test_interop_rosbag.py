"""ROS bags written by the tests with rosbags (ROS 1, ROS 2 MCAP and sqlite3): images
with row padding and BGR order, compressed images, Twist commands at another rate and
offset, Range and Odometry; imported with the expected count, alignment and values;
unmatched images dropped and counted; resampling; torn bags refused with the memory
left as it was."""

import io
import json
import math
import sys

import numpy as np
import pytest
from PIL import Image

if sys.version_info < (3, 10):  # rosbags (mlr[ros]) supports Python 3.10 and later only
    pytest.skip("rosbags needs Python >= 3.10", allow_module_level=True)

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

import mlr
from mlr.interop import import_rosbag

T0 = 1_700_000_000 * 10 ** 9
H, W = 6, 10
IMAGES = 30  # at 10 Hz
PAD = 4  # bytes of padding after each image row
ODOM_LATE = 13_000_000  # ns: odometry every 200 ms, 13 ms after the images


def picture(k):
    """Image k: an RGB ramp that moves with k."""
    y, x = np.mgrid[0:H, 0:W]
    return np.stack([(x * 20 + k) % 256, (y * 30 + 2 * k) % 256, np.full((H, W), 7 * k % 256)], -1).astype(np.uint8)


def command(t_s):
    return 0.1 + 0.5 * math.sin(t_s), 0.2 * math.cos(3 * t_s)


def messages(ts, ros1: bool, compressed: bool, gap=None):
    """(topic, time ns, message) of 3 s: images at 10 Hz (stamped), commands at 20 Hz
    (no header, 7 ms late; none in `gap` seconds), ranges at 10 Hz, odometry at 5 Hz."""
    T = ts.types
    out = []

    def header(t_ns, frame="base"):
        stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10 ** 9, nanosec=t_ns % 10 ** 9)
        return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame) if ros1 else \
            T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    for k in range(IMAGES):
        t = T0 + k * 100_000_000
        rgb = picture(k)
        if compressed:
            buffer = io.BytesIO()
            Image.fromarray(rgb).save(buffer, format="PNG")
            msg = T["sensor_msgs/msg/CompressedImage"](header=header(t), format="png",
                                                        data=np.frombuffer(buffer.getvalue(), np.uint8))
            out.append(("/camera/compressed", t + 30_000_000, msg))  # received 30 ms after its stamp
        else:
            rows = np.zeros((H, W * 3 + PAD), np.uint8)
            rows[:, : W * 3] = rgb[:, :, ::-1].reshape(H, W * 3)  # bgr8, padded rows
            msg = T["sensor_msgs/msg/Image"](header=header(t), height=H, width=W, encoding="bgr8", is_bigendian=0,
                                             step=W * 3 + PAD, data=rows.reshape(-1))
            out.append(("/camera/image_raw", t + 30_000_000, msg))
        Range = T["sensor_msgs/msg/Range"]
        out.append(("/range", t, Range(header=header(t), radiation_type=Range.INFRARED, field_of_view=0.1,
                                       min_range=0.05, max_range=5.0, range=1.0 + 0.1 * k)))
    V3 = T["geometry_msgs/msg/Vector3"]
    for k in range(60):
        t = T0 + k * 50_000_000 + 7_000_000
        if gap is not None and gap[0] <= (t - T0) / 1e9 <= gap[1]:
            continue
        v, w = command((t - T0) / 1e9)
        out.append(("/cmd_vel", t, T["geometry_msgs/msg/Twist"](linear=V3(x=v, y=0.0, z=0.0),
                                                                 angular=V3(x=0.0, y=0.0, z=w))))
    P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    for k in range(15):
        t = T0 + k * 200_000_000 + ODOM_LATE
        yaw = 0.1 * k
        pose = T["geometry_msgs/msg/Pose"](position=P(x=float(k), y=2.0 * k, z=0.0),
                                           orientation=Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
        out.append(("/odom", t, T["nav_msgs/msg/Odometry"](
            header=header(t, "odom"), child_frame_id="base",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)))))
    return sorted(out, key=lambda m: m[1])


def write_bag(path, kind, compressed=False, gap=None):
    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    writer = Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP if kind == "mcap"
                                                else StoragePlugin.SQLITE3)
    with writer as w:
        connections = {}
        for topic, t, msg in messages(ts, ros1, compressed, gap):
            if topic not in connections:
                connections[topic] = w.add_connection(topic, msg.__msgtype__, typestore=ts)
            raw = ts.serialize_ros1(msg, msg.__msgtype__) if ros1 else ts.serialize_cdr(msg, msg.__msgtype__)
            w.write(connections[topic], t, raw)
    return path


def bag_path(tmp_path, kind):
    return tmp_path / ("drive.bag" if kind == "ros1" else f"drive_{kind}")


@pytest.mark.parametrize("kind", ["ros1", "mcap", "sqlite3"])
def test_a_bag_imports_with_the_expected_samples_alignment_and_values(tmp_path, kind):
    bag = write_bag(bag_path(tmp_path, kind), kind)
    report = import_rosbag(bag, tmp_path / "memory", image="/camera/image_raw", command="/cmd_vel",
                           topics=["ir=/range", "pose=/odom"], tolerance_s=0.11)
    recording = mlr.Memory.open(tmp_path / "memory").recordings[0]
    assert report["samples"] == len(recording) == IMAGES and recording.label == bag.name.removesuffix(".bag")
    assert [c.name for c in recording.schema.channels] == ["camera", "action", "ir", "pose", "image_index"]
    stamps = T0 / 1e9 + np.arange(IMAGES) * 0.1  # the header's stamps, not the bag's receive times
    np.testing.assert_allclose(recording.time_stamps, stamps, atol=1e-6)
    for k in range(IMAGES):
        np.testing.assert_array_equal(recording.image("camera", k), picture(k))  # padding and BGR undone
    # each image's command: the Twist nearest in time (they come every 50 ms, 7 ms late)
    sent = np.arange(60) * 50_000_000 + 7_000_000  # ns after T0
    nearest = sent[np.abs(sent[None, :] - np.arange(IMAGES)[:, None] * 100_000_000).argmin(1)]
    expected = np.array([command(t / 1e9) for t in nearest])
    np.testing.assert_allclose(recording.numeric("action"), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(recording.numeric("ir")[:, 0], 1.0 + 0.1 * np.arange(IMAGES), atol=1e-6)
    pose = recording.numeric("pose")
    odometry = T0 / 1e9 + np.arange(15) * 0.2 + ODOM_LATE / 1e9
    odom = np.abs(odometry[None, :] - stamps[:, None]).argmin(1)  # the nearest, by brute force
    np.testing.assert_allclose(pose[:, 0], odom, atol=1e-9)
    np.testing.assert_allclose(pose[:, 1], 2.0 * odom, atol=1e-9)
    np.testing.assert_allclose(pose[:, 2], 0.1 * odom, atol=1e-9)  # yaw from the quaternion
    source = json.loads(recording.info["source"])
    assert source["format"] == "rosbag" and source["ros"] == (1 if kind == "ros1" else 2)
    assert source["topics"]["action"] == {"topic": "/cmd_vel", "type": "geometry_msgs/msg/Twist",
                                          "fields": ["linear.x", "angular.z"]}
    assert report["dropped"] == {"/cmd_vel messages nearest to no image": 30}


def test_compressed_images_the_bag_clock_named_fields_and_resampling(tmp_path):
    bag = write_bag(tmp_path / "c.bag", "ros1", compressed=True)
    report = import_rosbag(bag, tmp_path / "memory", image="/camera/compressed", command="/cmd_vel:angular.z",
                           topics=["odom_x=/odom:pose.pose.position.x,pose.pose.position.y"], clock="bag",
                           tolerance_s=0.2, rate_hz=5, label="five")
    recording = mlr.Memory.open(tmp_path / "memory").recordings[0]
    assert recording.label == "five" and len(recording) == 15 and report["samples"] == 15
    assert report["dropped"]["images between the rate's ticks"] == 15
    np.testing.assert_allclose(recording.time_stamps, T0 / 1e9 + 0.03 + np.arange(15) * 0.2, atol=1e-6)  # receive times
    for i, k in enumerate(range(0, IMAGES, 2)):
        np.testing.assert_array_equal(recording.image("camera", i), picture(k))
    assert recording.numeric("action").shape == (15, 1) and recording.numeric("odom_x").shape == (15, 2)
    np.testing.assert_array_equal(recording.numeric("image_index")[:, 0], np.arange(0, IMAGES, 2))


def test_images_with_no_command_near_them_are_dropped_and_counted(tmp_path):
    bag = write_bag(tmp_path / "gap.bag", "ros1", gap=(1.0, 1.6))
    report = import_rosbag(bag, tmp_path / "memory", image="/camera/image_raw", command="/cmd_vel", tolerance_s=0.03)
    recording = mlr.Memory.open(tmp_path / "memory").recordings[0]
    missing = report["dropped"]["images with no action message within 0.03 s"]
    # no Twist from 0.957 s to 1.607 s: the images stamped 1.0 .. 1.5 s have none within 30 ms
    assert missing == 6 and len(recording) == IMAGES - missing
    assert not np.any((recording.time_stamps - T0 / 1e9 > 0.95) & (recording.time_stamps - T0 / 1e9 < 1.55))


def test_wrong_topics_and_fields_say_what_is_there(tmp_path):
    bag = write_bag(tmp_path / "a.bag", "ros1")
    with pytest.raises(ValueError, match=r"no topic '/nothing'; it has /camera/image_raw \(sensor_msgs/msg/Image\)"):
        import_rosbag(bag, tmp_path / "m", image="/nothing")
    with pytest.raises(ValueError, match="is geometry_msgs/msg/Twist, expected one of"):
        import_rosbag(bag, tmp_path / "m", image="/cmd_vel")
    with pytest.raises(ValueError, match="no field 'speed'"):
        import_rosbag(bag, tmp_path / "m", image="/camera/image_raw", command="/cmd_vel:speed")
    with pytest.raises(ValueError, match="NAME=TOPIC"):
        import_rosbag(bag, tmp_path / "m", image="/camera/image_raw", topics=["/range"])
    with pytest.raises(FileNotFoundError, match="no such bag"):
        import_rosbag(tmp_path / "none.bag", tmp_path / "m", image="/camera/image_raw")
    assert not (tmp_path / "m").exists() or not any((tmp_path / "m").iterdir())


@pytest.mark.parametrize("kind,keep", [("ros1", 0.5), ("ros1", 0.9), ("mcap", 0.5), ("sqlite3", 0.5)])
def test_torn_bags_are_refused_and_the_memory_is_unchanged(tmp_path, kind, keep):
    memory = tmp_path / "memory"
    good = write_bag(tmp_path / "good.bag", "ros1")
    import_rosbag(good, memory, image="/camera/image_raw", command="/cmd_vel")
    before = sorted(p.name for p in memory.iterdir())
    bag = write_bag(bag_path(tmp_path, kind), kind)
    data_file = bag if kind == "ros1" else next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    data = data_file.read_bytes()
    data_file.write_bytes(data[: int(len(data) * keep)])  # a chunk torn off
    with pytest.raises(mlr.FormatError, match=data_file.name if kind == "ros1" else bag.name):
        import_rosbag(bag, memory, image="/camera/image_raw", command="/cmd_vel", label="torn")
    assert sorted(p.name for p in memory.iterdir()) == before
    assert len(mlr.Memory.open(memory)) == IMAGES


def test_the_command_line(tmp_path, mlr_cli):
    bag = write_bag(tmp_path / "a.bag", "ros1")
    out = mlr_cli("import", "rosbag", bag, tmp_path / "memory", "--image", "/camera/image_raw", "--command",
                  "/cmd_vel", "--topic", "ir=/range", "--tolerance", "0.06", "-q")
    assert f"imported 1 recording(s), {IMAGES} samples" in out.stdout
    assert "dropped 30 message(s): /cmd_vel messages nearest to no image" in out.stdout
    bad = mlr_cli("import", "rosbag", bag, tmp_path / "memory2", "--image", "/x", check=False)
    assert bad.returncode == 1 and "no topic '/x'" in bad.stderr


def test_depth_images_and_imports_that_keep_nothing_are_refused(tmp_path):
    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=1, nanosec=0)
    header = T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="d")
    depth = T["sensor_msgs/msg/Image"](header=header, height=2, width=2, encoding="16UC1", is_bigendian=0, step=4,
                                       data=np.zeros(8, np.uint8))
    V3 = T["geometry_msgs/msg/Vector3"]
    with Writer1(tmp_path / "depth.bag") as w:
        image = w.add_connection("/depth", "sensor_msgs/msg/Image", typestore=ts)
        twist = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts)
        w.write(image, 10 ** 9, ts.serialize_ros1(depth, "sensor_msgs/msg/Image"))
        w.write(twist, 5 * 10 ** 9, ts.serialize_ros1(T["geometry_msgs/msg/Twist"](
            linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)), "geometry_msgs/msg/Twist"))
    with pytest.raises(mlr.FormatError, match="a 16UC1 image \\(depth\\)"):
        import_rosbag(tmp_path / "depth.bag", tmp_path / "memory", image="/depth")
    bag = write_bag(tmp_path / "a.bag", "ros1")
    with pytest.raises(mlr.FormatError, match="no sample to record .*use clock='bag'"):  # no command within 1 us of an image
        import_rosbag(bag, tmp_path / "memory", image="/camera/image_raw", command="/cmd_vel:linear.x",
                      topics=["far=/range"], tolerance_s=1e-6)
    assert not (tmp_path / "memory").exists() or list((tmp_path / "memory").iterdir()) == []

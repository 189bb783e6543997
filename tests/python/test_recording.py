"""mlr.Recording: round trips of every dtype, shape and image kind, metadata, labels,
durability policies, readers beside a writer, and bad input that names what it
expected and what it got without touching what is stored already."""

import fcntl
import json
import re
import time

import numpy as np
import pytest

import mlr

ISO_UTC = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
AUTO_LABEL = re.compile(r"^\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d$")

# every dtype, a scalar and multi-dimensional shapes, both kinds of image
CHANNELS = [
    ("u8", (4,), "uint8"),
    ("i32", (2, 3), "int32"),
    ("i64", (), "int64"),
    ("f32", (3,), "float32"),
    ("f64", (2, 2, 2), "float64"),
]


def every_kind_schema():
    numeric = [mlr.Channel.numeric(name, list(shape), dtype) for name, shape, dtype in CHANNELS]
    return mlr.Schema(numeric + [mlr.Channel.image("gray", 5, 7, 1), mlr.Channel.image("rgb", 6, 4, 3)])


def random_sample(rng, extremes=False):
    sample = {}
    for name, shape, dtype in CHANNELS:
        if np.issubdtype(np.dtype(dtype), np.integer):
            info = np.iinfo(dtype)
            values = rng.integers(info.min, info.max, shape, dtype=dtype, endpoint=True)
            if extremes:
                values.flat[0] = info.min
                values.flat[-1] = info.max
        else:
            values = (rng.standard_normal(shape) * 1e3).astype(dtype)
            if extremes:
                info = np.finfo(dtype)
                flat = values.reshape(-1)
                flat[0] = info.max
                flat[-1] = -0.0 if flat.size < 3 else info.tiny
                if flat.size >= 3:
                    flat[1] = -0.0
        sample[name] = np.asarray(values, dtype)
    sample["gray"] = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    sample["rgb"] = rng.integers(0, 256, (6, 4, 3), dtype=np.uint8)
    return sample


def small_schema():
    return mlr.Schema([mlr.Channel.image("camera", 4, 6, 3), mlr.Channel.numeric("command", [3], "float32", "m/s"),
                       mlr.Channel.numeric("count", [1], "int32")])


def small_sample(i):
    return {"camera": np.full((4, 6, 3), i % 256, np.uint8), "command": np.array([i, -i, 0.5 * i], np.float32),
            "count": np.array([i], np.int32)}


def assert_holds(path, samples):
    """The recording at path holds exactly these samples (of small_schema), nothing else wrong."""
    r = mlr.Recording.open(path)
    np.testing.assert_array_equal(r.indices, np.arange(len(samples)))
    for name in ("command", "count"):
        expected = np.array([s[name] for s in samples]).reshape(len(samples), -1)
        assert r.numeric(name).tobytes() == expected.astype(r.numeric(name).dtype).tobytes()
    for i, s in enumerate(samples):
        np.testing.assert_array_equal(r.image("camera", i), s["camera"])
    assert r.issues == [] and r.check() == []


# ---- round trips ----


def test_every_dtype_shape_and_image_round_trips_bit_for_bit(tmp_path, rng):
    schema = every_kind_schema()
    samples = [random_sample(rng, extremes=i == 0) for i in range(6)]
    with mlr.Recording.create(tmp_path, schema, label="kinds") as rec:
        for i, s in enumerate(samples):
            assert rec.append(time_stamp=100.0 + i, **s) == i
        assert len(rec) == 6
    r = mlr.Recording.open(tmp_path / "kinds")
    assert len(r) == 6 and r.schema == schema
    for name, shape, dtype in CHANNELS:
        values = r.numeric(name)
        assert values.dtype == np.dtype(dtype) and values.shape == (6, *shape)
        # bytes, not values: -0.0, the extremes and every bit survive
        assert values.tobytes() == np.stack([s[name] for s in samples]).tobytes(), name
    for i, s in enumerate(samples):
        gray = r.image("gray", i)
        assert gray.shape == (5, 7) and gray.dtype == np.uint8
        np.testing.assert_array_equal(gray, s["gray"])
        rgb = r.image("rgb", i)
        assert rgb.shape == (6, 4, 3)
        np.testing.assert_array_equal(rgb, s["rgb"])
    assert r.issues == [] and r.check() == []


def test_gray_image_may_be_given_with_a_channel_axis(tmp_path, rng):
    schema = mlr.Schema([mlr.Channel.image("gray", 3, 5, 1)])
    image = rng.integers(0, 256, (3, 5, 1), dtype=np.uint8)
    with mlr.Recording.create(tmp_path, schema, label="g") as rec:
        rec.append(gray=image)
        rec.append(gray=image[:, :, 0])
    r = mlr.Recording.open(tmp_path / "g")
    for i in range(2):
        np.testing.assert_array_equal(r.image("gray", i), image[:, :, 0])


def test_values_are_converted_to_the_channel_dtype(tmp_path):
    schema = mlr.Schema([mlr.Channel.numeric("x", [3], "float64"), mlr.Channel.numeric("n", [2], "int64"),
                         mlr.Channel.image("im", 2, 2, 1)])
    with mlr.Recording.create(tmp_path, schema, label="c") as rec:
        rec.append(x=[1, 2, 3], n=np.array([4.0, -5.0]), im=np.zeros((2, 2), np.uint8))
        rec.append(x=np.array([0.1, 0.2, 0.3], np.float32), n=(7, 8), im=np.zeros((2, 2), np.uint8))
    r = mlr.Recording.open(tmp_path / "c")
    np.testing.assert_array_equal(r.numeric("x"), [[1, 2, 3], np.array([0.1, 0.2, 0.3], np.float32)])
    np.testing.assert_array_equal(r.numeric("n"), [[4, -5], [7, 8]])


def test_non_contiguous_inputs_are_stored_in_c_order(tmp_path, rng):
    schema = mlr.Schema([mlr.Channel.numeric("m", [2, 3], "float64"), mlr.Channel.image("im", 4, 5, 3)])
    m = rng.standard_normal((3, 2)).T  # Fortran order
    im = rng.integers(0, 256, (5, 4, 3), dtype=np.uint8).transpose(1, 0, 2)
    with mlr.Recording.create(tmp_path, schema, label="nc") as rec:
        rec.append(m=m, im=im)
    r = mlr.Recording.open(tmp_path / "nc")
    np.testing.assert_array_equal(r.numeric("m")[0], m)
    np.testing.assert_array_equal(r.image("im", 0), im)


def test_metadata_and_schema_are_kept(tmp_path):
    schema = mlr.Schema([mlr.Channel.image("camera", 4, 6, 3),
                         mlr.Channel.numeric("pose", [3], "float64", "m, m, rad", ["x", "y", "yaw"])])
    with mlr.Recording.create(tmp_path, schema, label="meta", rate_hz=12.5, source="unit test rig") as rec:
        rec.append(camera=np.zeros((4, 6, 3), np.uint8), pose=[1, 2, 3])
    r = mlr.Recording.open(tmp_path / "meta")
    info = r.info
    assert info["label"] == "meta" and r.label == "meta"
    assert info["rate_hz"] == 12.5 and info["source"] == "unit test rig"
    assert ISO_UTC.match(info["created"]), info["created"]
    assert info["samples"] == 1 and info["channels"] == ["camera", "pose"]
    assert r.schema == schema
    pose = r.schema.channel("pose")
    assert pose.unit == "m, m, rad" and pose.labels == ["x", "y", "yaw"] and pose.dtype == "float64"
    assert r.schema.channel("camera").shape == (4, 6, 3)
    meta = json.loads((tmp_path / "meta" / "recording.json").read_text())
    assert meta["format"] == "mlr-recording" and meta["durability"] == "every"


def test_forklift_schema_records(tmp_path, rng):
    schema = mlr.Schema.forklift(24, 32)
    assert schema.names == ["camera", "ir", "pose", "action"]
    sample = {"camera": rng.integers(0, 256, (24, 32, 3), dtype=np.uint8),
              "ir": rng.random(8, dtype=np.float32), "pose": rng.random(3, dtype=np.float32),
              "action": rng.random(3, dtype=np.float32)}
    with mlr.Recording.create(tmp_path, schema, label="fork") as rec:
        rec.append(**sample)
    r = mlr.Recording.open(tmp_path / "fork")
    for name in ("ir", "pose", "action"):
        np.testing.assert_array_equal(r.numeric(name)[0], sample[name])
    np.testing.assert_array_equal(r.image("camera", 0), sample["camera"])


def test_time_stamps_given_and_default(tmp_path):
    stamps = [0.0, 1e-9, 1.5, 1797136960.123456789, -3.25]
    with mlr.Recording.create(tmp_path, small_schema(), label="t") as rec:
        for i, t in enumerate(stamps):
            rec.append(time_stamp=t, **small_sample(i))
        before = time.time()
        rec.append(**small_sample(5))
        after = time.time()
    r = mlr.Recording.open(tmp_path / "t")
    assert r.time_stamps.dtype == np.float64
    assert r.time_stamps[:5].tolist() == stamps  # exact float64
    assert before - 1e-3 <= r.time_stamps[5] <= after + 1e-3  # "now", in seconds since the epoch


def test_context_manager_closes_even_on_an_exception(tmp_path):
    with pytest.raises(KeyError), mlr.Recording.create(tmp_path, small_schema(), label="cm") as rec:
        rec.append(**small_sample(0))
        raise KeyError("boom")
    with pytest.raises(RuntimeError, match="after close"):
        rec.append(**small_sample(1))
    assert_holds(tmp_path / "cm", [small_sample(0)])
    # the lock is gone: the journal may be locked by someone else now
    with open(tmp_path / "cm" / "journal.bin", "rb") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_close_is_idempotent_and_an_empty_recording_opens(tmp_path):
    rec = mlr.Recording.create(tmp_path, small_schema(), label="empty")
    rec.close()
    rec.close()
    r = mlr.Recording.open(tmp_path / "empty")
    assert len(r) == 0 and r.indices.tolist() == [] and r.numeric("command").shape == (0, 3)
    assert r.issues == [] and r.check() == []


def test_writer_reads_its_own_samples(tmp_path):
    with mlr.Recording.create(tmp_path, small_schema(), label="own") as rec:
        for i in range(3):
            rec.append(time_stamp=i, **small_sample(i))
            assert rec.indices.tolist() == list(range(i + 1))
        np.testing.assert_array_equal(rec.numeric("count")[:, 0], [0, 1, 2])
        np.testing.assert_array_equal(rec.image("camera", 2), small_sample(2)["camera"])


# ---- labels ----


def test_automatic_label_is_the_local_time(tmp_path):
    before = time.time()
    rec = mlr.Recording.create(tmp_path, small_schema())
    after = time.time()
    rec.close()
    assert AUTO_LABEL.match(rec.label), rec.label
    candidates = {time.strftime("%Y-%m-%d_%H-%M-%S", time.localtime(t)) for t in np.arange(before - 1, after + 1, 0.5)}
    assert rec.label in candidates
    assert rec.path == tmp_path / rec.label and (rec.path / "recording.json").exists()


@pytest.mark.parametrize("taken, suffix", [([""], "_2"), (["", "_2"], "_3"), (["", "_2", "_3", "_4"], "_5")])
def test_automatic_labels_that_are_taken_get_a_suffix(tmp_path, taken, suffix):
    # take every label the next seconds could give (with the suffixes given), so that
    # the outcome does not depend on the second the recording starts in
    now = time.time()
    labels = [time.strftime("%Y-%m-%d_%H-%M-%S", time.localtime(now + k)) for k in range(-1, 30)]
    for label in labels:
        for end in taken:
            (tmp_path / f"{label}{end}").mkdir(exist_ok=True)
    with mlr.Recording.create(tmp_path, small_schema()) as rec:
        rec.append(**small_sample(0))
    assert rec.label.endswith(suffix) and rec.label[: -len(suffix)] in labels
    assert_holds(tmp_path / rec.label, [small_sample(0)])


def test_two_automatic_recordings_never_share_a_folder(tmp_path):
    recs = [mlr.Recording.create(tmp_path, small_schema()) for _ in range(4)]
    for i, rec in enumerate(recs):
        rec.append(**small_sample(i))
        rec.close()
    assert len({rec.label for rec in recs}) == 4
    for i, rec in enumerate(recs):
        assert_holds(rec.path, [small_sample(i)])


def test_a_given_label_that_is_taken_is_refused_and_the_old_recording_kept(tmp_path):
    with mlr.Recording.create(tmp_path, small_schema(), label="run") as rec:
        rec.append(**small_sample(7))
    with pytest.raises(ValueError, match="exists already"):
        mlr.Recording.create(tmp_path, small_schema(), label="run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert_holds(tmp_path / "run", [small_sample(7)])


@pytest.mark.parametrize("label", ["a/b", "..", ".", "x y", "../up", "caf\u00e9", "tab\t", "a" * 129, "semi;colon"])
def test_bad_labels_are_refused_before_anything_is_created(tmp_path, label):
    root = tmp_path / "root"
    with pytest.raises(ValueError, match="got '" + re.escape(label) + "'"):
        mlr.Recording.create(root, small_schema(), label=label)
    assert not root.exists() or list(root.iterdir()) == []


def test_good_unusual_labels(tmp_path):
    for label in ["a", "A-b_c.d+e", "2026-12-13_10-00-00", "x" * 128]:
        with mlr.Recording.create(tmp_path, small_schema(), label=label) as rec:
            rec.append(**small_sample(1))
        assert mlr.Recording.open(tmp_path / label).label == label


# ---- durability ----


@pytest.mark.parametrize("durability, stored", [("every", "every"), ("close", "close"), (1, "every"), (5, "every:5"),
                                                ("every:3", "every:3"), (1000000, "every:1000000")])
def test_every_durability_policy_keeps_everything_after_close(tmp_path, durability, stored):
    samples = [small_sample(i) for i in range(12)]
    with mlr.Recording.create(tmp_path, small_schema(), label="d", durability=durability) as rec:
        for i, s in enumerate(samples):
            assert rec.append(**s) == i
            if i == 6:
                rec.flush()
    assert json.loads((tmp_path / "d" / "recording.json").read_text())["durability"] == stored
    assert_holds(tmp_path / "d", samples)


@pytest.mark.parametrize("durability", ["every", "close", 4])
def test_readers_see_every_acknowledged_sample_while_the_writer_is_open(tmp_path, durability):
    samples = [small_sample(i) for i in range(9)]
    rec = mlr.Recording.create(tmp_path, small_schema(), label="live", durability=durability)
    try:
        assert len(mlr.Recording.open(tmp_path / "live")) == 0
        for i, s in enumerate(samples):
            rec.append(**s)
            reader = mlr.Recording.open(tmp_path / "live")
            assert reader.indices.tolist() == list(range(i + 1))
            assert reader.issues == [] and reader.check() == []
            np.testing.assert_array_equal(reader.image("camera", i), s["camera"])
        # a reader keeps what it saw when it opened
        early = mlr.Recording.open(tmp_path / "live")
        rec.append(**small_sample(9))
        assert len(early) == 9
        assert len(mlr.Recording.open(tmp_path / "live")) == 10
        assert len(mlr.Memory.open(tmp_path)) == 10
    finally:
        rec.close()
    assert_holds(tmp_path / "live", samples + [small_sample(9)])


@pytest.mark.parametrize("durability", ["sometimes", "Every", "", "every:", "every:0", "every:-2", "every:1x",
                                        "every:2.5", "close:3", " every", 0, -3, 10**7])
def test_bad_durability_is_refused_before_anything_is_created(tmp_path, durability):
    root = tmp_path / "root"
    with pytest.raises(ValueError, match="unknown durability .*expected every, every:N \\(N >= 1\\) or close"):
        mlr.Recording.create(root, small_schema(), label="x", durability=durability)
    assert not (root / "x").exists()


# ---- one writer ----


def test_the_writer_holds_the_journal_lock(tmp_path):
    rec = mlr.Recording.create(tmp_path, small_schema(), label="locked")
    rec.append(**small_sample(0))
    with open(tmp_path / "locked" / "journal.bin", "rb") as f:
        with pytest.raises(BlockingIOError):
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        # repair would write the journal: refused while the writer has it
        with pytest.raises(OSError, match="still being written"):
            mlr.Recording.open(tmp_path / "locked").repair()
        rec.append(**small_sample(1))
        rec.close()
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(f, fcntl.LOCK_UN)
    assert mlr.Recording.open(tmp_path / "locked").repair() == []
    assert_holds(tmp_path / "locked", [small_sample(0), small_sample(1)])


def test_a_second_writer_for_the_same_folder_is_refused(tmp_path):
    with mlr.Recording.create(tmp_path, small_schema(), label="one") as rec:
        rec.append(**small_sample(0))
        with pytest.raises(ValueError, match="exists already"):
            mlr.Recording.create(tmp_path, small_schema(), label="one")
        rec.append(**small_sample(1))
    assert_holds(tmp_path / "one", [small_sample(0), small_sample(1)])


# ---- bad input: a clear error, nothing stored is lost, the next index follows ----


def _bad(**changes):
    sample = small_sample(99)
    for name, value in changes.items():
        if value is None:
            del sample[name]
        else:
            sample[name] = value
    return sample


BAD_APPENDS = [
    ("unknown channel", _bad(speed=np.zeros(1)), r"unknown channel 'speed': the recording has camera, command, count"),
    ("missing channel", _bad(command=None), r"missing command"),
    ("missing channels", {}, r"missing camera, command, count"),
    ("short vector", _bad(command=np.zeros(2, np.float32)), r"'command': expected shape \(3,\), got \(2,\)"),
    ("long vector", _bad(command=np.zeros(4, np.float32)), r"'command': expected shape \(3,\), got \(4,\)"),
    ("matrix", _bad(command=np.zeros((3, 3), np.float32)), r"'command': expected shape \(3,\), got \(3, 3\)"),
    ("scalar", _bad(command=1.0), r"'command': expected shape \(3,\), got \(\)"),
    ("no numbers", _bad(command=["a", "b", "c"]), r"'command': expected numbers"),
    ("nan", _bad(command=np.array([0, np.nan, 0], np.float32)), r"'command': expected finite values, got nan at position 1"),
    ("inf", _bad(command=np.array([0, 0, np.inf])), r"'command': expected finite values, got inf at position 2"),
    ("-inf", _bad(command=[-np.inf, 0, 0]), r"'command': expected finite values, got -inf at position 0"),
    ("overflow to inf", _bad(command=np.array([1e300, 0, 0])), r"'command': expected finite values, got inf"),
    ("nan in an int channel", _bad(count=np.array([np.nan])), r"'count': expected whole numbers in the range of int32, got nan at position 0"),
    ("int out of range", _bad(count=np.array([2**40])), r"'count': expected whole numbers in the range of int32, got 1099511627776"),
    ("fraction in an int channel", _bad(count=[1.5]), r"'count': expected whole numbers in the range of int32, got 1.5"),
    ("image of float", _bad(camera=np.zeros((4, 6, 3), np.float32)), r"'camera': expected a uint8 image, got float32"),
    ("image of int64", _bad(camera=np.zeros((4, 6, 3), np.int64)), r"'camera': expected a uint8 image, got int64"),
    ("image transposed", _bad(camera=np.zeros((6, 4, 3), np.uint8)),
     r"'camera': expected an image of shape \(4, 6, 3\), got \(6, 4, 3\)"),
    ("image gray", _bad(camera=np.zeros((4, 6), np.uint8)), r"'camera': expected an image of shape \(4, 6, 3\), got \(4, 6\)"),
    ("image rgba", _bad(camera=np.zeros((4, 6, 4), np.uint8)),
     r"'camera': expected an image of shape \(4, 6, 3\), got \(4, 6, 4\)"),
    ("image flat", _bad(camera=np.zeros(72, np.uint8)), r"'camera': expected an image of shape \(4, 6, 3\), got \(72,\)"),
]


@pytest.mark.parametrize("durability", ["every", "close"])
def test_bad_appends_are_refused_and_nothing_is_lost(tmp_path, durability):
    good = [small_sample(0), small_sample(1)]
    with mlr.Recording.create(tmp_path, small_schema(), label="bad", durability=durability) as rec:
        for s in good:
            rec.append(**s)
        for what, sample, message in BAD_APPENDS:
            with pytest.raises(ValueError, match=message):
                rec.append(**sample)
            assert len(rec) == 2, what
        with pytest.raises(ValueError, match="expected a finite time stamp"):
            rec.append(time_stamp=float("inf"), **small_sample(2))
        # nothing was half written: the next sample is number 2, the folder is clean
        assert rec.append(**small_sample(2)) == 2
        good.append(small_sample(2))
        assert mlr.Recording.open(tmp_path / "bad").check() == []
    assert_holds(tmp_path / "bad", good)
    assert sorted(p.name for p in (tmp_path / "bad" / "images" / "camera").iterdir()) == [
        "000000.png", "000001.png", "000002.png"]


def test_gray_image_needs_its_shape(tmp_path):
    schema = mlr.Schema([mlr.Channel.image("gray", 3, 5, 1)])
    with mlr.Recording.create(tmp_path, schema, label="g") as rec:
        with pytest.raises(ValueError, match=r"expected an image of shape \(3, 5, 1\), got \(3, 5, 3\)"):
            rec.append(gray=np.zeros((3, 5, 3), np.uint8))
        with pytest.raises(ValueError, match=r"expected an image of shape \(3, 5, 1\), got \(5, 3\)"):
            rec.append(gray=np.zeros((5, 3), np.uint8))
        assert len(rec) == 0


def test_append_after_close_and_on_a_reader(tmp_path):
    rec = mlr.Recording.create(tmp_path, small_schema(), label="closed")
    rec.append(**small_sample(0))
    rec.close()
    with pytest.raises(RuntimeError, match=r"append\(\) after close\(\)"):
        rec.append(**small_sample(1))
    reader = mlr.Recording.open(tmp_path / "closed")
    with pytest.raises(ValueError, match="opened for reading"):
        reader.append(**small_sample(1))
    assert_holds(tmp_path / "closed", [small_sample(0)])


def test_bad_schemas(tmp_path):
    with pytest.raises(ValueError, match="float16"):
        mlr.Channel.numeric("x", [2], "float16")
    with pytest.raises(ValueError, match="got 0"):
        mlr.Channel.numeric("x", [2, 0])
    with pytest.raises(ValueError, match="got 'a b'"):
        mlr.Channel.numeric("a b", [1])
    with pytest.raises(ValueError, match="1 or 3 colour channels, got 4"):
        mlr.Channel.image("im", 4, 4, 4)
    with pytest.raises(ValueError):
        mlr.Schema([])
    with pytest.raises(ValueError):
        mlr.Schema([mlr.Channel.numeric("x", [1]), mlr.Channel.numeric("x", [2])])


def test_reading_errors_name_the_channel_and_the_sample(tmp_path):
    with mlr.Recording.create(tmp_path, small_schema(), label="r") as rec:
        rec.append(**small_sample(0))
    r = mlr.Recording.open(tmp_path / "r")
    with pytest.raises(ValueError, match="speed"):
        r.numeric("speed")
    with pytest.raises(ValueError, match="'camera' is an image channel"):
        r.numeric("camera")
    with pytest.raises(ValueError, match="'command' is a numeric channel"):
        r.image("command", 0)
    with pytest.raises(IndexError, match="sample 1 of 1"):
        r.image("camera", 1)
    with pytest.raises(IndexError, match="sample -1 of 1"):
        r.image("camera", -1)


# ---- opening what is not a recording ----


def test_opening_what_is_not_a_recording(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(mlr.FormatError, match="not a recording: it has no recording.json"):
        mlr.Recording.open(tmp_path / "empty")
    with pytest.raises(FileNotFoundError):
        mlr.Recording.open(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError):
        mlr.Recording.open(tmp_path / "file")


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "bad metadata"),
        ("garbage{", "bad metadata"),
        (b"\xab\xcd\xef{" * 10, "bad metadata"),  # bytes that are no text: still a clean message
        (b'{"format": "mlr-\xff"}', "bad metadata"),
        ("[1, 2, 3]", "bad metadata"),
        ('{"format": "other", "version": 1}', "not an mlr recording"),
        ('{"format": "mlr-recording"}', "bad metadata"),
        ('{"format": "mlr-recording", "version": 99}', "format version 99 is not supported"),
        ('{"format": "mlr-recording", "version": 0}', "format version 0 is not supported"),
        ("[" * 100000, "bad metadata"),
    ],
)
def test_garbage_metadata_is_a_format_error(tmp_path, text, message):
    with mlr.Recording.create(tmp_path, small_schema(), label="g") as rec:
        rec.append(**small_sample(0))
    meta = tmp_path / "g" / "recording.json"
    good = meta.read_bytes()
    journal = (tmp_path / "g" / "journal.bin").read_bytes()
    meta.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(mlr.FormatError, match=message):
        mlr.Recording.open(tmp_path / "g")
    assert len(mlr.Memory.open(tmp_path).skipped) == 1
    # refusing to read it changed nothing: with its metadata back, the sample is there
    assert (tmp_path / "g" / "journal.bin").read_bytes() == journal
    meta.write_bytes(good)
    assert_holds(tmp_path / "g", [small_sample(0)])


def test_metadata_of_another_schema_does_not_fit_the_journal(tmp_path):
    with mlr.Recording.create(tmp_path, small_schema(), label="a") as rec:
        rec.append(**small_sample(0))
    other = mlr.Schema([mlr.Channel.image("camera", 4, 6, 3), mlr.Channel.numeric("command", [3], "float32", "km/h"),
                        mlr.Channel.numeric("count", [1], "int32")])
    mlr.Recording.create(tmp_path, other, label="b").close()
    (tmp_path / "a" / "recording.json").write_bytes((tmp_path / "b" / "recording.json").read_bytes())
    with pytest.raises(mlr.FormatError, match="does not belong to this recording.json"):
        mlr.Recording.open(tmp_path / "a")

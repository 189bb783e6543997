"""mlr.Memory: recordings under one root as rows with provenance, inputs() through
every kind of Preprocess against numpy oracles, outputs(), the inputs cache and its
invalidation, and damaged samples (an error naming the sample, or skip_damaged)."""

import os

import numpy as np
import pytest

import mlr

H, W = 8, 12


def schema():
    return mlr.Schema([
        mlr.Channel.image("camera", H, W, 3),  # random colours
        mlr.Channel.image("mono", H, W, 3),  # R = G = B in 2 x 2 blocks: gray and halving are unambiguous
        mlr.Channel.numeric("ir", [8], "float32", "m"),
        mlr.Channel.numeric("pose", [3], "float64", "m, m, rad"),
        mlr.Channel.numeric("flags", [2], "uint8"),
        mlr.Channel.numeric("command", [3], "float32", "m/s, rad/s, m"),
    ])


def make_sample(rng):
    blocks = rng.integers(0, 256, (H // 2, W // 2), dtype=np.uint8)
    mono = np.repeat(blocks.repeat(2, 0).repeat(2, 1)[:, :, None], 3, axis=2)
    return {"camera": rng.integers(0, 256, (H, W, 3), dtype=np.uint8), "mono": mono,
            "ir": rng.uniform(0, 5, 8).astype(np.float32), "pose": rng.normal(0, 10, 3),
            "flags": rng.integers(0, 256, 2, dtype=np.uint8), "command": rng.normal(0, 1, 3).astype(np.float32)}


def record(root, label, n, seed, **kwargs):
    """Records n seeded samples; returns (samples, time stamps)."""
    rng = np.random.default_rng(seed)
    samples = [make_sample(rng) for _ in range(n)]
    stamps = [1000.0 * seed + 0.1 * i for i in range(n)]
    with mlr.Recording.create(root, kwargs.pop("schema", schema()), label=label, durability="close", **kwargs) as rec:
        for s, t in zip(samples, stamps):
            rec.append(time_stamp=t, **s)
    return samples, stamps


@pytest.fixture
def root(tmp_path):
    """Three recordings made out of order, a hidden one, a folder that is no
    recording, one whose metadata is garbage, and a stray file."""
    made = {}
    for label, n, seed in [("2026-01-02_08-00-00", 4, 2), ("2026-01-01_09-30-00", 3, 1), ("b", 5, 3)]:
        made[label] = record(tmp_path, label, n, seed)
    record(tmp_path / ".hidden", "x", 2, 9)
    record(tmp_path, "also-hidden", 2, 10)
    (tmp_path / "also-hidden").rename(tmp_path / ".also-hidden")  # hidden by hand: still left alone
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("not a recording")
    record(tmp_path, "broken", 1, 11)
    (tmp_path / "broken" / "recording.json").write_text("{ garbage")
    (tmp_path / "README.txt").write_text("a file, not a folder")
    order = sorted(made)
    samples = [s for label in order for s in made[label][0]]
    provenance = [(label, i, t) for label in order for i, t in enumerate(made[label][1])]
    return tmp_path, samples, provenance


def stack(samples, name):
    return np.stack([s[name] for s in samples])


def gray_halved(mono):
    """The oracle for gray + area halving of an R = G = B image in 2 x 2 blocks."""
    return mono[:, ::2, ::2, 0].reshape(len(mono), -1)


def test_recordings_are_sorted_hidden_folders_ignored_others_skipped(root):
    path, samples, provenance = root
    m = mlr.Memory.open(path)
    assert [r.label for r in m.recordings] == ["2026-01-01_09-30-00", "2026-01-02_08-00-00", "b"]
    assert len(m) == len(samples) == 12
    skipped = sorted(m.skipped)
    assert len(skipped) == 2, skipped
    assert str(path / "broken") in skipped[0] and "bad metadata" in skipped[0]
    assert str(path / "notes") in skipped[1] and "not a recording" in skipped[1]
    assert m.issues == []
    assert [(p.recording, p.index, p.time_stamp) for p in m.provenance] == provenance


def test_the_cache_folder_is_no_recording(root):
    path, samples, _ = root
    m = mlr.Memory.open(path)
    m.inputs(mlr.Preprocess.vector(8, channel="ir"))
    assert (path / ".mlr-cache").is_dir()
    again = mlr.Memory.open(path)
    assert len(again.recordings) == 3 and len(again.skipped) == 2 and len(again) == len(samples)


def test_image_inputs_match_the_oracles(root):
    path, samples, _ = root
    m = mlr.Memory.open(path)
    camera, mono = stack(samples, "camera"), stack(samples, "mono")
    # no transform: the pixels as recorded, row by row
    X = m.inputs(mlr.Preprocess.image(H, W, 3, gray=False, channel="camera"), cache=False)
    assert X.dtype == np.uint8 and X.shape == (12, H * W * 3)
    np.testing.assert_array_equal(X, camera.reshape(12, -1))
    # gray and halved, where the answer is unambiguous
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=H // 2, width=W // 2, channel="mono")
    np.testing.assert_array_equal(m.inputs(pre, cache=False), gray_halved(mono))
    pre = mlr.Preprocess.image(H, W, 3, gray=False, height=H // 2, width=W // 2, channel="mono")
    np.testing.assert_array_equal(m.inputs(pre, cache=False), mono[:, ::2, ::2].reshape(12, -1))
    # random colours through gray and an odd resize: the transform applied to what was appended
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=3, width=5, channel="camera")
    X = m.inputs(pre, cache=False)
    np.testing.assert_array_equal(X, np.stack([pre.apply(c) for c in camera]))


def test_numeric_inputs_keep_their_type(root):
    path, samples, _ = root
    m = mlr.Memory.open(path)
    X = m.inputs(mlr.Preprocess.vector(8, channel="ir"), cache=False)
    assert X.dtype == np.float32
    np.testing.assert_array_equal(X, stack(samples, "ir"))
    X = m.inputs(mlr.Preprocess.vector(2, channel="flags"), cache=False)
    assert X.dtype == np.uint8
    np.testing.assert_array_equal(X, stack(samples, "flags"))
    X = m.inputs(mlr.Preprocess.vector(3, channel="pose"), cache=False)
    assert X.dtype == np.float32
    np.testing.assert_array_equal(X, stack(samples, "pose").astype(np.float32))


def test_fused_inputs_scale_and_weigh_each_part(root):
    path, samples, _ = root
    m = mlr.Memory.open(path)
    pre = mlr.Preprocess.fused([
        mlr.Preprocess.image_part("mono", H, W, 3, gray=True, height=H // 2, width=W // 2, weight=2.0),
        mlr.Preprocess.image_part("camera", H, W, 3, gray=False, scale=0.25, weight=0.5, offset=128.0),
        mlr.Preprocess.vector_part("ir", 8, scale=0.5, weight=3.0, offset=1.0),
        mlr.Preprocess.vector_part("pose", 3, scale=2.0),
        mlr.Preprocess.vector_part("flags", 2, weight=0.0),
    ])
    X = m.inputs(pre, cache=False)
    assert X.dtype == np.float32 and X.shape == (12, pre.n_features)

    def part(values, scale=1.0, weight=1.0, offset=0.0):  # (v - offset) * scale * weight, as float32
        return ((values.reshape(12, -1).astype(np.float64) - offset) * (scale * weight)).astype(np.float32)

    oracle = np.hstack([
        part(gray_halved(stack(samples, "mono")), 1 / 255, 2.0),
        part(stack(samples, "camera"), 0.25, 0.5, 128.0),
        part(stack(samples, "ir"), 0.5, 3.0, 1.0),
        part(stack(samples, "pose"), 2.0),
        part(stack(samples, "flags"), 1.0, 0.0),
    ])
    np.testing.assert_array_equal(X, oracle)
    # the same as the transform applied to each sample by hand
    np.testing.assert_array_equal(X, np.stack([pre.apply_sample(s) for s in samples]))


def test_a_transform_without_a_channel_needs_a_single_candidate(root):
    path, _, _ = root
    m = mlr.Memory.open(path)
    with pytest.raises(ValueError, match="several image channels"):
        m.inputs(mlr.Preprocess.image(H, W, 3), cache=False)
    with pytest.raises(ValueError, match="several numeric channels"):
        m.inputs(mlr.Preprocess.vector(8), cache=False)


def test_only_channel_of_its_kind_is_found(tmp_path, rng):
    only = mlr.Schema([mlr.Channel.image("eye", 4, 6, 1), mlr.Channel.numeric("v", [2], "float64")])
    images = rng.integers(0, 256, (3, 4, 6), dtype=np.uint8)
    with mlr.Recording.create(tmp_path, only, label="one") as rec:
        for i in range(3):
            rec.append(eye=images[i], v=[i, -i])
    m = mlr.Memory.open(tmp_path)
    np.testing.assert_array_equal(m.inputs(mlr.Preprocess.image(4, 6, 1, gray=False), cache=False),
                                  images.reshape(3, -1))
    np.testing.assert_array_equal(m.inputs(mlr.Preprocess.vector(2), cache=False), [[0, 0], [1, -1], [2, -2]])


def test_transforms_that_do_not_fit(root):
    path, _, _ = root
    m = mlr.Memory.open(path)
    with pytest.raises(ValueError, match=f"channel 'camera': expected a {H + 1} x {W} x 3 uint8 image, got {H} x {W}"):
        m.inputs(mlr.Preprocess.image(H + 1, W, 3, channel="camera"), cache=False)
    with pytest.raises(ValueError, match="channel 'ir': expected 7 values, got 8"):
        m.inputs(mlr.Preprocess.vector(7, channel="ir"), cache=False)
    with pytest.raises(ValueError, match=f"channel 'camera': expected {H * W * 3 + 1} values, got {H} x {W} x 3 uint8"):
        m.inputs(mlr.Preprocess.vector(H * W * 3 + 1, channel="camera"), cache=False)
    # a vector transform of an image channel reads its bytes as they are
    raw = m.inputs(mlr.Preprocess.vector(H * W * 3, channel="camera"), cache=False)
    np.testing.assert_array_equal(raw[0], m.recordings[0].image("camera", 0).reshape(-1))
    with pytest.raises(ValueError, match="speed"):
        m.inputs(mlr.Preprocess.vector(3, channel="speed"), cache=False)


def test_a_recording_of_another_schema_is_named(root):
    path, _, _ = root
    other = mlr.Schema([mlr.Channel.image("camera", H, W + 2, 3), mlr.Channel.numeric("ir", [8], "float32")])
    with mlr.Recording.create(path, other, label="c-other") as rec:
        rec.append(camera=np.zeros((H, W + 2, 3), np.uint8), ir=np.zeros(8))
    m = mlr.Memory.open(path)
    assert len(m) == 13
    with pytest.raises(ValueError, match=f"recording c-other, sample 0: .*'camera': expected a {H} x {W} x 3 uint8 image, "
                                         f"got {H} x {W + 2}"):
        m.inputs(mlr.Preprocess.image(H, W, 3, channel="camera"), cache=False)
    with pytest.raises(ValueError, match="command"):
        m.outputs("command")
    np.testing.assert_array_equal(m.inputs(mlr.Preprocess.vector(8, channel="ir"), cache=False)[-1], np.zeros(8))


def test_outputs(root):
    path, samples, _ = root
    m = mlr.Memory.open(path)
    Y = m.outputs("command")
    assert Y.dtype == np.float32 and Y.shape == (12, 3)
    np.testing.assert_array_equal(Y, stack(samples, "command"))
    Y = m.outputs(["pose", "command", "flags"])
    assert Y.shape == (12, 8)
    np.testing.assert_array_equal(Y, np.hstack([stack(samples, "pose").astype(np.float32), stack(samples, "command"),
                                                stack(samples, "flags").astype(np.float32)]))
    with pytest.raises(ValueError, match="'camera' is an image"):
        m.outputs("camera")
    with pytest.raises(ValueError, match="at least one output channel"):
        m.outputs([])
    with pytest.raises(ValueError, match="speed"):
        m.outputs(["command", "speed"])


def test_an_empty_memory(tmp_path):
    m = mlr.Memory.open(tmp_path)
    assert len(m) == 0 and m.recordings == [] and m.skipped == [] and m.provenance == []
    with pytest.raises(ValueError, match="holds no recordings"):
        m.inputs(mlr.Preprocess.vector(3), cache=False)
    with pytest.raises(ValueError, match="holds no recordings"):
        m.outputs("command")
    with pytest.raises(FileNotFoundError):
        mlr.Memory.open(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError):
        mlr.Memory.open(tmp_path / "file")


def test_a_corrupt_record_is_left_out_and_reported(root):
    path, samples, provenance = root
    journal = path / "b" / "journal.bin"
    data = bytearray(journal.read_bytes())
    record_bytes = (len(data) - 64) // 5
    data[64 + 2 * record_bytes + 30] ^= 0x10  # sample 2 of b, inside its values
    journal.write_bytes(bytes(data))
    m = mlr.Memory.open(path)
    kept = [i for i, p in enumerate(provenance) if p[:2] != ("b", 2)]
    assert len(m) == 11
    assert [(p.recording, p.index) for p in m.provenance] == [provenance[i][:2] for i in kept]
    assert [(i.kind, i.sample) for i in m.issues] == [("corrupt record", 2)]
    np.testing.assert_array_equal(m.outputs("command"), stack([samples[i] for i in kept], "command"))


# ---- the cache ----


def cache_files(path):
    folder = path / ".mlr-cache"
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def test_cache_returns_the_same_matrix_memory_mapped(root):
    path, samples, _ = root
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=H // 2, width=W // 2, channel="mono")
    fresh = mlr.Memory.open(path).inputs(pre, cache=False)
    assert cache_files(path) == []
    first = mlr.Memory.open(path).inputs(pre)
    assert isinstance(first, np.memmap) and not first.flags.writeable
    np.testing.assert_array_equal(first, fresh)
    np.testing.assert_array_equal(first, gray_halved(stack(samples, "mono")))
    (name,) = cache_files(path)
    assert name.startswith("inputs-") and name.endswith(".npy")
    stat = os.stat(path / ".mlr-cache" / name)
    second = mlr.Memory.open(path).inputs(pre)
    assert isinstance(second, np.memmap) and os.path.samefile(second.filename, first.filename)
    np.testing.assert_array_equal(second, first)
    after = os.stat(path / ".mlr-cache" / name)
    assert (after.st_ino, after.st_mtime_ns) == (stat.st_ino, stat.st_mtime_ns)  # read, not rebuilt
    # another transform has its own file; float inputs cache too
    fused = mlr.Preprocess.fused([mlr.Preprocess.vector_part("ir", 8, scale=2.0)])
    X = mlr.Memory.open(path).inputs(fused)
    assert X.dtype == np.float32
    np.testing.assert_array_equal(X, stack(samples, "ir") * 2)
    assert len(cache_files(path)) == 2


def test_more_samples_invalidate_the_cache(tmp_path):
    pre = mlr.Preprocess.vector(8, channel="ir")
    rng = np.random.default_rng(5)
    samples = [make_sample(rng) for _ in range(6)]
    rec = mlr.Recording.create(tmp_path, schema(), label="growing")
    try:
        for s in samples[:3]:
            rec.append(**s)
        np.testing.assert_array_equal(mlr.Memory.open(tmp_path).inputs(pre), stack(samples[:3], "ir"))
        for s in samples[3:]:
            rec.append(**s)
        X = mlr.Memory.open(tmp_path).inputs(pre)
        assert X.shape == (6, 8)
        np.testing.assert_array_equal(X, stack(samples, "ir"))
    finally:
        rec.close()
    # a new recording changes the rows too
    more, _ = record(tmp_path, "later", 2, 6)
    np.testing.assert_array_equal(mlr.Memory.open(tmp_path).inputs(pre), stack(samples + more, "ir"))


def test_a_recording_replaced_by_one_of_the_same_size_invalidates_the_cache(tmp_path):
    pre = mlr.Preprocess.image(H, W, 3, gray=False, channel="camera")
    old, _ = record(tmp_path, "same", 3, 1)
    np.testing.assert_array_equal(mlr.Memory.open(tmp_path).inputs(pre), stack(old, "camera").reshape(3, -1))
    for p in sorted((tmp_path / "same").rglob("*"), reverse=True):
        p.rmdir() if p.is_dir() else p.unlink()
    (tmp_path / "same").rmdir()
    new, _ = record(tmp_path, "same", 3, 2)  # same label, same count, other values
    np.testing.assert_array_equal(mlr.Memory.open(tmp_path).inputs(pre), stack(new, "camera").reshape(3, -1))


def test_samples_left_out_change_the_cached_rows(root):
    path, samples, provenance = root
    pre = mlr.Preprocess.vector(3, channel="command")
    np.testing.assert_array_equal(mlr.Memory.open(path).inputs(pre), stack(samples, "command"))
    (path / "b" / "images" / "camera" / "000001.png").unlink()
    kept = [i for i, p in enumerate(provenance) if p[:2] != ("b", 1)]
    X = mlr.Memory.open(path, skip_damaged=True).inputs(pre)
    np.testing.assert_array_equal(X, stack([samples[i] for i in kept], "command"))


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage", "other shape", "other dtype", "header only"])
def test_a_damaged_cache_file_is_rebuilt(root, damage):
    path, samples, _ = root
    pre = mlr.Preprocess.image(H, W, 3, gray=False, channel="camera")
    oracle = stack(samples, "camera").reshape(12, -1)
    np.testing.assert_array_equal(mlr.Memory.open(path).inputs(pre), oracle)
    (name,) = cache_files(path)
    cached = path / ".mlr-cache" / name
    data = cached.read_bytes()
    if damage == "truncated":
        cached.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        cached.write_bytes(b"")
    elif damage == "garbage":
        cached.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif damage == "other shape":
        np.save(cached, oracle[:5])
    elif damage == "other dtype":
        np.save(cached, oracle.astype(np.float32))
    else:
        cached.write_bytes(data[:128])
    X = mlr.Memory.open(path).inputs(pre)
    np.testing.assert_array_equal(X, oracle)
    assert cache_files(path) == [name]
    assert cached.stat().st_size == len(data)


def test_the_cache_file_is_built_a_chunk_of_rows_at_a_time(root):
    path, samples, _ = root
    pre = mlr.Preprocess.image(H, W, 3, gray=False, channel="camera")
    oracle = stack(samples, "camera").reshape(12, -1)
    seen = []
    # a quarter of 4 KB holds 3 rows of 288 bytes: four chunks
    cached = mlr.Memory.open(path).input_file(pre, memory_limit=4096, progress=seen.append)
    assert cached.parent == path / ".mlr-cache" and cached.suffix == ".npy"
    np.testing.assert_array_equal(np.load(cached), oracle)
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    assert len({round(f, 6) for f in seen}) >= 4  # every chunk reported
    stat = cached.stat()
    assert mlr.Memory.open(path).input_file(pre) == cached  # found, not rebuilt
    assert (cached.stat().st_ino, cached.stat().st_mtime_ns) == (stat.st_ino, stat.st_mtime_ns)
    np.testing.assert_array_equal(mlr.Memory.open(path).inputs(pre), oracle)
    with pytest.raises(ValueError, match="expected a size like '1GB'"):
        mlr.Memory.open(path).input_file(pre, memory_limit="lots")
    alone = mlr.Memory.of([str(r.path) for r in mlr.Memory.open(path).recordings])
    with pytest.raises(ValueError, match="has no root to keep a cache in"):
        alone.input_file(pre)
    # the binding fills rows from a first one, and says what fits
    part = np.empty((5, oracle.shape[1]), np.uint8)
    alone._core.fill_inputs(pre, part, None, 7)
    np.testing.assert_array_equal(part, oracle[7:])
    with pytest.raises(ValueError, match=r"expected a writable C-order \(at most 2 rows, 288\) uint8 array, "
                                         r"got uint8 \(5, 288\)"):
        alone._core.fill_inputs(pre, part, None, 10)
    for first in (13, -2):
        with pytest.raises(ValueError, match=rf"expected a first row in \[0, 12\] \(or -1: every row\), got {first}"):
            alone._core.fill_inputs(pre, part, None, first)
    with pytest.raises(ValueError, match=r"expected a writable C-order \(12, 288\) uint8 array, got uint8 \(5, 288\)"):
        alone._core.fill_inputs(pre, part)
    with pytest.raises(ValueError, match=r"got float32 \(12, 288\)"):
        alone._core.fill_inputs(pre, np.empty((12, 288), np.float32))
    frozen = np.zeros((12, 288), np.uint8)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match=r"got uint8 \(12, 288\), read-only"):
        alone._core.fill_inputs(pre, frozen)
    with pytest.raises(ValueError, match=r"got uint8 \(12, 288\), not C-order"):
        alone._core.fill_inputs(pre, np.zeros((288, 12), np.uint8).T)


def test_a_cache_that_cannot_be_built_leaves_nothing(root):
    path, _, _ = root
    (path / "b" / "images" / "camera" / "000003.png").unlink()
    with pytest.raises(mlr.FormatError, match="000003.png"):
        mlr.Memory.open(path).inputs(mlr.Preprocess.image(H, W, 3, channel="camera"))
    assert cache_files(path) == []


# ---- damaged samples ----


def test_a_missing_image_names_the_sample(root):
    path, samples, _ = root
    missing = path / "b" / "images" / "camera" / "000002.png"
    missing.unlink()
    m = mlr.Memory.open(path)
    assert len(m) == 12 and m.issues == []  # found when the image is needed, not before
    for cache in (False, True):
        with pytest.raises(mlr.FormatError, match=f"{missing}: missing: sample 2 recorded it"):
            m.inputs(mlr.Preprocess.image(H, W, 3, channel="camera"), cache=cache)
    # what does not need that image still works
    np.testing.assert_array_equal(m.inputs(mlr.Preprocess.image(H, W, 3, gray=False, channel="mono"), cache=False),
                                  stack(samples, "mono").reshape(12, -1))
    np.testing.assert_array_equal(m.outputs("command"), stack(samples, "command"))


def test_the_first_bad_row_is_the_one_named(root):
    path, _, _ = root
    # rows 3 and 11 (of recordings 2026-01-02 and b): the error names the earlier one
    (path / "b" / "images" / "camera" / "000004.png").unlink()
    (path / "2026-01-02_08-00-00" / "images" / "camera" / "000000.png").write_bytes(b"garbage")
    for _ in range(3):
        with pytest.raises(mlr.FormatError, match=r"2026-01-02_08-00-00/images/camera/000000.png: differs"):
            mlr.Memory.open(path).inputs(mlr.Preprocess.image(H, W, 3, channel="camera"), cache=False)


@pytest.mark.parametrize("damage", ["missing", "garbage", "other image"])
def test_skip_damaged_leaves_the_sample_out_and_reports_it(root, damage):
    path, samples, provenance = root
    image = path / "2026-01-02_08-00-00" / "images" / "camera" / "000001.png"
    if damage == "missing":
        image.unlink()
    elif damage == "garbage":
        image.write_bytes(b"\x89PNG garbage")
    else:
        mlr.write_image(image, np.zeros((H, W, 3), np.uint8))
    with pytest.raises(mlr.FormatError, match="000001.png"):
        mlr.Memory.open(path).inputs(mlr.Preprocess.image(H, W, 3, channel="camera"), cache=False)
    m = mlr.Memory.open(path, skip_damaged=True)
    kept = [i for i, p in enumerate(provenance) if p[:2] != ("2026-01-02_08-00-00", 1)]
    assert len(m) == 11
    assert [(p.recording, p.index, p.time_stamp) for p in m.provenance] == [provenance[i] for i in kept]
    kinds = [(i.kind, i.sample, i.file) for i in m.issues]
    assert kinds == [("missing image" if damage == "missing" else "damaged image", 1, str(image))]
    X = m.inputs(mlr.Preprocess.image(H, W, 3, gray=False, channel="camera"))
    np.testing.assert_array_equal(X, stack([samples[i] for i in kept], "camera").reshape(11, -1))
    np.testing.assert_array_equal(m.outputs("command"), stack([samples[i] for i in kept], "command"))

"""`mlr memory ls | info | check | repair | import-seed | export-seed`, the seed layout from
Python, and `mlr learn` from a memory root."""

import os

import numpy as np
import pytest

import mlr

H, W = 12, 16



def frame(i):
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = (np.arange(W) * 9 + i) % 256
    img[..., 1] = (np.arange(H)[:, None] * 13) % 256
    img[..., 2] = 7 * i % 256
    return img


def record(root, label, n, dtype="float32", start=0):
    rng = np.random.default_rng(start)
    values = []
    with mlr.Recording.create(root, mlr.Schema.forklift(H, W, dtype), label=label, durability="close") as rec:
        for i in range(n):
            v = dict(ir=rng.uniform(0, 4, 8), pose=rng.uniform(-5, 5, 3), action=rng.uniform(-1, 1, 3))
            rec.append(camera=frame(start + i), time_stamp=1000.0 + i, **v)
            values.append(v)
    return root / label, values


@pytest.fixture
def memory(tmp_path):
    root = tmp_path / "memory"
    record(root, "2026-12-13_10-00-00", 8)
    record(root, "2026-12-13_11-00-00", 5, start=100)
    (root / "notes").mkdir()
    return root


def test_ls_and_info(memory, mlr_cli):
    out = mlr_cli("memory", "ls", memory).stdout
    assert "2026-12-13_10-00-00  8" in out and "2026-12-13_11-00-00  5" in out
    assert "2 recording(s), 13 samples" in out
    assert "skipped (not a recording)" in out and "notes" in out
    info = mlr_cli("memory", "info", memory / "2026-12-13_10-00-00").stdout
    assert "samples     8" in info
    assert "camera       image   uint8" in info and "12 x 16 x 3" in info
    assert "(front, l, ll, lll, rear, rrr, rr, r)" in info
    assert "2 recording(s) under" in mlr_cli("memory", "info", memory).stdout


def test_check_and_repair_agree_and_say_what_they_did(memory, mlr_cli):
    rec = memory / "2026-12-13_10-00-00"
    assert mlr_cli("memory", "check", memory, "-q").returncode == 0
    journal = rec / "journal.bin"
    with open(journal, "ab") as f:
        f.write(b"\x01" * 37)  # an interrupted append
    (rec / "images" / "camera" / "000008.png.tmp").write_bytes(b"half")
    check = mlr_cli("memory", "check", memory, "-q", check=False)
    assert check.returncode == 1
    assert "torn tail (repair removes it)" in check.stdout and "37 bytes" in check.stdout
    assert "orphan file (repair removes it)" in check.stdout and "000008.png.tmp" in check.stdout
    dry = mlr_cli("memory", "repair", memory, "--dry-run")
    assert "would remove torn tail" in dry.stdout
    assert (rec / "images" / "camera" / "000008.png.tmp").exists()
    size_before = journal.stat().st_size
    out = mlr_cli("memory", "repair", memory)
    assert "removed torn tail" in out.stdout and "removed orphan file" in out.stdout
    assert "removed 2 item(s)" in out.stdout
    assert journal.stat().st_size == size_before - 37
    assert not (rec / "images" / "camera" / "000008.png.tmp").exists()
    assert mlr_cli("memory", "check", memory, "-q").returncode == 0
    assert len(mlr.Recording.open(rec)) == 8


def test_repair_leaves_what_it_cannot_fix_and_says_so(memory, mlr_cli):
    rec = memory / "2026-12-13_11-00-00"
    (rec / "images" / "camera" / "000002.png").unlink()
    out = mlr_cli("memory", "repair", rec, check=False)
    assert out.returncode == 1
    assert "left missing image (repair does not remove it)" in out.stdout
    assert len(mlr.Recording.open(rec)) == 5


def test_seed_round_trip_through_the_command_line(memory, tmp_path, mlr_cli):
    out = mlr_cli("memory", "export-seed", memory, tmp_path / "seed", "-q").stdout
    assert "exported 2 recording(s), 13 samples" in out
    seed = tmp_path / "seed" / "2026-12-13_10-00-00"
    assert sorted(os.listdir(seed))[:2] == ["camera_images", "data_0000.xml"]
    assert (seed / "camera_images" / "camera_image_0007.png").is_file()
    text = (seed / "data_0003.xml").read_text()
    for key in mlr.seed_layout.SEED_KEYS:
        assert f"<{key}>" in text
    out = mlr_cli("memory", "import-seed", tmp_path / "seed", tmp_path / "back", "-q").stdout
    assert "imported 2 recording(s), 13 samples" in out
    for label in ("2026-12-13_10-00-00", "2026-12-13_11-00-00"):
        a, b = mlr.Recording.open(memory / label), mlr.Recording.open(tmp_path / "back" / label)
        assert len(a) == len(b)
        for channel in ("ir", "pose", "action"):
            np.testing.assert_array_equal(a.numeric(channel).astype(np.float64), b.numeric(channel))
        np.testing.assert_array_equal(b.numeric("data_index").ravel(), a.indices)
        for i in range(len(a)):
            np.testing.assert_array_equal(a.image("camera", i), b.image("camera", i))
    # importing again would overwrite: refused, nothing changed
    again = mlr_cli("memory", "import-seed", tmp_path / "seed", tmp_path / "back", "-q", check=False)
    assert again.returncode == 1 and "exists already" in again.stderr


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_native_to_seed_to_native_is_lossless(tmp_path, dtype):
    rec, values = record(tmp_path / "m", "run-1", 6, dtype=dtype)
    seed = mlr.export_seed(rec, tmp_path / "s")
    report = mlr.import_seed(seed, tmp_path / "n")
    assert report["samples"] == 6 and report["skipped"] == []
    a, b = mlr.Recording.open(rec), mlr.Recording.open(report["recording"])
    for channel in ("ir", "pose", "action"):
        assert b.numeric(channel).dtype == np.float64
        np.testing.assert_array_equal(a.numeric(channel).astype(np.float64), b.numeric(channel))
    for i in range(6):
        assert open(a._read().image_path("camera", i), "rb").read() == open(b._read().image_path("camera", i), "rb").read()
    # and seed -> native -> seed writes the same files
    again = mlr.export_seed(report["recording"], tmp_path / "s2")
    for name in sorted(os.listdir(seed)):
        if name.endswith(".xml"):
            assert (seed / name).read_bytes() == (again / name).read_bytes(), name


def test_import_seed_bad_sample_policy(tmp_path, mlr_cli):
    rec, _ = record(tmp_path / "m", "r", 5)
    seed = mlr.export_seed(rec, tmp_path / "s")
    text = (seed / "data_0002.xml").read_text()
    start = text.index("<desired_velocity>") + len("<desired_velocity>")
    end = text.index("</desired_velocity>")
    (seed / "data_0002.xml").write_text(text[:start] + ".Nan" + text[end:])
    with pytest.raises(mlr.FormatError, match=r"data_0002.xml.*desired_velocity"):
        mlr.import_seed(seed, tmp_path / "n")
    assert not (tmp_path / "n" / "r").exists()
    out = mlr_cli("memory", "import-seed", seed, tmp_path / "n", "--skip-bad", "-q").stdout
    assert "skipped" in out and "data_0002.xml" in out and "1 bad sample(s) skipped" in out
    assert len(mlr.Recording.open(tmp_path / "n" / "r")) == 4
    # a truncated file: the strict import names it and writes nothing
    (seed / "data_0002.xml").write_text(text[: len(text) // 2])
    failed = mlr_cli("memory", "import-seed", seed, tmp_path / "strict", "-q", check=False)
    assert failed.returncode == 1 and "data_0002.xml" in failed.stderr
    assert not (tmp_path / "strict" / "r").exists()


def test_export_seed_needs_the_forklift_channels(tmp_path, mlr_cli):
    with mlr.Recording.create(tmp_path / "m", mlr.Schema([mlr.Channel.numeric("speed", [1])]), label="x") as rec:
        rec.append(speed=1.0)
    out = mlr_cli("memory", "export-seed", tmp_path / "m" / "x", tmp_path / "s", check=False)
    assert out.returncode == 1 and "needs the forklift's channel 'camera'" in out.stderr


def test_learn_from_a_memory_root(memory, tmp_path, mlr_cli):
    out = mlr_cli("learn", memory, "-n", 3, "-q", "-o", tmp_path / "m.mlr").stdout
    assert "learned from 13 samples of 2 recording(s)" in out
    e = mlr.Model.load(tmp_path / "m.mlr").eigenspace
    assert e.n_samples == 13 and e.preprocess.output_shape == (12, 16, 1)
    m = mlr.Memory.open(memory)
    X = m.inputs(e.preprocess)
    ref = mlr.learn(np.asarray(X), n_components=3)
    np.testing.assert_allclose(e.singular_values, ref.singular_values, rtol=1e-6)
    assert any(p.name == ".mlr-cache" for p in memory.iterdir())


@pytest.mark.parametrize(
    "args, message",
    [
        (["memory", "ls", "/no/such/root"], "no such folder"),
        (["memory", "info", "{tmp}/empty"], "no recordings here"),
        (["memory", "import-seed", "{tmp}/empty", "{tmp}/x"], "no seed-layout recordings"),
        (["memory", "export-seed", "{tmp}/empty", "{tmp}/x"], "no recordings here"),
    ],
)
def test_user_errors_exit_2_with_a_message(tmp_path, args, message, mlr_cli):
    (tmp_path / "empty").mkdir()
    out = mlr_cli(*[a.replace("{tmp}", str(tmp_path)) for a in args], check=False)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr

"""The model file: bit-exact round trip, and for every truncation, random byte flip
and foreign file a FormatError naming the file, never a crash."""

import os

import numpy as np
import pytest

import mlr
from conftest import structured


@pytest.fixture
def small_model(rng):
    X = structured(rng, 12, 40)
    return mlr.learn(X, n_components=3, preprocess=mlr.Preprocess.image(5, 8, 1, gray=False))


def test_round_trip_is_bit_exact(tmp_path, small_model):
    path = tmp_path / "m.mlr"
    small_model.save(path)
    loaded = mlr.Eigenspace.load(path)
    for name in ["mean", "components", "singular_values", "eigenvalues", "explained_variance_ratio"]:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(small_model, name))
    assert loaded.total_variance == small_model.total_variance
    assert loaded.n_samples == small_model.n_samples
    assert loaded.preprocess == small_model.preprocess
    again = tmp_path / "again.mlr"
    loaded.save(again)
    assert path.read_bytes() == again.read_bytes()


def test_save_replaces_atomically(tmp_path, small_model):
    path = tmp_path / "m.mlr"
    path.write_bytes(b"old contents")
    small_model.save(path)
    assert mlr.Eigenspace.load(path).n_components == 3
    assert [p.name for p in tmp_path.iterdir()] == ["m.mlr"]  # no temporary left behind


def test_every_truncation_is_a_format_error(tmp_path, small_model):
    path = tmp_path / "m.mlr"
    small_model.save(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mlr"
    for length in range(len(data)):
        cut.write_bytes(data[:length])
        with pytest.raises(mlr.FormatError, match="cut.mlr"):
            mlr.Eigenspace.load(cut)


def test_random_byte_flips_are_format_errors(tmp_path, small_model, rng):
    path = tmp_path / "m.mlr"
    small_model.save(path)
    data = bytearray(path.read_bytes())
    bad = tmp_path / "bad.mlr"
    for _ in range(1500):
        flipped = bytearray(data)
        at = int(rng.integers(len(data)))
        flipped[at] ^= int(rng.integers(1, 256))
        bad.write_bytes(bytes(flipped))
        with pytest.raises(mlr.FormatError):
            mlr.Eigenspace.load(bad)


def test_appended_bytes_are_reported(tmp_path, small_model):
    path = tmp_path / "m.mlr"
    small_model.save(path)
    with open(path, "ab") as f:
        f.write(b"extra")
    with pytest.raises(mlr.FormatError, match="5 unexpected bytes"):
        mlr.Eigenspace.load(path)


@pytest.mark.parametrize(
    "contents, message",
    [
        (b"", "truncated"),
        (b"\x89PNG\r\n\x1a\n" + bytes(100), "not an mlr file"),
        (b"hello world, this is a text file and not a model at all" * 3, "not an mlr file"),
    ],
)
def test_foreign_files(tmp_path, contents, message):
    path = tmp_path / "foreign.bin"
    path.write_bytes(contents)
    with pytest.raises(mlr.FormatError, match=message):
        mlr.Eigenspace.load(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError):
        mlr.Eigenspace.load(tmp_path / "missing.mlr")
    with pytest.raises(mlr.FormatError, match="not a regular file"):
        mlr.Eigenspace.load(tmp_path)


def test_format_error_is_a_value_error():
    assert issubclass(mlr.FormatError, ValueError)


def test_unwritable_destination(tmp_path, small_model):
    with pytest.raises(OSError):
        small_model.save(tmp_path / "no" / "such" / "dir" / "m.mlr")
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(PermissionError):
            small_model.save(locked / "m.mlr")

"""Image files: round trips, and missing, empty or corrupt files as clear errors."""

import numpy as np
import pytest

import mlr
from mlr import _core


@pytest.mark.parametrize("shape", [(10, 14), (10, 14, 3)])
def test_png_round_trip(tmp_path, rng, shape):
    image = rng.integers(0, 256, shape, dtype=np.uint8)
    path = tmp_path / "a.png"
    mlr.write_image(path, image)
    np.testing.assert_array_equal(mlr.read_image(path), image)


def test_load_images_in_parallel_matches_one_by_one(tmp_path, rng):
    images = rng.integers(0, 256, (9, 12, 16, 3), dtype=np.uint8)
    paths = []
    for i, image in enumerate(images):
        paths.append(str(tmp_path / f"f{i}.png"))
        mlr.write_image(paths[-1], image)
    pre = mlr.Preprocess.image(12, 16, 3, gray=True, height=6, width=8)
    X = _core.load_images(paths, pre)
    assert X.shape == (9, 48)
    for i, image in enumerate(images):
        np.testing.assert_array_equal(X[i], pre.apply(image))


def test_bad_files(tmp_path, rng):
    with pytest.raises(FileNotFoundError):
        mlr.read_image(tmp_path / "missing.png")
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(mlr.FormatError, match="empty"):
        mlr.read_image(empty)
    good = tmp_path / "good.png"
    mlr.write_image(good, rng.integers(0, 256, (20, 20, 3), dtype=np.uint8))
    data = good.read_bytes()
    for cut in (8, 30, len(data) // 2):
        broken = tmp_path / f"cut{cut}.png"
        broken.write_bytes(data[:cut])
        with pytest.raises(mlr.FormatError, match="not a decodable image"):
            mlr.read_image(broken)


def test_load_images_names_the_odd_one(tmp_path, rng):
    paths = []
    for i, shape in enumerate([(8, 8, 3), (8, 8, 3), (9, 8, 3)]):
        paths.append(str(tmp_path / f"f{i}.png"))
        mlr.write_image(paths[-1], rng.integers(0, 256, shape, dtype=np.uint8))
    with pytest.raises(ValueError, match=r"f2\.png.*expected an image of 8 x 8 x 3, got 9 x 8 \(its header\)"):
        _core.load_images(paths, mlr.Preprocess.image(8, 8, 3))


def test_write_image_rejects_bad_arrays(tmp_path):
    with pytest.raises(ValueError, match="uint8"):
        mlr.write_image(tmp_path / "x.png", np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError):
        mlr.write_image(tmp_path / "x.png", np.zeros((4, 4, 2), np.uint8))

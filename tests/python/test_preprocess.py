"""mlr.Preprocess: validation, the image transform (gray, resize) and its saved form."""

import pickle

import numpy as np
import pytest

import mlr


def test_vector():
    p = mlr.Preprocess.vector(12)
    assert p.kind == "vector" and p.n_features == 12 and p.input_shape == (12,)


def test_gray_matches_bt601(rng):
    image = rng.integers(0, 256, (6, 9, 3), dtype=np.uint8)
    p = mlr.Preprocess.image(6, 9, 3, gray=True)
    out = p.apply(image)
    assert out.shape == (54,) and out.dtype == np.uint8
    expected = image.astype(np.float64) @ [0.299, 0.587, 0.114]
    assert np.max(np.abs(out.astype(np.float64) - expected.ravel())) <= 1.0


def test_resize_by_area_averages_blocks(rng):
    image = rng.integers(0, 256, (8, 12), dtype=np.uint8)
    p = mlr.Preprocess.image(8, 12, 1, gray=False, height=4, width=6)
    out = p.apply(image).reshape(4, 6)
    expected = image.reshape(4, 2, 6, 2).astype(np.float64).mean(axis=(1, 3))
    assert np.max(np.abs(out - expected)) <= 0.5 + 1e-9
    assert p.output_shape == (4, 6, 1) and p.n_features == 24


def test_colour_kept(rng):
    image = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    p = mlr.Preprocess.image(4, 5, 3, gray=False)
    np.testing.assert_array_equal(p.apply(image), image.ravel())


def test_json_and_pickle_round_trip():
    p = mlr.Preprocess.image(48, 64, 3, gray=True, height=24, width=32)
    assert mlr.Preprocess.from_json(p.to_json()) == p
    assert pickle.loads(pickle.dumps(p)) == p
    assert "image" in repr(p)


@pytest.mark.parametrize(
    "args, message",
    [
        ((0, 5, 3), "image size"),
        ((5, 5, 2), "1 or 3 channels, got 2"),
        ((5, 5, 1, True), "gray conversion needs 3 channels"),
        ((5, 5, 3, True, 4, 0), "output size"),
    ],
)
def test_bad_image_transforms(args, message):
    with pytest.raises(ValueError, match=message):
        mlr.Preprocess.image(*args)


def test_apply_checks_the_shape(rng):
    p = mlr.Preprocess.image(6, 9, 3)
    with pytest.raises(ValueError, match=r"expected an image of 6 x 9 x 3, got 6 x 8 x 3"):
        p.apply(np.zeros((6, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        p.apply(np.zeros((6, 9, 3), np.float32))
    with pytest.raises(ValueError, match="vector transform"):
        mlr.Preprocess.vector(3).apply(np.zeros((1, 3), np.uint8))


@pytest.mark.parametrize("text", ["", "{", '{"kind": "hologram"}', "[" * 50, '{"kind": "vector"}'])
def test_bad_json(text):
    with pytest.raises(ValueError):
        mlr.Preprocess.from_json(text)


def test_a_fused_parts_output_shape():
    image = mlr.Preprocess.image_part("camera", 120, 160, 3, True, 15, 20)
    same = mlr.Preprocess.image_part("camera", 120, 160, 3, False)
    vector = mlr.Preprocess.vector_part("ir", 8)
    assert image.output_shape == (15, 20, 1) and image.n_features == 300
    assert same.output_shape == (120, 160, 3) and same.n_features == 120 * 160 * 3
    assert vector.output_shape == (8,)


def test_color_conversions_match_numpy(rng):
    image = rng.integers(0, 256, (8, 10, 3), dtype=np.uint8)
    image[2, 3] = (184, 146, 94)
    image[5, 7] = (188, 142, 98)  # within 4 of the key in every channel
    image[6, 1] = (189, 146, 94)  # one channel 5 off
    excess = mlr.Preprocess.image(8, 10, 3, color="red_excess")
    assert excess.color == "red_excess" and excess.output_shape == (8, 10, 1)
    np.testing.assert_array_equal(excess.apply(image), np.maximum(image[..., 0].astype(int) - image[..., 2], 0).ravel())
    key = mlr.Preprocess.image(8, 10, 3, color="key:184,146,94,4")
    inside = (np.abs(image.astype(int) - [184, 146, 94]) <= 4).all(axis=2)
    np.testing.assert_array_equal(key.apply(image), np.where(inside, 255, 0).ravel())
    assert key.apply(image).reshape(8, 10)[2, 3] == 255 and key.apply(image).reshape(8, 10)[6, 1] == 0
    assert mlr.Preprocess.from_json(key.to_json()) == key
    assert mlr.Preprocess.image(8, 10, 3, gray=False, color="gray") == mlr.Preprocess.image(8, 10, 3, gray=True)
    with pytest.raises(ValueError, match="red_excess conversion needs 3 channels"):
        mlr.Preprocess.image(8, 10, 1, color="red_excess")
    with pytest.raises(ValueError, match="expected color=None or a name"):
        mlr.Preprocess.image(8, 10, 3, color=3)

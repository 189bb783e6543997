"""The mlr command: example data, learn from images and .npy, info, convert, errors."""

import subprocess
import sys

import numpy as np
import pytest

import mlr


def run(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "mlr", *map(str, args)], capture_output=True, text=True)
    if check and result.returncode != 0:
        raise AssertionError(f"mlr {' '.join(map(str, args))} failed:\n{result.stdout}\n{result.stderr}")
    return result


def test_example_then_learn(tmp_path):
    out = run("example", tmp_path / "ex", "--frames", 60, "--size", "36x48")
    assert "wrote 60 frames" in out.stdout
    images = tmp_path / "ex" / "images"
    assert len(list(images.glob("*.png"))) == 60
    out = run("learn", images, "-n", 5)
    assert "read 60 images of 36 x 48 x 3" in out.stdout
    assert "components        5 of 1728 features" in out.stdout
    model = mlr.Eigenspace.load(tmp_path / "ex" / "model.mlr")
    assert model.n_components == 5
    assert model.preprocess.output_shape == (36, 48, 1)


def test_learn_npy_resize_and_retained_variance(tmp_path, rng):
    frames = rng.integers(0, 256, (30, 20, 24, 3), dtype=np.uint8)
    np.save(tmp_path / "frames.npy", frames)
    out = run("learn", tmp_path / "frames.npy", "--gray", "--resize", "10x12", "-r", 0.8,
              "-o", tmp_path / "m.mlr")
    assert "wrote" in out.stdout
    model = mlr.Eigenspace.load(tmp_path / "m.mlr")
    assert model.n_features == 120 and model.explained_variance_ratio.sum() >= 0.8


def test_info_and_convert(tmp_path, rng):
    X = rng.integers(0, 256, (20, 30), dtype=np.uint8)
    np.save(tmp_path / "x.npy", X)
    run("learn", tmp_path / "x.npy", "-n", 3, "-q")
    assert "components        3 of 30" in run("info", tmp_path / "x.mlr").stdout
    run("convert", tmp_path / "x.mlr", tmp_path / "x.xml")
    run("convert", tmp_path / "x.xml", tmp_path / "back.mlr")
    a, b = mlr.Eigenspace.load(tmp_path / "x.mlr"), mlr.Eigenspace.load(tmp_path / "back.mlr")
    np.testing.assert_array_equal(a.components, b.components)


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["learn", "/no/such/path"], 2, "no such file or folder"),
        (["learn", "{tmp}"], 2, "no image files"),
        (["learn", "{tmp}/x.npy", "-n", "99"], 1, "n_components must be in"),
        (["info", "{tmp}/x.npy"], 1, "not an mlr file"),
    ],
)
def test_errors_are_one_line_without_traceback(tmp_path, args, code, message):
    np.save(tmp_path / "x.npy", np.zeros((5, 4), np.uint8) + np.arange(4, dtype=np.uint8))
    result = run(*[a.format(tmp=tmp_path) for a in args], check=False)
    assert result.returncode == code
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_version():
    assert run("--version").stdout.strip() == f"mlr {mlr.__version__}"

"""The mlr command: example data, learn from images and .npy, info, convert, errors."""

import numpy as np
import pytest

import mlr


def test_example_then_learn(tmp_path, mlr_cli):
    out = mlr_cli("example", tmp_path / "ex", "--frames", 60, "--size", "36x48")
    assert "wrote 60 frames" in out.stdout
    images = tmp_path / "ex" / "images"
    assert len(list(images.glob("*.png"))) == 60
    out = mlr_cli("learn", images, "-n", 5)
    assert "read 60 images of 36 x 48 x 3" in out.stdout
    assert "components        5 of 1728 features" in out.stdout
    model = mlr.Eigenspace.load(tmp_path / "ex" / "model.mlr")
    assert model.n_components == 5
    assert model.preprocess.output_shape == (36, 48, 1)


def test_learn_npy_resize_and_retained_variance(tmp_path, rng, mlr_cli):
    frames = rng.integers(0, 256, (30, 20, 24, 3), dtype=np.uint8)
    np.save(tmp_path / "frames.npy", frames)
    out = mlr_cli("learn", tmp_path / "frames.npy", "--gray", "--resize", "10x12", "-r", 0.8,
                  "-o", tmp_path / "m.mlr")
    assert "wrote" in out.stdout
    model = mlr.Eigenspace.load(tmp_path / "m.mlr")
    assert model.n_features == 120 and model.explained_variance_ratio.sum() >= 0.8


def test_info_and_convert(tmp_path, rng, mlr_cli):
    X = rng.integers(0, 256, (20, 30), dtype=np.uint8)
    np.save(tmp_path / "x.npy", X)
    mlr_cli("learn", tmp_path / "x.npy", "-n", 3, "-q")
    assert "components        3 of 30" in mlr_cli("info", tmp_path / "x.mlr").stdout
    mlr_cli("convert", tmp_path / "x.mlr", tmp_path / "x.xml")
    mlr_cli("convert", tmp_path / "x.xml", tmp_path / "back.mlr")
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
def test_errors_are_one_line_without_traceback(tmp_path, args, code, message, mlr_cli):
    np.save(tmp_path / "x.npy", np.zeros((5, 4), np.uint8) + np.arange(4, dtype=np.uint8))
    result = mlr_cli(*[a.format(tmp=tmp_path) for a in args], check=False)
    assert result.returncode == code
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_version(mlr_cli):
    assert mlr_cli("--version").stdout.strip() == f"mlr {mlr.__version__}"


def test_index_then_recognize(tmp_path, mlr_cli, mlr_recognize):
    import json

    mlr_cli("example", tmp_path / "ex", "--frames", 40, "--size", "24x32")
    images = tmp_path / "ex" / "images"
    mlr_cli("learn", images, "-n", 6, "-q")
    out = mlr_cli("index", tmp_path / "ex" / "model.mlr", images, "--commands", tmp_path / "ex" / "commands.csv", "-q")
    assert "indexed 40 frames with 2 command values" in out.stdout
    model = mlr.Model.load(tmp_path / "ex" / "model.mlr")  # the model now holds its memory
    r = model.recognizer
    assert len(r) == 40 and r.outputs.shape == (40, 2) and model.card["samples"] == 40
    answer = mlr_recognize("--model", tmp_path / "ex" / "model.mlr", images / "frame_0007.png")
    assert json.loads(answer.stdout)["consensus"] == 7
    # the memory index alone, for an eigenspace kept apart
    mlr_cli("learn", images, "-n", 6, "-q", "-o", tmp_path / "apart.mlr")
    mlr_cli("index", tmp_path / "apart.mlr", images, "--commands", tmp_path / "ex" / "commands.csv", "-q",
            "-o", tmp_path / "apart.idx")
    answer = mlr_recognize("--model", tmp_path / "apart.mlr", "--index", tmp_path / "apart.idx", images / "frame_0007.png")
    assert json.loads(answer.stdout)["consensus"] == 7


def test_index_checks_the_commands(tmp_path, mlr_cli):
    mlr_cli("example", tmp_path / "ex", "--frames", 10, "--size", "16x16")
    mlr_cli("learn", tmp_path / "ex" / "images", "-n", 3, "-q")
    short = tmp_path / "short.csv"
    short.write_text("frame,v\n0,1\n1,2\n")
    result = mlr_cli("index", tmp_path / "ex" / "model.mlr", tmp_path / "ex" / "images", "--commands", short,
                     check=False)
    assert result.returncode == 2 and "expected 10 rows of commands (one per image), got 2" in result.stderr

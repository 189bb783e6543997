"""mlr-recognize, the standalone C++ recognizer, end to end: images, folders and raw
float32 queries on stdin give the same answers as mlr.Recognizer in Python."""

import json
import shutil
import subprocess

import numpy as np
import pytest

import mlr
from mlr.examples import corridor_drive

BINARY = shutil.which("mlr-recognize")


@pytest.fixture(scope="module")
def memory(tmp_path_factory):
    root = tmp_path_factory.mktemp("recognize")
    images, commands = corridor_drive(frames=60, height=24, width=32, seed=3)
    pre = mlr.Preprocess.image(24, 32, 3, gray=True)
    X = np.stack([pre.apply(im) for im in images])
    e = mlr.learn(X, n_components=6, preprocess=pre)
    r = mlr.Recognizer(e, inputs=X, outputs=commands, provenance=[("drive", i, 0.1 * i) for i in range(60)])
    e.save(root / "model.mlr")
    r.save(root / "memory.idx")
    (root / "queries").mkdir()
    for i in (0, 17, 42):
        mlr.write_image(root / "queries" / f"q{i:02d}.png", images[i])
    return root, e, r, X


def run(*args, stdin=None):
    return subprocess.run([BINARY, *map(str, args)], input=stdin, capture_output=True)


def lines(result):
    return [json.loads(line) for line in result.stdout.decode().splitlines()]


def test_binary_is_on_path():
    assert BINARY is not None, "pip install . puts mlr-recognize on PATH"
    assert run("--version").stdout.decode().strip() == f"mlr-recognize {mlr.__version__}"
    assert "usage: mlr-recognize" in run("--help").stdout.decode()


def test_images_and_folders(memory):
    root, e, r, X = memory
    result = run("--model", root / "model.mlr", "--index", root / "memory.idx", root / "queries")
    assert result.returncode == 0, result.stderr
    answers = lines(result)
    assert [a["query"].rsplit("/", 1)[1] for a in answers] == ["q00.png", "q17.png", "q42.png"]
    for answer, i in zip(answers, (0, 17, 42)):
        expected = r.recognize(X[i])
        assert answer["consensus"] == expected.consensus == i
        assert answer["agreement"] == expected.agreement
        assert answer["reason"] == "match"
        for metric in ("msd", "smsd", "mncs", "smcs"):
            assert answer["best"][metric]["index"] == expected.best[metric][0]
            assert answer["best"][metric]["score"] == pytest.approx(expected.best[metric][1], rel=1e-5, abs=1e-5)
        np.testing.assert_allclose(answer["output"], expected.output, rtol=1e-6)
        assert answer["novelty"] == pytest.approx(expected.novelty, rel=1e-4)
        assert answer["provenance"] == {"recording": "drive", "index": i, "time_stamp": pytest.approx(0.1 * i)}


def test_raw_vectors_on_stdin(memory):
    root, e, r, X = memory
    queries = X[[5, 6]].astype(np.float32)
    result = run("--model", root / "model.mlr", "--index", root / "memory.idx", "--stdin", stdin=queries.tobytes())
    assert result.returncode == 0, result.stderr
    answers = lines(result)
    assert [a["query"] for a in answers] == [0, 1]
    assert [a["consensus"] for a in answers] == [5, 6]


def test_projected_vectors_and_rule_override(memory):
    root, e, r, X = memory
    omega = e.project(X[[9]])
    result = run("--model", root / "model.mlr", "--index", root / "memory.idx", "--stdin", "--projected",
                 "--rule", "agree", "--novelty-threshold", "none", stdin=omega.tobytes())
    answers = lines(result)
    assert answers[0]["consensus"] == 9 and answers[0]["novelty"] is None


def test_errors(memory, tmp_path):
    root, e, r, X = memory
    model, index = root / "model.mlr", root / "memory.idx"
    assert run("--model", model).returncode == 2
    assert run("--model", model, "--index", index, "--bogus", "x").returncode == 2
    missing = run("--model", tmp_path / "none.mlr", "--index", index, root / "queries")
    assert missing.returncode == 2 and b"none.mlr" in missing.stderr
    corrupt = tmp_path / "bad.idx"
    corrupt.write_bytes(index.read_bytes()[:100])
    result = run("--model", model, "--index", corrupt, root / "queries")
    assert result.returncode == 2 and b"truncated" in result.stderr
    # a bad query is reported on its line; the others are still answered
    (tmp_path / "q").mkdir()
    mlr.write_image(tmp_path / "q" / "a.png", np.zeros((24, 32, 3), np.uint8))
    mlr.write_image(tmp_path / "q" / "b.png", np.zeros((10, 10, 3), np.uint8))
    result = run("--model", model, "--index", index, tmp_path / "q")
    answers = lines(result)
    assert result.returncode == 1 and "consensus" in answers[0]
    assert "expected an image of 24 x 32 x 3, got 10 x 10 x 3" in answers[1]["error"]
    short = run("--model", model, "--index", index, "--stdin", stdin=np.zeros(10, np.float32).tobytes())
    assert short.returncode == 1 and "ended inside query 0" in lines(short)[0]["error"]

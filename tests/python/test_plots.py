"""mlr plot: the figures of a model (eigen-images, spectrum, a query and each metric's
match) and of a run (recognised against expert commands, where the forklift thought it
was), written as non-empty PNG files from the library and the command line, and what
they refuse."""

import json

import gymnasium as gym
import numpy as np
import pytest

import mlr
import mlr.envs
from mlr import plots
from mlr.evaluate import evaluate_model

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def forklift_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("plots")
    env = gym.make("mlr/Forklift-v0", width=32, height=24)
    mlr.collect(env, None, 2, work / "memory", progress=False)
    model = mlr.Model.learn(work / "memory", resize=(12, 16), n_components=8)
    model.save(work / "model.mlr")
    run = evaluate_model(model, env, [1000, 1001], baselines=["expert"], progress=False)
    from mlr.report import write_report

    run["setup"]["model"] = str(work / "model.mlr")
    write_report(work / "eval", run["results"], title="t", setup=run["setup"], env=env)
    return work


def is_png(path):
    data = path.read_bytes()
    return data[:8] == PNG and len(data) > 2000


def test_the_eigenspace_figures(forklift_run, tmp_path):
    paths = plots.eigenspace_figures(forklift_run / "model.mlr", tmp_path / "fig", count=3)
    assert set(paths) == {"eigen_images", "smallest_eigen_images", "spectrum", "search"}
    assert all(is_png(p) for p in paths.values())
    model = mlr.Model.load(forklift_run / "model.mlr")
    # without the memory the search figure is left out
    alone = plots.eigenspace_figures(model, tmp_path / "alone", memory=tmp_path / "nowhere")
    assert "search" not in alone
    with pytest.raises(ValueError, match="expected a query sample in"):
        plots.eigenspace_figures(model, tmp_path / "bad", query=10 ** 6)
    numeric = mlr.Model.learn(forklift_run / "memory", "ir,pose", n_components=3)
    with pytest.raises(ValueError, match="no image input"):
        plots.eigenspace_figures(numeric, tmp_path / "numeric")


def test_the_run_figures(forklift_run, tmp_path):
    result = forklift_run / "eval" / "result.json"
    episode = json.loads(result.read_text())["results"][0]["episodes"][0]
    # the model's episodes keep what it did beside what the expert would have done
    assert len(episode["actions"]) == len(episode["expert_actions"]) == episode["steps"]
    paths = plots.run_figures(result, tmp_path / "run")
    assert is_png(paths["commands"]) and is_png(paths["where_am_i"]) and "skipped" not in paths
    data = json.loads(result.read_text())
    data["results"] = [r for r in data["results"] if not r.get("recognizes")]
    (tmp_path / "experts.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="holds no run of a model"):
        plots.run_figures(tmp_path / "experts.json", tmp_path / "none")


def test_the_command_line_draws_them(forklift_run, tmp_path, mlr_cli):
    out = mlr_cli("plot", "eigenspace", forklift_run / "model.mlr", "-o", tmp_path / "e").stdout
    assert "spectrum" in out and is_png(tmp_path / "e" / "spectrum.png")
    out = mlr_cli("plot", "run", forklift_run / "eval", "-o", tmp_path / "r").stdout
    assert "where_am_i" in out and is_png(tmp_path / "r" / "commands.png")
    missing = mlr_cli("plot", "eigenspace", tmp_path / "none.mlr", check=False)
    assert missing.returncode == 2 and "no such model file" in missing.stderr
    missing = mlr_cli("plot", "run", tmp_path, check=False)
    assert missing.returncode == 2 and "no result.json" in missing.stderr


def test_route_position_is_the_arc_length_of_the_closest_point_on_the_route():
    from mlr import _core

    route = [(3.0, 2.0), (3.0, 17.5), (10.0, 17.5), (10.0, 2.2)]
    points = np.random.default_rng(0).uniform(0, 20, (200, 2))
    # the oracle: every segment's closest point, by brute force over a fine sampling of the route
    a, b = np.array(route[:-1]), np.array(route[1:])
    t = np.linspace(0, 1, 2001)
    samples = np.concatenate([a[j] + t[:, None] * (b[j] - a[j]) for j in range(len(a))])
    lengths = np.linalg.norm(b - a, axis=1)
    arc = np.concatenate([np.concatenate([[0], np.cumsum(lengths)[:-1]])[j] + t * lengths[j] for j in range(len(a))])
    nearest = np.linalg.norm(samples[None, :, :] - points[:, None, :], axis=2).argmin(1)
    np.testing.assert_allclose(_core.sim.route_position(route, points), arc[nearest], atol=0.02)
    with pytest.raises(ValueError, match="at least 2 waypoints"):
        _core.sim.route_position(route[:1], points)
    with pytest.raises(ValueError, match=r"expected points \(n, 2\)"):
        _core.sim.route_position(route, points[:, :1])

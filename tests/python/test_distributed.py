"""mlr.distributed on a dask.distributed LocalCluster of 2 worker processes: the model
learned across the workers (pixel blocks for more features than samples, partitions of
samples otherwise, uint8 and fused float inputs) equals the one learned on one machine
with the exact method, by the exact method and by the randomized one (each block's
products mapped over the pieces, certified), and the batch search mapped over partitions of queries equals
the recognizer's own."""

import json

import numpy as np
import pytest

import dask.distributed as distributed  # in the test extra: mlr[distributed]

import mlr
import mlr.distributed

H, W = 18, 24


@pytest.fixture(scope="module")
def client():
    """Two worker processes, one thread each, on loopback; closed after the module."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def memory(tmp_path_factory):
    """Three recordings of 40 camera images made of 6 patterns (and noise), with an IR
    vector and the action: a spectrum whose leading components are well separated."""
    root = tmp_path_factory.mktemp("distributed") / "memory"
    rng = np.random.default_rng(3)
    patterns = rng.normal(0, 1, (6, H, W, 3))
    weights = np.array([40.0, 28, 20, 12, 8, 5])
    schema = mlr.Schema([mlr.Channel.image("camera", H, W, 3), mlr.Channel.numeric("ir", [5]),
                         mlr.Channel.numeric("action", [2])])
    for r, label in enumerate(("a", "b", "c")):
        with mlr.Recording.create(root, schema, label=label) as rec:
            for i in range(40):
                z = rng.normal(0, 1, 6) * weights
                image = 120 + np.tensordot(z, patterns, 1) + rng.normal(0, 2, (H, W, 3))
                rec.append(camera=np.clip(image, 0, 255).astype(np.uint8), ir=rng.uniform(0, 5, 5) + z[:5] / 40,
                           action=[r, i])
    return root


def agree(a: mlr.Model, b: mlr.Model, rtol: float, atol: float):
    """Two models of one memory: eigenvalues, components, mean, the memory index."""
    ea, eb = a.eigenspace, b.eigenspace
    assert ea.n_components == eb.n_components and ea.n_samples == eb.n_samples
    np.testing.assert_allclose(ea.singular_values, eb.singular_values, rtol=rtol)
    np.testing.assert_allclose(ea.total_variance, eb.total_variance, rtol=rtol)
    np.testing.assert_allclose(ea.mean, eb.mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ea.components, eb.components, atol=atol)  # signs are fixed the same way
    scale = np.abs(a.recognizer.projections).max()
    np.testing.assert_allclose(a.recognizer.projections, b.recognizer.projections, atol=atol * scale)
    np.testing.assert_allclose(a.recognizer.residuals, b.recognizer.residuals, rtol=1e-3, atol=1e-3 * scale)
    np.testing.assert_array_equal(a.recognizer.outputs, b.recognizer.outputs)
    assert a.recognizer.provenance == b.recognizer.provenance
    same_numbers(json.loads(a.preprocess.to_json()), json.loads(b.preprocess.to_json()))


def same_numbers(a, b):
    """JSON values equal, numbers to 1e-9 (a fused input's scales are sums over the data)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            same_numbers(a[key], b[key])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            same_numbers(x, y)
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12)
    else:
        assert a == b


def test_pixel_blocks_give_the_single_machine_model(client, memory, tmp_path):
    # t = 120 samples of d = 432 features: the samples side, the Gram summed over 5
    # blocks of pixels two at a time (three levels of the tree)
    one = mlr.Model.learn(memory, resize=(12, 36), n_components=6, method="exact")
    assert one.eigenspace.n_features > len(one)
    many = mlr.distributed.learn(memory, client, resize=(12, 36), n_components=6,
                                 block_features=100, split_every=2)
    agree(one, many, rtol=1e-9, atol=1e-6)
    share = many.card["learned"]["distributed"]
    assert share == {"workers": 2, "side": "samples", "pieces": 5, "split_every": 2}
    assert many.card["learned"]["report"]["method"] == "exact"
    assert many.card["samples"] == 120 and many.card["recordings"] == 3
    # the same file as one machine writes: it loads, and recognises as the original
    back = mlr.Model.load(many.save(tmp_path / "m.mlr"))
    image = mlr.Memory.open(memory).recordings[2].image("camera", 11)
    assert back.recognize({"camera": image}).provenance == one.recognize({"camera": image}).provenance
    np.testing.assert_array_equal(back.recognize({"camera": image}).output, [2, 11])


def test_partitions_of_samples_give_the_single_machine_model(client, memory):
    # t = 120 samples of d = 48 features: the features side, summed over 5 partitions
    one = mlr.Model.learn(memory, resize=(6, 8), retained_variance=0.9, max_components=10, method="exact")
    many = mlr.distributed.learn(memory, client, resize=(6, 8), retained_variance=0.9, max_components=10,
                                 partition_rows=25, split_every=3)
    assert one.eigenspace.n_features < len(one)
    agree(one, many, rtol=1e-9, atol=1e-6)
    assert many.card["learned"]["distributed"]["side"] == "features"
    assert many.card["learned"]["distributed"]["pieces"] == 5


@pytest.mark.parametrize("side, resize, pieces", [("samples", (12, 36), {"block_features": 100}),
                                                   ("features", (6, 8), {"partition_rows": 25})])
def test_the_randomized_method_maps_each_block_over_the_pieces(client, memory, side, resize, pieces):
    # each block's product A U summed over the pieces: the single-machine model's
    # eigenvalues within the certified bound, its components and index to their accuracy
    one = mlr.Model.learn(memory, resize=resize, n_components=5, method="exact")
    many = mlr.distributed.learn(memory, client, resize=resize, n_components=5, method="randomized",
                                 tolerance=1e-8, split_every=2, **pieces)
    report = many.card["learned"]["report"]
    assert many.card["learned"]["distributed"]["side"] == side
    assert many.card["learned"]["distributed"]["pieces"] == 5
    assert report["method"] == "randomized" and report["certified"] and 0 < report["bound"] <= 1e-8
    # the moments, one pass a block, and the samples side's mapping back
    assert report["passes"] == 1 + report["blocks"] + (side == "samples")
    values = many.eigenspace.singular_values ** 2
    exact = one.eigenspace.singular_values ** 2
    assert np.all(np.abs(values - exact) <= report["bound"] * values + 1e-12 * exact[0])
    agree(one, many, rtol=1e-8, atol=1e-4)


def test_auto_chooses_the_randomized_method_above_the_exact_limit(client, memory, monkeypatch):
    small = mlr.distributed.learn(memory, client, resize=(6, 8), n_components=4)
    assert small.card["learned"]["report"]["method"] == "exact"
    monkeypatch.setattr(mlr.distributed, "EXACT_SIDE_LIMIT", 40)  # below d = 48
    large = mlr.distributed.learn(memory, client, resize=(6, 8), n_components=4, partition_rows=40)
    assert large.card["learned"]["report"]["method"] == "randomized"
    agree(small, large, rtol=1e-6, atol=1e-3)


def test_fused_float_inputs_and_a_list_of_recordings(client, memory):
    # a camera and an IR vector fused (float32, each scaled by the data over the cluster)
    paths = [str(r.path) for r in mlr.Memory.open(memory).recordings]
    one = mlr.Model.learn(memory, inputs="camera,ir:0.5", resize=(6, 8), n_components=5, method="exact")
    many = mlr.distributed.learn(paths, client, inputs="camera,ir:0.5", resize=(6, 8), n_components=5,
                                 partition_rows=32)
    assert many.card["memory"] is None and many.card["recordings"] == 3
    # float products on one machine carry about 1e-6 of rounding, the cluster's float64 less
    agree(one, many, rtol=1e-4, atol=1e-3)


def test_recordings_are_read_on_the_workers_named(client, memory):
    first = sorted(client.scheduler_info()["workers"])[0]
    recordings = [str(r.path) for r in mlr.Memory.open(memory).recordings]
    many = mlr.distributed.learn(memory, client, resize=(6, 8), n_components=4,
                                 workers={path: first for path in recordings})
    one = mlr.Model.learn(memory, resize=(6, 8), n_components=4, method="exact")
    agree(one, many, rtol=1e-9, atol=1e-6)


def test_batch_search_as_a_map_over_partitions_of_queries(client, memory):
    import dask
    import dask.array as da

    model = mlr.Model.learn(memory, resize=(6, 8), n_components=5)
    queries = mlr.Memory.open(memory).inputs(model.preprocess)[::3]
    rng = np.random.default_rng(1)
    queries = np.clip(queries.astype(np.int16) + rng.integers(-8, 9, queries.shape), 0, 255).astype(np.uint8)
    want_i, want_s = model.recognizer.search(queries, 3, "mncs")
    indices, scores = mlr.distributed.search(model, da.from_array(queries, chunks=(7, -1)), k=3, metric="mncs")
    got_i, got_s = dask.compute(indices, scores)
    np.testing.assert_array_equal(got_i, want_i)
    np.testing.assert_array_equal(got_s, want_s)
    # a numpy array is split by partition_rows
    got_i, _ = dask.compute(*mlr.distributed.search(model.recognizer, queries, k=3, metric="mncs", partition_rows=5))
    np.testing.assert_array_equal(got_i, want_i)


def test_bad_arguments_say_what_was_expected(client, memory, tmp_path):
    with pytest.raises(TypeError, match="expected a dask.distributed.Client, got str"):
        mlr.distributed.learn(memory, "tcp://nowhere")
    with pytest.raises(ValueError, match="block_features must be an integer >= 1, got 0"):
        mlr.distributed.learn(memory, client, block_features=0)
    with pytest.raises(ValueError, match="split_every must be an integer >= 2, got 1"):
        mlr.distributed.learn(memory, client, split_every=1)
    with pytest.raises(ValueError, match="expected at least one recording folder, got none"):
        mlr.distributed.learn([], client)
    (tmp_path / "junk").mkdir()
    with pytest.raises(ValueError, match="not readable recordings: .*junk"):
        mlr.distributed.learn([tmp_path / "junk"], client)
    with pytest.raises(ValueError, match="n_components must be in"):
        mlr.distributed.learn(memory, client, resize=(6, 8), n_components=500)
    with pytest.raises(ValueError, match="method must be 'auto', 'exact' or 'randomized', got 'fast'"):
        mlr.distributed.learn(memory, client, method="fast")
    with pytest.raises(ValueError, match=r"tolerance must be in \(0, 1\), got 0"):
        mlr.distributed.learn(memory, client, method="randomized", tolerance=0)
    with pytest.raises(ValueError, match="power_iterations must be an integer >= 0, got -2"):
        mlr.distributed.learn(memory, client, method="randomized", power_iterations=-2)
    # a block stopped short of the tolerance: a warning that says so, and the model
    with pytest.warns(RuntimeWarning, match="stopped at a certified relative eigenvalue error"):
        short = mlr.distributed.learn(memory, client, resize=(6, 8), n_components=3, method="randomized",
                                      power_iterations=0, tolerance=1e-12)
    assert not short.card["learned"]["report"]["certified"] and short.card["learned"]["report"]["blocks"] == 1
    model = mlr.Model.learn(memory, resize=(6, 8), n_components=3)
    with pytest.raises(ValueError, match=r"k must be in \[1, 120\], got 0"):
        mlr.distributed.search(model, np.zeros((2, 48), np.uint8), k=0)
    with pytest.raises(ValueError, match=r"expected queries \(m, 48\), got shape \(2, 5\)"):
        mlr.distributed.search(model, np.zeros((2, 5), np.uint8))
    with pytest.raises(TypeError, match="expected an mlr.Model or Recognizer, got int"):
        mlr.distributed.search(3, np.zeros((2, 48), np.uint8))


def test_the_products_binding_passes_errors_through_and_names_what_came():
    rng = np.random.default_rng(0)
    c = rng.normal(0, 1, (40, 12)) * np.arange(12, 0, -1)
    a = c.T @ c
    trace = float(np.trace(a))
    values, vectors, report = mlr._core._gram_products_eigenpairs(lambda u: a @ u, trace, 40, 12, n_components=3,
                                                                 tolerance=1e-9)
    np.testing.assert_allclose(values, np.linalg.eigvalsh(a)[::-1][:3], rtol=1e-9)
    assert report["certified"] and report["passes"] == report["blocks"]
    with pytest.raises(ZeroDivisionError):
        mlr._core._gram_products_eigenpairs(lambda u: 1 / 0, trace, 40, 12, n_components=3)
    with pytest.raises(ValueError, match=r"expected the product of a 12 x 7 block as a 2-D array of numbers, got"):
        mlr._core._gram_products_eigenpairs(lambda u: u[:, 0], trace, 40, 12, n_components=3)
    with pytest.raises(ValueError, match="block came back 3 x 7"):
        mlr._core._gram_products_eigenpairs(lambda u: u[:3], trace, 40, 12, n_components=3)
    with pytest.raises(ValueError, match="finite, positive trace"):
        mlr._core._gram_products_eigenpairs(lambda u: a @ u, -1.0, 40, 12, n_components=3)


def test_memory_of_reads_recordings_wherever_they_lie(memory):
    whole = mlr.Memory.open(memory)
    picked = mlr.Memory.of([r.path for r in reversed(whole.recordings)])
    assert picked.root is None and len(picked) == len(whole)
    assert [p.recording for p in picked.provenance][:1] == ["c"]
    pre = mlr.Preprocess.image(H, W, 3, gray=True, height=6, width=8)
    np.testing.assert_array_equal(picked.inputs(pre)[:40], whole.inputs(pre)[80:])
    assert "mlr.Memory(of, 3 recordings, 120 samples)" == repr(picked)
    with pytest.raises(TypeError, match="expected a list of recording folders, got one path"):
        mlr.Memory.of(str(memory))

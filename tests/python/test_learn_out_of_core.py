"""Out-of-core learning: mlr.learn over a .npy file (or a memory-mapped array) read a
chunk at a time within memory_limit, giving the model learned in memory; proven under an
enforced address-space limit (RLIMIT_AS) in a child process, where loading the same data
into memory fails: for a .npy, and for Model.learn over recordings, whose input cache is
built a chunk at a time."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import mlr


def structured_rows(path, t, d, rank=8, seed=0, chunk=1024):
    """A .npy file of t uint8 rows of d values: a few patterns and noise, written a chunk
    at a time (never all in memory)."""
    rng = np.random.default_rng(seed)
    patterns = rng.normal(0, 1, (rank, d))
    weights = 30.0 * 0.7 ** np.arange(rank)
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(t, d))
    for first in range(0, t, chunk):
        n = min(chunk, t - first)
        z = rng.normal(0, 1, (n, rank)) * weights
        out[first:first + n] = np.clip(128 + z @ patterns + rng.normal(0, 2, (n, d)), 0, 255).astype(np.uint8)
    out.flush()
    del out
    return path


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    return structured_rows(tmp_path_factory.mktemp("ooc") / "x.npy", 3000, 700)


def test_a_file_in_chunks_gives_the_model_in_memory(stored):
    X = np.load(stored)
    limit = "4MB"  # chunks of 512 rows: a pass reads six
    in_memory, report_memory = mlr.learn(X, n_components=6, method="randomized", memory_limit=limit,
                                         return_report=True)
    from_path, report_path = mlr.learn(stored, n_components=6, memory_limit=limit, return_report=True)
    mapped = mlr.learn(np.load(stored, mmap_mode="r"), n_components=6, memory_limit=limit)
    for e in (from_path, mapped):  # the same bits: the products are exact integers
        np.testing.assert_array_equal(e.singular_values, in_memory.singular_values)
        np.testing.assert_array_equal(e.components, in_memory.components)
        np.testing.assert_array_equal(e.mean, in_memory.mean)
    assert report_path["method"] == "randomized" and report_path["certified"]
    assert report_path["passes"] == report_memory["passes"]
    exact = mlr.learn(X, n_components=6, method="exact")
    np.testing.assert_allclose(from_path.eigenvalues, exact.eigenvalues, rtol=1e-6)
    # a slice of a memory-mapped array lies at its own offset in the file
    part = mlr.learn(np.load(stored, mmap_mode="r")[1000:2500], n_components=4, memory_limit=limit)
    np.testing.assert_allclose(part.eigenvalues, mlr.learn(X[1000:2500], n_components=4,
                                                           method="exact").eigenvalues, rtol=1e-6)


def test_learning_runs_under_an_enforced_memory_limit(tmp_path):
    # 60 MB of samples; the child may allocate 48 MB beyond what it holds after its
    # imports and a first learning (its threads started): loading the data fails there,
    # learning out of core within 24 MB does not
    path = structured_rows(tmp_path / "big.npy", 6000, 10000, seed=1)
    child = textwrap.dedent(f"""
        import resource, sys
        import numpy as np
        import mlr
        mlr.set_num_threads(2)
        warm = np.random.default_rng(0).integers(0, 255, (600, 5000), dtype=np.uint8)
        mlr.learn(warm, n_components=2, method="randomized", power_iterations=1)  # the threads started
        del warm
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + 48_000_000, size + 48_000_000))
        if sys.argv[1] == "load":
            np.load({str(path)!r})
        else:
            e, report = mlr.learn({str(path)!r}, n_components=5, memory_limit="24MB", return_report=True)
            print(report["passes"], report["certified"], " ".join(f"{{v:.9e}}" for v in e.eigenvalues))
    """)
    loaded = subprocess.run([sys.executable, "-c", child, "load"], capture_output=True, text=True, timeout=300)
    assert loaded.returncode != 0 and "MemoryError" in loaded.stderr, loaded.stderr[-500:]
    learned = subprocess.run([sys.executable, "-c", child, "learn"], capture_output=True, text=True, timeout=300)
    assert learned.returncode == 0, learned.stderr[-2000:]
    passes, certified, *values = learned.stdout.split()
    assert certified == "True" and int(passes) >= 5
    # the same eigenvalues as learning the rows in memory (outside the limit)
    want = mlr.learn(np.load(path), n_components=5, method="exact").eigenvalues
    np.testing.assert_allclose(np.array(values, float), want, rtol=1e-6)


def test_model_learn_out_of_core_gives_the_same_model(tmp_path):
    root = tmp_path / "memory"
    rng = np.random.default_rng(2)
    patterns = rng.normal(0, 1, (5, 24, 32))
    schema = mlr.Schema([mlr.Channel.image("camera", 24, 32, 1), mlr.Channel.numeric("action", [1])])
    with mlr.Recording.create(root, schema, label="r", durability="close") as rec:
        for i in range(400):
            z = rng.normal(0, 1, 5) * [40, 25, 15, 9, 5]
            image = np.clip(128 + np.tensordot(z, patterns, 1) + rng.normal(0, 2, (24, 32)), 0, 255)
            rec.append(camera=image.astype(np.uint8)[..., None], action=[i])
    whole = mlr.Model.learn(root, resize=(24, 32), n_components=5, method="exact")
    streamed = mlr.Model.learn(root, resize=(24, 32), n_components=5, memory_limit="2MB")
    assert streamed.card["learned"]["report"]["method"] == "randomized"
    np.testing.assert_allclose(streamed.eigenspace.eigenvalues, whole.eigenspace.eigenvalues, rtol=1e-6)
    scale = np.abs(whole.recognizer.projections).max()
    np.testing.assert_allclose(streamed.recognizer.projections, whole.recognizer.projections, atol=1e-3 * scale)
    assert streamed.recognizer.novelty_reference == pytest.approx(whole.recognizer.novelty_reference, rel=1e-3)
    image = mlr.Memory.open(root).recordings[0].image("camera", 123)
    assert streamed.recognize({"camera": image}).provenance.index == 123


def test_model_learn_builds_its_cache_and_learns_under_an_enforced_memory_limit(tmp_path):
    # 5,000 images of 96 x 128 (61 MB of inputs) in a recording; the child may allocate
    # 48 MB beyond what it holds after a first Model.learn (its threads started): the
    # inputs in memory fail there, Model.learn(memory_limit="24MB") builds the cache a
    # chunk at a time, learns from it and indexes it within the bound
    root = tmp_path / "memory"
    rng = np.random.default_rng(4)
    patterns = rng.normal(0, 1, (6, 96, 128))
    schema = mlr.Schema([mlr.Channel.image("camera", 96, 128, 1), mlr.Channel.numeric("action", [1])])
    for label, count in (("warm", 50), ("big", 5000)):
        with mlr.Recording.create(tmp_path / label, schema, label=label, durability="close") as rec:
            for i in range(count):
                z = rng.normal(0, 1, 6) * [40, 28, 20, 12, 8, 5]
                image = np.clip(128 + np.tensordot(z, patterns, 1) + rng.normal(0, 2, (96, 128)), 0, 255)
                rec.append(camera=image.astype(np.uint8)[..., None], action=[i])
    child = textwrap.dedent(f"""
        import resource, sys
        import numpy as np
        import mlr
        mlr.set_num_threads(2)
        mlr.Model.learn({str(tmp_path / "warm")!r}, resize=(96, 128), n_components=3,
                        memory_limit="24MB")  # the threads and decoders started
        memory = mlr.Memory.open({str(tmp_path / "big")!r})
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + 48_000_000, size + 48_000_000))
        if sys.argv[1] == "load":
            memory.inputs(mlr.Preprocess.image(96, 128, 1, gray=False, channel="camera"), cache=False)
        else:
            model = mlr.Model.learn(memory, resize=(96, 128), n_components=5, memory_limit="24MB")
            report = model.card["learned"]["report"]
            print(report["method"], report["certified"], " ".join(f"{{v:.9e}}" for v in model.eigenspace.eigenvalues))
            model.save({str(tmp_path / "m.mlr")!r})
    """)
    loaded = subprocess.run([sys.executable, "-c", child, "load"], capture_output=True, text=True, timeout=600)
    assert loaded.returncode != 0 and "MemoryError" in loaded.stderr, loaded.stderr[-500:]
    learned = subprocess.run([sys.executable, "-c", child, "learn"], capture_output=True, text=True, timeout=600)
    assert learned.returncode == 0, learned.stderr[-2000:]
    method, certified, *values = learned.stdout.split()
    assert method == "randomized" and certified == "True"
    # the model learned in memory, outside the limit
    whole = mlr.Model.learn(tmp_path / "big", resize=(96, 128), n_components=5, method="exact")
    assert whole.eigenspace.n_features == 96 * 128
    np.testing.assert_allclose(np.array(values, float), whole.eigenspace.eigenvalues, rtol=1e-6)
    streamed = mlr.Model.load(tmp_path / "m.mlr")
    scale = np.abs(whole.recognizer.projections).max()
    np.testing.assert_allclose(streamed.recognizer.projections, whole.recognizer.projections, atol=1e-3 * scale)


def test_bad_limits_and_files_say_what_was_expected(stored, tmp_path):
    with pytest.raises(ValueError, match="expected a size like '1GB', '512MiB' or '1000000', got 'lots'"):
        mlr.learn(stored, n_components=2, memory_limit="lots")
    with pytest.raises(ValueError, match="memory_limit 1000 bytes is below the"):
        mlr.learn(stored, n_components=2, memory_limit=1000)
    with pytest.raises(ValueError, match="the exact method needs the samples in memory"):
        mlr.learn(stored, n_components=2, method="exact")
    floats = tmp_path / "f.npy"
    np.save(floats, np.zeros((10, 4), np.float32))
    with pytest.raises(ValueError, match=r"reads uint8 samples \(t, d\) in C order; .* holds float32 \(10, 4\)"):
        mlr.learn(floats, n_components=2)
    cut = tmp_path / "cut.npy"
    cut.write_bytes(stored.read_bytes()[:5000])
    with pytest.raises(ValueError, match="is cut short: 5000 bytes"):
        mlr.learn(cut, n_components=2)
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match="is not a .npy file"):
        mlr.learn(tmp_path / "junk.npy", n_components=2)
    with pytest.raises(OSError, match="cannot read"):
        mlr.learn(tmp_path / "missing.npy", n_components=2)


def test_the_command_line_learns_out_of_core(stored, tmp_path, mlr_cli):
    out = tmp_path / "m.mlr"
    result = mlr_cli("learn", str(stored), "-n", "4", "--memory-limit", "4MB", "-q", "-o", str(out))
    assert "out of core" in result.stdout
    space = mlr.Eigenspace.load(out)  # a .npy learns an eigenspace
    np.testing.assert_allclose(space.eigenvalues, mlr.learn(np.load(stored), n_components=4,
                                                            method="exact").eigenvalues, rtol=1e-6)
    bad = mlr_cli("learn", str(stored), "-n", "4", "--memory-limit", "lots", "-q", "-o", str(out), check=False)
    assert bad.returncode != 0 and "expected a size like '1GB'" in bad.stderr

"""The learning benchmark still runs: a quick invocation of bench/learn_bench.py
(every engine, one repeat) must finish and find the engines in agreement. Speed is
the benchmark's business, not the test's."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def bench_build_dir(tmp_path: Path) -> Path:
    """Where the benchmarks build their C++ baselines: scripts/test.sh's build, which built
    them already (the benchmark's make finds them up to date), else a fresh folder."""
    built = ROOT / "build" / "cmake"
    return built if (built / "bench" / "cpp" / "mlr_read_bandwidth").exists() else tmp_path / "build"


def test_quick_benchmark_runs_and_engines_agree(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "learn_bench.py"), "--quick", "--repeats", "1",
               "--no-fetch-openblas", "--sklearn-solvers", "auto,arpack", "--json", str(tmp_path / "r.json"),
               "--build-dir", str(bench_build_dir(tmp_path))]
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "| mlr |" in result.stdout and "| cv::PCA (seed) |" in result.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["agreement"]["passed"]
    assert all(row["runs"] and all(run["ok"] for run in row["runs"]) for row in report["rows"])


def test_quick_recognition_benchmark_runs_and_engines_agree(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "recognize_bench.py"), "--quick", "--no-fetch-openblas",
               "--json", str(tmp_path / "r.json"), "--build-dir", str(bench_build_dir(tmp_path))]
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "| mlr |" in result.stdout and "seed: cv::PCA" in result.stdout and "faiss" in result.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    for part in ("paper", "scale"):
        assert not report[part]["failed"], report[part]["failed"]
        assert report[part]["agreement"] and all(check["passed"] for check in report[part]["agreement"])


def test_quick_memory_benchmark_runs_and_matrices_agree(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "memory_bench.py"), "--quick", "--repeats", "1",
               "--json", str(tmp_path / "r.json"), "--dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert '| durability="every" |' in result.stdout and "| mlr, no cache |" in result.stdout
    assert "| cv2 loop (baseline) |" in result.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["agreement"]["passed"]
    rows = report["record"] + report["inputs"]
    assert all(row["runs"] and all(run["ok"] for run in row["runs"]) for row in rows)
    # the cv2 rows ran (opencv-python-headless is in the test extra) and matched mlr's matrix
    assert any(check["run"].startswith("cv2-bgr2gray#") for check in report["agreement"]["checks"])


def test_quick_simulation_benchmark_runs(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "sim_bench.py"), "--quick", "--json", str(tmp_path / "s.json")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "| 900 x 700 | 1 | on |" in result.stdout and "| 160 x 120 | 2 | on |" in result.stdout
    report = json.loads((tmp_path / "s.json").read_text())
    assert not report["failed"] and all(row["runs"] for row in report["rows"])


def test_quick_teaching_page_benchmark_runs(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "teach_bench.py"), "--quick", "--json", str(tmp_path / "t.json")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "| 320x240 |" in result.stdout
    row = json.loads((tmp_path / "t.json").read_text())["rows"][0]
    assert row["latency_samples"] > 0 and row["frames_per_s"] > 0 and row["recorded"] > 0


def test_quick_variations_benchmark_runs_and_the_watch_stops_before_obstacles(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "variations_bench.py"), "--quick", "--json", str(tmp_path / "v.json")]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "v.json").read_text())
    assert report["designs"] == ["gray", "gray-normalized", "watch", "watch-near"] and report["variations"][0] == "none"
    for design in report["designs"]:
        assert all(e["success"] for e in report["results"][design]["none"])
    for variation in ("box", "person"):
        # the camera's gates do not see them; the watch over the rangers stops before each
        assert all(e["collision"] for e in report["results"]["gray"][variation])
        watched = report["results"]["watch"][variation]
        assert all(e["stopped"] and not e["collision"] and e["stopped"]["why"] == "watch" for e in watched)
        # with the clearance it stops nearer, and still before the obstacle
        near = report["results"]["watch-near"][variation]
        assert all(e["stopped"] and not e["collision"] for e in near)
        assert all(0 < n["stopped"]["gap"] < w["stopped"]["gap"] for n, w in zip(near, watched))
    assert "| box | watch |" in report["table"]


def test_quick_metrics_benchmark_runs(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "metrics_bench.py"), "--quick", "--json", str(tmp_path / "m.json")]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "m.json").read_text())
    assert list(report["results"]) == ["msd", "smsd", "mncs", "smcs", "vote", "agree"]
    for rule, episodes in report["results"].items():
        assert len(episodes) == 3 and all(0 <= e["all_four_agree"] <= 1 for e in episodes)
    # the agree rule stops where msd and mncs differ; the others always match
    assert sum(e["unmatched_steps"] for e in report["results"]["vote"]) == 0


def test_quick_fusion_benchmark_runs_and_searches_the_weights(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "fusion_bench.py"), "--quick", "--json", str(tmp_path / "f.json")]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=900)
    report = json.loads((tmp_path / "f.json").read_text())
    rows = report["results"]["route"]
    assert [r["model"] for r in rows] == ["camera", "ir", "pose", "camera + ir", "camera + ir + pose"]
    tried = report["searches"]["route"]
    assert len(tried["camera + ir"]) == 4 and len(tried["camera + ir + pose"]) == 16
    assert rows[4]["weights"] in [t["weights"] for t in tried["camera + ir + pose"]]


def test_quick_interop_benchmark_runs(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "interop_bench.py"), "--quick", "--json", str(tmp_path / "i.json")]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "i.json").read_text())
    assert len(report["results"]) == 5 and report["samples"] > 0
    for timing in report["results"].values():
        assert all(t > 0 for t in timing["mlr_s"] + timing["plain_s"] + timing["record_only_s"])
    assert "| ROS 2 MCAP import |" in report["table"]


def test_quick_jitter_benchmark_runs(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "jitter_bench.py"), "--quick", "--json", str(tmp_path / "j.json")]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "j.json").read_text())
    assert report["observations"] > 0 and report["repeats"] == 3
    assert [r["latency"] for r in report["rows"]][:3] == [
        "policy call, every call", "policy call, each observation's median", "policy call, each observation's minimum"]
    assert all(r["p50_ms"] > 0 and r["p99_over_p50"] >= 1 for r in report["rows"])


def test_quick_distributed_benchmark_runs_and_the_models_agree(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "distributed_bench.py"), "--quick", "--repeats", "1",
               "--json", str(tmp_path / "d.json")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "d.json").read_text())
    sides = {r["runs"][0].get("side") for r in report["results"] if r["agreement"] is not None}
    assert sides == {"samples", "features"}
    methods = {(r["runs"][0]["side"], r["runs"][0]["method"]) for r in report["results"] if r["agreement"] is not None}
    assert methods == {(side, method) for side in sides for method in ("exact", "randomized")}
    assert all(r["agreement"]["eigenvalues"] <= 1e-6 for r in report["results"] if r["agreement"] is not None)


def test_quick_out_of_core_benchmark_runs_within_its_bound(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "out_of_core_bench.py"), "--quick", "--repeats", "1",
               "--enforce", "--json", str(tmp_path / "o.json")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "o.json").read_text())
    assert report["enforced"] and len(report["results"]) == 4


def test_quick_large_memory_benchmark_runs_and_mlr_agrees_with_brute_force(tmp_path):
    command = [sys.executable, str(ROOT / "bench" / "large_memory_bench.py"), "--quick", "--repeats", "1",
               "--queries", "30", "--batch", "16", "--batch-repeats", "2", "--json", str(tmp_path / "l.json")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "l.json").read_text())
    engines = {r["engine"]: r for r in report["results"]}
    assert {"mlr-f32", "mlr-f16", "faiss-flat"} <= set(engines)
    assert engines["mlr-f16"]["runs"][0]["scan_storage"] == "float16"
    # the half store holds fewer bytes than the float one
    assert engines["mlr-f16"]["runs"][0]["memory_bytes"] < engines["mlr-f32"]["runs"][0]["memory_bytes"]

"""How responsive `mlr teach` is, measured through a real browser: camera frames per second
reaching the page while recording every step, and key-press-to-step latency (from the
page's keydown to the first state that reports the step taken with that command).

Headless chromium (Debian's, through chromium-driver) opens the page of a fresh `mlr teach`
per run; selenium holds the left and right arrow keys in turn, switching every
--switch-ms, so the forklift turns on the spot (no collisions) and every switch is one
latency sample. The page itself counts frames and latencies (window.mlr). Targets, from
the design rather than from a baseline program: the control rate (10 Hz, so 10 frames/s)
and half a control period of latency on average (a command waits for the next step).

    python bench/teach_bench.py             # 320 x 240 and 900 x 700, 3 runs of 20 s each
    python bench/teach_bench.py --quick     # 320 x 240 only, 1 run of 6 s
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, fmt, log, machine_info, percentile, set_log_name  # noqa: E402

SIZES = {"320x240": (240, 320), "900x700": (700, 900)}


def one_run(size: tuple, seconds: float, switch_ms: float, control_hz: float, rate_hz: float) -> dict:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    from mlr.teach.launch import TeachProcess, open_chromium

    with tempfile.TemporaryDirectory() as tmp, \
            TeachProcess(Path(tmp) / "memory", "--size", f"{size[0]}x{size[1]}", "--control-hz", str(control_hz),
                         "--rate", str(rate_hz), idle_exit=10) as server:
        browser = open_chromium()
        try:
            browser.get(server.url)
            deadline = time.monotonic() + 30
            while not browser.execute_script("return window.mlr.state && window.mlr.state.driver"):
                if time.monotonic() > deadline:
                    raise RuntimeError("the page did not connect")
                time.sleep(0.05)
            browser.find_element(By.ID, "camera").click()
            browser.find_element(By.ID, "record").click()
            while not browser.execute_script("return window.mlr.state.recording.active"):
                time.sleep(0.05)
            time.sleep(1.0)  # settle
            browser.execute_script("window.mlr.latencies.length = 0")
            frames0, step0 = browser.execute_script("return [window.mlr.frames, window.mlr.state.step]")
            t0 = time.monotonic()
            key, other = Keys.ARROW_LEFT, Keys.ARROW_RIGHT
            ActionChains(browser).key_down(key).perform()
            while time.monotonic() - t0 < seconds:
                time.sleep(switch_ms / 1000)
                ActionChains(browser).key_up(key).key_down(other).perform()
                key, other = other, key
            ActionChains(browser).key_up(key).perform()
            elapsed = time.monotonic() - t0
            frames1, step1, latencies, recording = browser.execute_script(
                "return [window.mlr.frames, window.mlr.state.step, window.mlr.latencies, window.mlr.state.recording]")
        finally:
            browser.quit()
    return {"size": list(size), "seconds": elapsed, "frames_per_s": (frames1 - frames0) / elapsed,
            "steps_per_s": (step1 - step0) / elapsed, "latencies_ms": latencies, "recorded": recording["samples"],
            "recording_error": recording["error"]}


def main() -> int:
    parser = bench_parser(__doc__, "teach.json", "320 x 240 only, one run of 6 s", repeats_default=3)
    parser.add_argument("--seconds", type=float, default=20.0, help="driving time per run (20 s)")
    parser.add_argument("--switch-ms", type=float, default=300.0, help="how often the held key changes (300 ms)")
    parser.add_argument("--control-hz", type=float, default=10.0, help="the station's control rate (10 Hz)")
    parser.add_argument("--sizes", default="320x240,900x700", help="camera sizes WIDTHxHEIGHT (320x240,900x700)")
    args = parser.parse_args()
    set_log_name("teach_bench")
    sizes = ["320x240"] if args.quick else [s.strip() for s in args.sizes.split(",")]
    repeats, seconds = (1, 6.0) if args.quick else (args.repeats, args.seconds)
    rows = []
    for name in sizes:
        if name not in SIZES:
            width, height = (int(v) for v in name.split("x"))
            SIZES[name] = (height, width)
        runs = []
        for r in range(repeats):
            log(f"{name}: run {r + 1} of {repeats} ({seconds:g} s)")
            runs.append(one_run(SIZES[name], seconds, args.switch_ms, args.control_hz, args.control_hz))
        latencies = [v for run in runs for v in run["latencies_ms"]]
        rows.append({"size": name, "runs": runs,
                     "frames_per_s": statistics.median(run["frames_per_s"] for run in runs),
                     "steps_per_s": statistics.median(run["steps_per_s"] for run in runs),
                     "latency_p50_ms": percentile(latencies, 50) if latencies else None,
                     "latency_p99_ms": percentile(latencies, 99) if latencies else None,
                     "latency_samples": len(latencies),
                     "recorded": sum(run["recorded"] for run in runs),
                     "errors": [run["recording_error"] for run in runs if run["recording_error"]]})
    period_ms = 1000.0 / args.control_hz
    print(f"mlr teach through headless chromium, recording every step, control {args.control_hz:g} Hz "
          f"(target {args.control_hz:g} frames/s; a command waits {period_ms / 2:.0f} ms on average, "
          f"{period_ms:.0f} ms at most, for the next step); medians of {repeats} run(s) of {seconds:g} s\n")
    print("| camera | frames/s | steps/s | key-to-step p50 ms | p99 ms | latency samples | recorded |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(f"| {row['size']} | {fmt(row['frames_per_s'], '.1f')} | {fmt(row['steps_per_s'], '.1f')} | "
              f"{fmt(row['latency_p50_ms'], '.0f')} | {fmt(row['latency_p99_ms'], '.0f')} | "
              f"{row['latency_samples']} | {row['recorded']} |")
    report = {"machine": machine_info(None), "control_hz": args.control_hz, "rows": rows}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=1))
    failed = [row for row in rows if row["errors"] or not row["latency_samples"]]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

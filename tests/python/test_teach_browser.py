"""The teaching page in a real browser (Debian's chromium through chromium-driver):
drive with key presses and record, learn from the page, let the model drive and see what
it recognised, take over and find the corrections in the memory, scrub a recording."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mlr
from mlr.corrections import is_correction

from _teach import TeachServer, chromium, screenshot_dir



def wait_for(condition, timeout=30.0, what="the condition"):
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = condition()
        if last:
            return last
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    root = tmp_path_factory.mktemp("teach")
    server = TeachServer(root / "memory", "--task", "route", "--size", "120x160", "--seed", "0")
    browser = chromium()
    browser.get(server.url)
    shots = screenshot_dir(root / "screenshots")
    try:
        yield server, browser, shots
    finally:
        browser.quit()
        err = server.stop()
        assert "Traceback" not in err, err


def state(browser):
    return browser.execute_script("return window.mlr.state")


def keys(browser, *, down=(), up=()):
    from selenium.webdriver.common.action_chains import ActionChains

    chain = ActionChains(browser)
    for k in down:
        chain.key_down(k)
    for k in up:
        chain.key_up(k)
    chain.perform()


def screenshot(browser, path):
    browser.execute_script("window.scrollTo(0, 0)")  # clicks scroll their element into view
    time.sleep(0.3)
    browser.save_screenshot(str(path))


def tab(browser, name):
    from selenium.webdriver.common.by import By

    browser.find_element(By.ID, f"tab-{name}").click()


def memory_check(root) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mlr", "memory", "check", str(root)], capture_output=True, text=True)


def test_drive_with_keys_and_record(station):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    server, browser, shots = station
    wait_for(lambda: state(browser) and state(browser)["driver"], what="the page to drive")
    start = state(browser)["pose"]
    browser.find_element(By.ID, "camera").click()  # focus the page for the keys
    keys(browser, down=[Keys.ARROW_UP])  # moving before recording: a memory that starts standing still stays so
    wait_for(lambda: state(browser)["command"][0] > 0.5, what="the up arrow's command")
    browser.find_element(By.ID, "record").click()
    wait_for(lambda: state(browser)["recording"]["active"], what="recording to start")
    wait_for(lambda: state(browser)["recording"]["samples"] >= 20, what="20 samples")
    keys(browser, up=[Keys.ARROW_UP])
    browser.find_element(By.ID, "record").click()
    wait_for(lambda: not state(browser)["recording"]["active"], what="recording to stop")
    s = state(browser)
    acknowledged = s["recording"]["samples"]
    assert acknowledged >= 20
    assert s["pose"][1] > start[1] + 0.5, "the up arrow drove the forklift forward (north)"
    screenshot(browser, shots / "teach_drive.png")

    check = memory_check(server.memory)
    assert check.returncode == 0, check.stdout + check.stderr
    recordings = mlr.Memory.open(server.memory).recordings
    assert len(recordings) == 1 and len(recordings[0]) == acknowledged
    actions = recordings[0].numeric("action")
    assert actions[:, 0].max() > 0.5, "the recorded commands are the key presses'"
    latencies = browser.execute_script("return window.mlr.latencies")
    assert latencies, "the page measured the key press to step latency"


def test_learn_from_the_page(station):
    from selenium.webdriver.common.by import By

    server, browser, shots = station
    tab(browser, "learn")
    browser.find_element(By.ID, "learn").click()
    learned = wait_for(lambda: browser.execute_script("return window.mlr.learned"), timeout=120, what="learning")
    assert 1 <= learned["n_components"] <= 20
    assert 0 < learned["retained_variance"] <= 1.0 + 1e-6
    assert len(learned["eigenvalues"]) == learned["n_components"]
    wait_for(lambda: browser.execute_script(
        "const m = document.getElementById('mean'); return m.complete && m.naturalWidth > 0"), what="the mean image")
    n_eigen = browser.execute_script("return document.querySelectorAll('#eigenimages img').length")
    assert n_eigen == min(8, learned["n_components"])
    assert "components keep" in browser.find_element(By.ID, "learned-summary").text
    assert Path(str(server.memory) + ".mlr").is_file()
    screenshot(browser, shots / "teach_learn.png")


def test_recognition_drives_and_shows_its_match(station):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    server, browser, shots = station
    browser.find_element(By.ID, "reset").click()  # back to seed 0, where the memory was recorded
    wait_for(lambda: state(browser)["step"] < 3, what="the reset")
    tab(browser, "auto")
    browser.find_element(By.ID, "auto").click()
    wait_for(lambda: state(browser)["mode"] == "auto" and state(browser).get("recognition"), what="recognition")
    # the memory begins a few steps after the start (recording began once the forklift
    # moved), so the gate may fire here: a short take-over brings it where it was taught
    browser.find_element(By.ID, "camera").click()
    keys(browser, down=[Keys.ARROW_UP])
    wait_for(lambda: state(browser)["took_over"] and state(browser)["corrections"] >= 3, what="the take-over")
    keys(browser, up=[Keys.ARROW_UP])
    wait_for(lambda: not state(browser)["took_over"], what="letting go")
    scores, matches = set(), set()

    def changed():
        r = state(browser).get("recognition")
        if r:
            scores.add(tuple(round(m["score"], 6) for m in r["metrics"].values()))
            if r["match"]:
                matches.add((r["match"]["recording"], r["match"]["index"]))
        return len(scores) >= 3

    wait_for(changed, timeout=30, what="the scores to change")
    wait_for(lambda: browser.execute_script(
        "const m = document.getElementById('match'); return m.complete && m.naturalWidth > 0"), what="a matched frame")
    names = browser.execute_script(
        "return Array.from(document.querySelectorAll('#metrics tbody tr')).map(r => r.children[0].textContent)")
    assert names == ["msd", "smsd", "mncs", "smcs"]
    assert browser.find_element(By.ID, "novelty").text != "-"
    assert matches, "the page named the matched memory"
    screenshot(browser, shots / "teach_recognition.png")


def test_take_over_records_corrections(station):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    server, browser, shots = station
    if state(browser)["mode"] != "auto":  # the model may have ended its episode
        browser.find_element(By.ID, "reset").click()
        wait_for(lambda: state(browser)["step"] < 3, what="the reset")
        browser.find_element(By.ID, "auto").click()
        wait_for(lambda: state(browser)["mode"] == "auto", what="the model driving")
    before = state(browser)["corrections"]
    browser.find_element(By.ID, "camera").click()
    keys(browser, down=[Keys.ARROW_LEFT])
    wait_for(lambda: state(browser)["took_over"], what="the take-over")
    wait_for(lambda: state(browser)["corrections"] >= before + 10, what="10 taken-over steps")
    keys(browser, up=[Keys.ARROW_LEFT])
    wait_for(lambda: not state(browser)["took_over"], what="letting go")
    taken = state(browser)["corrections"] - before
    assert taken >= 10
    browser.find_element(By.ID, "stop").click()
    wait_for(lambda: state(browser)["mode"] == "drive", what="the stop button")

    memory = mlr.Memory.open(server.memory)
    corrections = [r for r in memory.recordings if is_correction(r.info["source"])]
    assert sum(len(r) for r in corrections) == state(browser)["corrections"]  # this take-over's and earlier ones
    for r in corrections:
        source = json.loads(r.info["source"])
        assert source["mode"] == "takeover" and source["model"].endswith(".mlr")
    last = max(corrections, key=lambda r: r.label)  # this take-over: one recording, named by its time
    assert len(last) == taken
    assert last.numeric("action")[:, 1].min() > 0.3, "the corrections hold the person's turn to the left"
    check = memory_check(server.memory)
    assert check.returncode == 0, check.stdout + check.stderr


def test_recording_browser(station):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    server, browser, shots = station
    tab(browser, "browse")
    wait_for(lambda: browser.execute_script("return window.mlr.recordings && window.mlr.recordings.length >= 2"),
             what="the recordings list")
    from selenium.webdriver.support.ui import Select

    # the demonstration (the longest recording; the corrections are short)
    first = browser.execute_script(
        "return window.mlr.recordings.reduce((a, b) => (b.samples > a.samples ? b : a)).recording")
    Select(browser.find_element(By.ID, "recordings")).select_by_value(first)
    wait_for(lambda: (browser.execute_script("return window.mlr.sample") or {}).get("recording") == first,
             what="the demonstration's sample")
    scrub = browser.find_element(By.ID, "scrub")
    scrub.click()
    start = wait_for(lambda: (s := browser.execute_script("return window.mlr.sample")) and s["recording"] == first
                     and s["index"] == int(scrub.get_attribute("value")) and s, what="the clicked sample")
    pose = state(browser)["pose"]
    for _ in range(5):
        scrub.send_keys(Keys.ARROW_RIGHT)
    sample = wait_for(lambda: (s := browser.execute_script("return window.mlr.sample")) and
                      s["index"] == start["index"] + 5 and s, what="five steps of the scrubber")
    assert state(browser)["pose"] == pose, "arrow keys on the scrubber scrub; they do not drive"
    stored = mlr.Recording.open(Path(server.memory) / first)
    assert sample["values"]["pose"] == pytest.approx(stored.numeric("pose")[sample["index"]].tolist(), abs=1e-6)
    assert sample["values"]["action"] == pytest.approx(stored.numeric("action")[sample["index"]].tolist(), abs=1e-6)
    wait_for(lambda: browser.execute_script(
        "const m = document.getElementById('browse-image'); return m.complete && m.naturalWidth == 160"),
        what="the sample's image")


def test_task_and_camera_size_from_the_page(station):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    server, browser, shots = station
    Select(browser.find_element(By.ID, "task-select")).select_by_value("pallet")
    Select(browser.find_element(By.ID, "size-select")).select_by_value("240x320")
    browser.find_element(By.ID, "reset").click()
    wait_for(lambda: state(browser)["task"] == "pallet" and state(browser)["size"] == [240, 320],
             what="the pallet task at 320 x 240")
    wait_for(lambda: browser.execute_script(
        "const m = document.getElementById('camera'); return m.complete && m.naturalWidth == 320"),
        what="a 320 x 240 camera frame")
    # the route model learned at 160 x 120 does not fit the new camera: put aside, said so
    assert state(browser)["model"] is None
    assert "does not fit" in state(browser)["error"]

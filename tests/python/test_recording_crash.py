"""Acceptance: a recorder killed with SIGKILL at random moments (while creating, between
and inside appends, under every durability policy) loses no acknowledged sample.

A child process records seeded samples and prints each index right after append()
returns. After the kill the parent reopens the recording and checks that every
acknowledged sample is there bit for bit, that the one in flight is whole or absent,
and that check() reports exactly what repair() removes. bench/recording_crash_bench.py
runs the same harness with many more kills.
"""

from __future__ import annotations

import collections
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import mlr

# what the recorder records; executed in the child and here, so both agree on every value
SAMPLES = '''
import numpy as np
import mlr

H, W = 24, 32


def crash_schema():
    return mlr.Schema([
        mlr.Channel.image("camera", H, W, 3),
        mlr.Channel.numeric("ir", [8], "float32", "m"),
        mlr.Channel.numeric("pose", [3], "float64", "m, m, rad"),
        mlr.Channel.numeric("command", [3], "float32", "m/s, rad/s, m"),
        mlr.Channel.numeric("step", [], "int64"),
    ])


def crash_sample(index):
    rng = np.random.default_rng(index)
    return {"camera": rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
            "ir": rng.uniform(0.05, 4.0, 8).astype(np.float32), "pose": rng.normal(0, 10, 3),
            "command": rng.normal(0, 1, 3).astype(np.float32), "step": np.int64(index)}


def crash_time_stamp(index):
    return 1.0e9 + 0.05 * index
'''

# the recorder: says "ready" just before create(), "created" after it, then each
# acknowledged index, with one write() each so that a line is never half there
RECORDER = SAMPLES + '''
import os
import sys

root, label, durability, count = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
samples = [crash_sample(i) for i in range(count)]
os.write(1, b"ready\\n")
rec = mlr.Recording.create(root, crash_schema(), label=label, source="crash test",
                           durability=int(durability) if durability.isdigit() else durability)
os.write(1, b"created\\n")
for i, sample in enumerate(samples):
    index = rec.append(time_stamp=crash_time_stamp(i), **sample)
    os.write(1, b"%d\\n" % index)
rec.close()
os.write(1, b"closed\\n")
'''

_namespace: dict = {}
exec(SAMPLES, _namespace)  # noqa: S102 (our own text, the recorder's too)
crash_schema = _namespace["crash_schema"]
crash_sample = _namespace["crash_sample"]
crash_time_stamp = _namespace["crash_time_stamp"]

LABEL = "rec"
DURABILITIES = ["every", "close", "4", "every:16"]
SAMPLES_PER_CHILD = 60


@dataclass
class Trial:
    number: int
    durability: str
    moment: str  # "startup" (a time after the start), "create", "append" (after an index), "closed"
    after: int = 0  # for "append": the acknowledged index to wait for
    delay_s: float = 0.0  # after the trigger, before the kill


@dataclass
class Outcome:
    acknowledged: list[int] = field(default_factory=list)
    ready: bool = False
    created: bool = False
    closed: bool = False
    returncode: int | None = None
    stderr: str = ""


# the moment of each kill, for each durability in turn: a quarter while creating, an
# eighth at a random time after the start, a sixteenth after closing, the rest inside
# the appends
MOMENTS = ["append", "create", "append", "startup", "append", "create", "append", "closed",
           "append", "create", "append", "startup", "append", "create", "append", "append"]


def make_schedule(kills: int, seed: int) -> list[Trial]:
    """kills trials, every durability with every moment, delays drawn from seed."""
    rng = random.Random(seed)
    trials = []
    for n in range(kills):
        durability = DURABILITIES[n % len(DURABILITIES)]
        moment = MOMENTS[(n // len(DURABILITIES)) % len(MOMENTS)]
        if moment == "startup":
            trials.append(Trial(n, durability, moment, delay_s=rng.uniform(0.0, 0.6)))
        elif moment == "create":
            trials.append(Trial(n, durability, moment, delay_s=rng.uniform(0.0, 0.004)))
        elif moment == "closed":
            trials.append(Trial(n, durability, moment))
        else:
            trials.append(Trial(n, durability, moment, after=rng.randrange(0, 40), delay_s=rng.uniform(0.0, 0.002)))
    return trials


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def run_trial(root: Path, trial: Trial) -> Outcome:
    """Starts a recorder in root, kills it at the trial's moment, returns what it said."""
    child = subprocess.Popen([sys.executable, "-c", RECORDER, str(root), LABEL, trial.durability,
                              str(SAMPLES_PER_CHILD)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    said: list[bytes] = []
    try:
        if trial.moment == "startup":
            time.sleep(trial.delay_s)
        else:
            trigger = {"create": b"ready", "closed": b"closed"}.get(trial.moment, str(trial.after).encode())
            for line in child.stdout:
                said.append(line)
                if line.rstrip(b"\n") == trigger:
                    break
            _spin(trial.delay_s)
        child.send_signal(signal.SIGKILL)
        # read, not communicate(): lines the loop above buffered must not be lost
        rest = child.stdout.read()
        err = child.stderr.read()
        child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    outcome = Outcome(returncode=child.returncode, stderr=err.decode(errors="replace"))
    text = b"".join(said) + rest
    for line in text.split(b"\n")[:-1]:  # only whole lines
        if line == b"ready":
            outcome.ready = True
        elif line == b"created":
            outcome.created = True
        elif line == b"closed":
            outcome.closed = True
        else:
            outcome.acknowledged.append(int(line))
    return outcome


def _key(issue):
    return (issue.kind, issue.sample, issue.offset, issue.bytes, issue.file)


def verify(root: Path, outcome: Outcome) -> dict:
    """Checks the recording a killed recorder left in root; raises AssertionError.
    Returns what it found: samples acknowledged and readable, the one in flight, the
    torn tail and orphan files that repair removed."""
    assert outcome.returncode in (0, -signal.SIGKILL), f"the recorder failed ({outcome.returncode}): {outcome.stderr}"
    acked = outcome.acknowledged
    assert acked == list(range(len(acked))), f"the recorder acknowledged {acked}"
    n = len(acked)
    path = root / LABEL
    found = {"acknowledged": n, "readable": 0, "in_flight": "none", "torn_tail": 0, "orphans": 0}
    if not outcome.created:
        # killed before create() returned: no folder, a folder that is no recording
        # yet (which Memory skips), or an empty recording
        if not path.exists():
            found["state"] = "no folder"
            return found
        try:
            mlr.Recording.open(path)
        except (mlr.FormatError, OSError) as e:
            memory = mlr.Memory.open(root)
            assert memory.recordings == [] and len(memory.skipped) == 1, (memory.skipped, e)
            found["state"] = "no recording yet"
            return found
    found["state"] = "recording"
    recording = mlr.Recording.open(path)  # never raises once create() returned
    indices = recording.indices
    m = len(indices)
    found["readable"] = m
    # every acknowledged sample, and the one in flight if its record made it
    assert indices.tolist() == list(range(m)), indices
    allowed = [n] if not outcome.created or outcome.closed else [n, n + 1]
    assert m in allowed, f"{m} samples readable, {n} acknowledged"
    if m > n:
        found["in_flight"] = "complete"
    elif outcome.created and not outcome.closed:
        found["in_flight"] = "absent"
    values = {c.name: recording.numeric(c.name) for c in recording.schema.channels if c.kind == "numeric"}
    stamps = recording.time_stamps
    for i in range(m):
        expected = crash_sample(i)
        for name, column in values.items():
            assert column[i].tobytes() == np.asarray(expected[name]).tobytes(), f"sample {i}'s {name} differs"
        assert np.array_equal(recording.image("camera", i), expected["camera"]), f"sample {i}'s image differs"
        assert stamps[i] == crash_time_stamp(i), f"sample {i}'s time stamp differs"
    # what opening found and what check() finds: only what a crash leaves
    journal = path / "journal.bin"
    journal_bytes = journal.stat().st_size
    for issue in recording.issues:
        assert issue.kind == "torn tail", issue
    checked = recording.check()
    for issue in checked:
        assert issue.kind in ("torn tail", "orphan file"), issue
        if issue.kind == "torn tail":
            # the record in flight, cut short
            assert issue.sample == m and m == n, issue
            assert issue.offset + issue.bytes == journal_bytes, issue
            journal_bytes = issue.offset
            found["torn_tail"] = 1
        else:
            # the image of the sample in flight, renamed or not yet
            in_flight = path / "images" / "camera" / f"{m:06d}.png"
            assert issue.file in (str(in_flight), f"{in_flight}.tmp"), issue
            assert m == n, issue
            found["orphans"] += 1
    assert sorted(map(_key, recording.issues)) == sorted(_key(i) for i in checked if i.kind == "torn tail")
    if outcome.closed:
        assert checked == [], checked
    before = journal.read_bytes()
    # repair removes exactly what check() reported, and then all is clean
    removed = recording.repair()
    assert sorted(map(_key, removed)) == sorted(map(_key, checked)), (removed, checked)
    after = mlr.Recording.open(path)
    assert after.issues == [] and after.check() == [], after.check()
    assert after.indices.tolist() == list(range(m))
    assert journal.read_bytes() == before[:journal_bytes]  # the tail cut off, nothing else touched
    assert len(mlr.Memory.open(root)) == m
    return found


def run_all(trials: list[Trial], workdir: Path, jobs: int = 2):
    """Runs and verifies every trial (jobs at a time); returns (trial, found or the
    failure's message) pairs in order."""

    def one(trial):
        root = workdir / f"trial-{trial.number:05d}"
        outcome = run_trial(root, trial)
        try:
            return trial, verify(root, outcome)
        except AssertionError as e:
            return trial, f"{e} (acknowledged {len(outcome.acknowledged)}, stderr: {outcome.stderr.strip()[-500:]})"

    with ThreadPoolExecutor(jobs) as pool:
        return list(pool.map(one, trials))


def summarize(results) -> str:
    """A few lines on what the kills hit."""
    lines = []
    by = collections.Counter((t.durability, t.moment) for t, _ in results)
    lines.append("trials: " + ", ".join(f"{d}/{m} {k}" for (d, m), k in sorted(by.items())))
    good = [f for _, f in results if isinstance(f, dict)]
    states = collections.Counter(f["state"] for f in good)
    lines.append("after the kill: " + ", ".join(f"{s} {k}" for s, k in sorted(states.items())))
    flights = collections.Counter(f["in_flight"] for f in good)
    lines.append("sample in flight: " + ", ".join(f"{s} {k}" for s, k in sorted(flights.items())))
    lines.append(f"acknowledged samples checked: {sum(f['acknowledged'] for f in good)}, "
                 f"torn tails repaired: {sum(f['torn_tail'] for f in good)}, "
                 f"orphan files repaired: {sum(f['orphans'] for f in good)}")
    failures = [(t, f) for t, f in results if not isinstance(f, dict)]
    lines.append(f"failures: {len(failures)}")
    for t, f in failures[:20]:
        lines.append(f"  trial {t.number} ({t.durability}, {t.moment}, after {t.after}, {t.delay_s * 1e3:.2f} ms): {f}")
    return "\n".join(lines)


def test_killed_recorders_lose_no_acknowledged_sample(tmp_path):
    trials = make_schedule(56, seed=2026)
    assert {t.moment for t in trials} == {"startup", "create", "append", "closed"}
    assert {t.durability for t in trials} == set(DURABILITIES)
    results = run_all(trials, tmp_path, jobs=2)
    failures = [f for _, f in results if not isinstance(f, dict)]
    assert not failures, summarize(results)
    # the recorders that finished kept everything
    for trial, found in results:
        if trial.moment == "closed":
            assert found["acknowledged"] == found["readable"] == SAMPLES_PER_CHILD


def test_the_harness_sees_a_lost_sample(tmp_path):
    # the checker must be able to fail: a recording missing its last acknowledged
    # sample, or with one value changed, is caught
    root = tmp_path / "r"
    with mlr.Recording.create(root, crash_schema(), label=LABEL) as rec:
        for i in range(5):
            rec.append(time_stamp=crash_time_stamp(i), **crash_sample(i))
    outcome = Outcome(acknowledged=list(range(6)), ready=True, created=True, returncode=-signal.SIGKILL)
    try:
        verify(root, outcome)
    except AssertionError as e:
        assert "5 samples readable, 6 acknowledged" in str(e)
    else:
        raise AssertionError("a lost sample went unnoticed")
    outcome.acknowledged = list(range(5))
    assert verify(root, outcome)["readable"] == 5
    changed = tmp_path / "changed"
    with mlr.Recording.create(changed, crash_schema(), label=LABEL) as rec:
        for i in range(3):
            sample = crash_sample(i)
            if i == 2:
                sample["ir"] = sample["ir"] + np.float32(1e-3)
            rec.append(time_stamp=crash_time_stamp(i), **sample)
    outcome.acknowledged = list(range(3))
    try:
        verify(changed, outcome)
    except AssertionError as e:
        assert "sample 2's ir differs" in str(e)
    else:
        raise AssertionError("a changed value went unnoticed")

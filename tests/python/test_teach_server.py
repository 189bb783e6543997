"""`mlr teach` against bad input: malformed and hostile WebSocket messages, a second
page, a driver that vanishes mid-recording, a page from another site, a model that does
not fit the environment, and a non-loopback address without consent."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import mlr
from websockets.sync.client import connect

from _teach import TeachServer


def receive_state(ws, timeout=10.0):
    """The next state message (skipping frames and other messages)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        message = ws.recv(timeout=timeout)
        if isinstance(message, str):
            m = json.loads(message)
            if m["type"] == "state":
                return m
    raise AssertionError("no state message")


def receive(ws, kind, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        message = ws.recv(timeout=timeout)
        if isinstance(message, str):
            m = json.loads(message)
            if m["type"] == kind:
                return m
    raise AssertionError(f"no {kind} message")


@pytest.fixture
def server(tmp_path):
    s = TeachServer(tmp_path / "memory", "--size", "60x80")
    yield s
    err = s.stop()
    assert "Traceback" not in err, err


HOSTILE = [
    b"\x00\x01binary",
    "not json{",
    "[1, 2, 3]",
    "null",
    json.dumps({"no": "type"}),
    json.dumps({"type": "launch-missiles"}),
    json.dumps({"type": "command", "linear": "fast", "angular": 0}),
    json.dumps({"type": "command", "linear": 1e309, "angular": 0}),
    '{"type": "command", "linear": NaN, "angular": 0}',
    json.dumps({"type": "command", "linear": 5, "angular": 0}),
    json.dumps({"type": "command", "linear": True, "angular": 0}),
    json.dumps({"type": "reset", "seed": -1}),
    json.dumps({"type": "reset", "seed": 2**80}),
    json.dumps({"type": "record", "on": "yes"}),
    json.dumps({"type": "record", "on": True, "rate_hz": 0}),
    json.dumps({"type": "mode", "mode": "warp"}),
    json.dumps({"type": "browse", "recording": "../../etc", "index": 0}),
    json.dumps({"type": "browse", "recording": "missing-recording", "index": 0}),
    json.dumps({"type": "browse", "recording": "x", "index": -5}),
    json.dumps({"type": "learn", "inputs": "x" * 5000}),
    json.dumps({"type": "learn", "inputs": 7}),
    json.dumps({"type": "command", "linear": 0, "angular": 0, "pad": "x" * 20000}),
    json.dumps({"type": "mode", "mode": "auto"}),  # no model yet
    json.dumps({"type": "reset", "task": "moon"}),
    json.dumps({"type": "reset", "height": 100}),
    json.dumps({"type": "reset", "height": 4, "width": 4}),
    "[" * 5000 + "]" * 5000,  # nested past the parser's recursion limit
    '{"type": ' * 3000 + '"stop"' + "}" * 3000,
]


def test_hostile_messages_get_errors_and_break_nothing(server):
    with connect(server.ws_url) as ws:
        ws.send(json.dumps({"type": "claim"}))
        assert receive(ws, "role")["driver"] is True
        for message in HOSTILE:
            ws.send(message)
            error = receive(ws, "error")["error"]
            assert error and "Traceback" not in error, (message, error)
        # the station still steps, answers and drives
        ws.send(json.dumps({"type": "ping", "t": 1.5}))
        assert receive(ws, "pong")["t"] == 1.5
        ws.send(json.dumps({"type": "command", "linear": 0.5, "angular": 0.0, "seq": 1}))
        first = receive_state(ws)["step"]
        assert receive_state(ws)["step"] > first


def test_a_message_too_big_for_the_socket_closes_only_that_page(server):
    with connect(server.ws_url, max_size=None) as ws:
        ws.send("x" * 200_000)
        with pytest.raises(Exception):
            for _ in range(100):
                ws.recv(timeout=5)
    with connect(server.ws_url) as ws:  # the server lives on
        ws.send(json.dumps({"type": "claim"}))
        assert receive(ws, "role")["driver"] is True


def test_two_pages_one_drives_the_other_watches(server):
    with connect(server.ws_url) as driver, connect(server.ws_url) as watcher:
        driver.send(json.dumps({"type": "claim"}))
        assert receive(driver, "role")["driver"] is True
        watcher.send(json.dumps({"type": "claim"}))
        role = receive(watcher, "role")
        assert role["driver"] is False and "watches" in role["error"]
        watcher.send(json.dumps({"type": "command", "linear": 1, "angular": 0, "seq": 1}))
        assert "watches" in receive(watcher, "error")["error"]
        watcher.send(json.dumps({"type": "record", "on": True}))
        assert "watches" in receive(watcher, "error")["error"]
        s = receive_state(watcher)
        assert s["driver"] is False and s["watchers"] == 1
        assert receive_state(driver)["driver"] is True
        # the watcher's stop button works: a stop always does
        driver.send(json.dumps({"type": "command", "linear": 1, "angular": 0, "seq": 2}))
        deadline = time.monotonic() + 10
        while receive_state(driver)["command"][0] < 0.5:
            assert time.monotonic() < deadline
        watcher.send(json.dumps({"type": "stop"}))
        deadline = time.monotonic() + 10
        while True:
            s = receive_state(driver)
            if s["message"] == "stopped":
                break
            assert time.monotonic() < deadline


def test_driver_vanishing_mid_recording_keeps_every_acknowledged_sample(server):
    ws = connect(server.ws_url).__enter__()
    ws.send(json.dumps({"type": "claim"}))
    receive(ws, "role")
    ws.send(json.dumps({"type": "command", "linear": 0.5, "angular": 0.1, "seq": 1}))
    ws.send(json.dumps({"type": "record", "on": True, "rate_hz": 10}))
    acknowledged = 0
    while acknowledged < 15:
        s = receive_state(ws)
        acknowledged = s["recording"]["samples"]
        ws.send(json.dumps({"type": "command", "linear": 0.5, "angular": 0.1, "seq": 1}))
    path = s["recording"]["path"]
    ws.socket.shutdown(socket.SHUT_RDWR)  # the network goes, without a close handshake
    ws.socket.close()
    time.sleep(1.5)
    check = subprocess.run([sys.executable, "-m", "mlr", "memory", "check", str(server.memory)],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    recording = mlr.Recording.open(path)
    kept = len(recording)
    assert kept >= acknowledged
    assert not recording.issues
    time.sleep(0.5)
    assert len(mlr.Recording.open(path)) == kept, "the recording closed when its driver left"
    with connect(server.ws_url) as again:  # a new page may drive
        again.send(json.dumps({"type": "claim"}))
        assert receive(again, "role")["driver"] is True
        assert receive_state(again)["recording"]["active"] is False


def test_another_task_and_size_from_the_page(server):
    with connect(server.ws_url) as ws:
        ws.send(json.dumps({"type": "claim"}))
        receive(ws, "role")
        ws.send(json.dumps({"type": "reset", "seed": 5, "task": "pallet", "height": 90, "width": 120}))  # empty memory
        deadline = time.monotonic() + 20
        while True:
            s = receive_state(ws)
            if s["task"] == "pallet" and s["size"] == [90, 120]:
                break
            assert time.monotonic() < deadline, s
        assert s["seed"] == 5
        ws.send(json.dumps({"type": "record", "on": True}))
        while receive_state(ws)["recording"]["samples"] < 3:
            pass
        path = receive_state(ws)["recording"]["path"]
        ws.send(json.dumps({"type": "record", "on": False}))
        receive_state(ws)
    recording = mlr.Recording.open(path)
    assert recording.image("camera", 0).shape == (90, 120, 3)
    assert json.loads(recording.info["source"])["env_kwargs"]["task"] == "pallet"


def test_a_foreign_host_name_is_refused(server):
    # DNS rebinding: a page of another site whose name now points at 127.0.0.1
    port = server.url.rsplit(":", 1)[1].rstrip("/")
    with pytest.raises(Exception):
        with connect(server.ws_url, origin=f"http://attacker.example:{port}",
                     additional_headers={"Host": f"attacker.example:{port}"}) as ws:
            ws.recv(timeout=5)
    import urllib.error
    import urllib.request

    request = urllib.request.Request(server.url, headers={"Host": f"attacker.example:{port}"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=10)
    assert refused.value.code == 421
    assert b"mlr teach" in urllib.request.urlopen(server.url, timeout=10).read()


def test_a_held_key_does_not_undo_a_stop(server):
    with connect(server.ws_url) as driver, connect(server.ws_url) as watcher:
        driver.send(json.dumps({"type": "claim"}))
        receive(driver, "role")
        driver.send(json.dumps({"type": "command", "linear": 1, "angular": 0, "seq": 1}))
        while receive_state(driver)["command"][0] < 0.5:
            pass
        watcher.send(json.dumps({"type": "stop"}))
        for seq in range(2, 12):  # the driver's page keeps sending its held key
            driver.send(json.dumps({"type": "command", "linear": 1, "angular": 0, "seq": seq}))
            s = receive_state(driver)
        assert s["command"][0] == 0.0, "stopped, whatever the held key says"
        driver.send(json.dumps({"type": "command", "linear": 0, "angular": 0, "seq": 20}))  # let go
        driver.send(json.dumps({"type": "command", "linear": 1, "angular": 0, "seq": 21}))  # press again
        deadline = time.monotonic() + 10
        while receive_state(driver)["command"][0] < 0.5:
            assert time.monotonic() < deadline, "a fresh press drives again"


def test_a_memory_keeps_one_camera_size(server):
    with connect(server.ws_url) as ws:
        ws.send(json.dumps({"type": "claim"}))
        receive(ws, "role")
        ws.send(json.dumps({"type": "record", "on": True}))
        while receive_state(ws)["recording"]["samples"] < 2:
            pass
        ws.send(json.dumps({"type": "record", "on": False}))
        ws.send(json.dumps({"type": "reset", "height": 90, "width": 120}))
        while receive_state(ws)["size"] != [90, 120]:
            pass
        ws.send(json.dumps({"type": "record", "on": True}))
        error = receive(ws, "error")["error"]
        assert "another layout" in error and "120 x 90" in error
    assert len(mlr.Memory.open(server.memory).recordings) == 1


def test_a_page_from_another_site_is_refused(server):
    with pytest.raises(Exception):
        with connect(server.ws_url, origin="http://attacker.example") as ws:
            ws.recv(timeout=5)
    host = server.url.split("//")[1].rstrip("/")
    with connect(server.ws_url, origin=f"http://{host}") as ws:
        ws.send(json.dumps({"type": "claim"}))
        assert receive(ws, "role")["driver"] is True


def test_a_model_that_does_not_fit_the_environment(tmp_path):
    from mlr.collect import collect

    import gymnasium

    import mlr.envs  # noqa: F401

    env = gymnasium.make("mlr/Forklift-v0", width=80, height=60)
    collect(env, mlr.envs.ForkliftExpert(), 1, tmp_path / "small", max_steps=30, keep="all", progress=False)
    mlr.Model.learn(tmp_path / "small", resize=(30, 40)).save(tmp_path / "small.mlr")
    result = subprocess.run([sys.executable, "-m", "mlr", "teach", str(tmp_path / "memory"), "--model",
                             str(tmp_path / "small.mlr"), "--size", "120x160", "--port", "0", "--idle-exit", "1"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "does not fit" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert "160 x 120" in result.stderr


def test_listening_beyond_loopback_needs_consent(tmp_path):
    result = subprocess.run([sys.executable, "-m", "mlr", "teach", str(tmp_path / "m"), "--host", "0.0.0.0"],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "--allow-remote" in result.stderr
    assert not (tmp_path / "m").exists(), "nothing was started or written"


def test_a_watching_model_shows_its_watch_while_it_drives(tmp_path):
    from mlr.collect import collect

    import gymnasium

    import mlr.envs  # noqa: F401

    env = gymnasium.make("mlr/Forklift-v0", width=80, height=60)
    collect(env, mlr.envs.ForkliftExpert(), 2, tmp_path / "memory", max_steps=60, keep="all", progress=False)
    mlr.Model.learn(tmp_path / "memory", resize=(15, 20), n_components=6, watch="ir",
                    watch_clearance=1.5).save(tmp_path / "w.mlr")
    s = TeachServer(tmp_path / "memory", "--size", "60x80", "--model", str(tmp_path / "w.mlr"))
    try:
        with connect(s.ws_url, origin=s.url.rstrip("/")) as ws:
            first = receive_state(ws)
            assert first["model"]["watch"] == {"channels": ["ir"], "threshold": 10.0, "steps": 2, "clearance": 1.5}
            ws.send(json.dumps({"type": "claim"}))
            assert receive(ws, "role")["driver"] is True
            ws.send(json.dumps({"type": "mode", "mode": "auto"}))
            watched = None
            for _ in range(40):
                state = receive_state(ws)
                recognition = state.get("recognition")
                if recognition and recognition.get("watch"):
                    watched = recognition["watch"]
                    break
            assert watched is not None, "no watch in the recognition state"
            assert watched["value"].startswith("ir[") and watched["threshold"] == 10.0
            assert watched["discrepancy"] >= 0 and watched["clearance"] == 1.5
            assert 0.05 <= watched["reading"] <= 5.0  # a ranger's metres
    finally:
        err = s.stop()
    assert "Traceback" not in err, err

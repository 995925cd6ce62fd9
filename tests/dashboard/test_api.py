"""The HTTP/WebSocket API on a real simulated flight: start -> pause -> resume -> abort."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from dashboard_helpers import WS, guard_for_tests, operator_client, receive_update, short_config
from fastapi.testclient import TestClient

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


def _poll(client: TestClient, pred, timeout_s: float = 90.0) -> dict:
    end = time.monotonic() + timeout_s
    while True:
        state = client.get("/api/state").json()
        if pred(state):
            return state
        if time.monotonic() > end:
            raise AssertionError(f"state not reached in {timeout_s} s: {state['state']}")
        time.sleep(0.1)


def test_state_machine_on_the_simulator(tmp_path):
    session = FlightSession(short_config(tmp_path / "run", shots=12))
    guard = guard_for_tests()
    app = create_app(session, guard=guard)
    with operator_client(app, guard) as client:
        page = client.get("/")
        assert page.status_code == 200 and 'id="video"' in page.text
        assert client.get("/static/app.js").status_code == 200
        assert client.get("/api/state").json()["state"] == "idle"
        for action in ("pause", "resume", "abort"):
            r = client.post(f"/api/{action}")
            assert r.status_code == 409 and "idle" in r.json()["error"]

        assert client.post("/api/start").json()["state"] == "flying"
        assert client.post("/api/start").status_code == 409
        assert client.post("/api/resume").status_code == 409

        # the live feed: the scene first, then analysed frames with overlay data, commands
        with client.websocket_connect(WS, subprotocols=["orbitscan"]) as ws:
            msg = receive_update(ws)
            assert msg["reset"] and len(msg["scene"]["markers_xy"]) == 8
            frame, commands = None, []
            for _ in range(2000):
                msg = receive_update(ws)
                commands += msg.get("commands", [])
                frame = msg.get("frame", frame)
                if frame is not None and commands:
                    break
        assert frame is not None and commands
        jpeg = np.frombuffer(frame["jpeg"], np.uint8)
        image = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
        assert image.shape == (120, 160, 3) == (frame["height"], frame["width"], 3)
        assert frame["cx"] == pytest.approx(79.5)
        assert len(frame["markers_uv"]) >= 2 and frame["segment"] is not None
        (ua, va), (ub, vb) = frame["segment"]
        assert ua < frame["cx"] <= ub  # the near pair straddles the mid-line
        # y_T is read on the smooth imaged trajectory (the mission's tangent model), which on the
        # near side of the ring bulges towards the camera: at or below the chord's crossing of v,
        # by less than the arc's sagitta
        chord_y = va + (frame["cx"] - ua) / (ub - ua) * (vb - va)
        assert chord_y - 0.5 <= frame["y_t"] <= chord_y + 0.08 * frame["height"]

        running = _poll(client, lambda s: s["counts"]["frames"] >= 3)
        assert running["telemetry"]["in_air"] and running["telemetry"]["height_m"] > 1.0

        assert client.post("/api/pause").json()["state"] in ("pausing", "paused")
        paused = _poll(client, lambda s: s["state"] == "paused")
        time.sleep(0.5)
        still = client.get("/api/state").json()
        assert (
            still["state"] == "paused" and still["counts"]["frames"] == paused["counts"]["frames"]
        )
        assert still["telemetry"]["t_s"] == paused["telemetry"]["t_s"]  # unpaced sim: frozen

        assert client.post("/api/resume").json()["state"] == "flying"
        _poll(client, lambda s: s["counts"]["frames"] > paused["counts"]["frames"])

        assert client.post("/api/abort").json()["state"] == "aborting"
        landed = _poll(client, lambda s: s["state"] not in ("flying", "aborting"))
        assert landed["state"] == "landed" and landed["outcome"] == "aborted"
        assert landed["summary"]["land_reason"] == "operator abort"
        assert landed["summary"]["landed"] and not landed["telemetry"]["in_air"]
        assert landed["counts"]["pauses"] == 1
        assert landed["last_commands"][-1]["label"] == "LAND: operator abort"
        assert client.post("/api/abort").status_code == 409

        report = client.get(landed["run"]["report"])
        assert report.status_code == 200 and "<html" in report.text.lower()
        assert client.get("/runs/run/flight.jsonl").status_code == 200
        assert client.get("/runs/run/../../etc/passwd").status_code == 404
        assert client.get("/runs/run/%2e%2e/%2e%2e/etc/passwd").status_code == 404
        assert client.get("/runs/nope/report.html").status_code == 404

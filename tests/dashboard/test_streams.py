"""The full and the light live stream: who gets which, and what each carries."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from dashboard_helpers import (
    WS,
    fake_factory,
    guard_for_tests,
    operator_client,
    receive_update,
    short_config,
)

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession
from orbitscan.dashboard.streams import StreamParams, ViewerRegistry


def test_operators_come_first_then_the_order_of_arrival() -> None:
    reg = ViewerRegistry(StreamParams(full_viewers=2))
    viewer = reg.join(operator=False)
    first = reg.join(operator=True)
    second = reg.join(operator=True)
    third = reg.join(operator=True)
    asks_light = reg.join(operator=True, wants_light=True)
    assert [reg.tier(c) for c in (viewer, first, second, third, asks_light)] == [
        "light", "full", "full", "light", "light",
    ]  # fmt: skip
    assert reg.counts() == {"full": 2, "light": 3}
    reg.leave(first)  # the next operator moves up; the page that asked for light stays light
    assert [reg.tier(c) for c in (viewer, second, third, asks_light)] == [
        "light", "full", "full", "light",
    ]  # fmt: skip
    reg.leave(second)
    reg.leave(third)
    assert reg.tier(viewer) == "full" and reg.tier(asks_light) == "light"
    assert reg.tier(12345) == "light"  # a client that left


@pytest.mark.parametrize(
    ("field", "value"),
    [("full_viewers", -1), ("light_fps", 0.0), ("light_fps", float("nan")),
     ("light_width_px", 8), ("light_status_period_s", float("inf"))],
)  # fmt: skip
def test_stream_params_are_checked(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        StreamParams(**{field: value})


def _first_frame(ws) -> dict:
    for _ in range(3000):
        msg = receive_update(ws)
        if "frame" in msg:
            return msg
    raise AssertionError("no frame")


def test_the_second_page_gets_the_light_stream_and_the_first_keeps_the_full_one(tmp_path):
    cfg = short_config(tmp_path / "run", shots=24, video_size=(640, 480), max_duration_s=60.0)
    session = FlightSession(cfg, vehicle_factory=fake_factory)
    guard = guard_for_tests()
    streams = StreamParams(full_viewers=1, light_width_px=320)
    app = create_app(session, guard=guard, fps=20.0, streams=streams)
    with operator_client(app, guard) as client:
        assert client.post("/api/start").json()["state"] == "flying"
        protocols = ["orbitscan", "orbitscan.token." + guard.token]
        with client.websocket_connect(WS, subprotocols=protocols) as operator:
            full = _first_frame(operator)
            with client.websocket_connect(WS, subprotocols=protocols) as second:
                light = _first_frame(second)
                full_again = _first_frame(operator)
        client.post("/api/abort")
        session_done = client.get("/api/state").json()
    assert full["stream"]["tier"] == "full" and full_again["stream"]["tier"] == "full"
    assert light["stream"] == {"tier": "light", "full": 1, "light": 1}
    for msg, width in ((full, 640), (full_again, 640), (light, 320)):
        image = cv2.imdecode(np.frombuffer(msg["frame"]["jpeg"], np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (width * 3 // 4, width, 3)
        # overlays stay in the full image's pixels: the page scales the image, not them
        assert (msg["frame"]["width"], msg["frame"]["height"]) == (640, 480)
    assert session_done["state"] in ("aborting", "landed")


def test_a_page_may_ask_for_the_light_stream(tmp_path):
    cfg = short_config(tmp_path / "run", shots=24, video_size=(640, 480), max_duration_s=60.0)
    session = FlightSession(cfg, vehicle_factory=fake_factory)
    guard = guard_for_tests()
    app = create_app(session, guard=guard, fps=20.0, streams=StreamParams(light_width_px=200))
    with operator_client(app, guard) as client:
        client.post("/api/start")
        protocols = ["orbitscan", "orbitscan.token." + guard.token]
        with client.websocket_connect(WS + "?view=light", subprotocols=protocols) as ws:
            msg = _first_frame(ws)
        client.post("/api/abort")
    assert msg["stream"]["tier"] == "light" and msg["frame"]["jpeg_bytes"] > 0
    image = cv2.imdecode(np.frombuffer(msg["frame"]["jpeg"], np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (150, 200, 3)

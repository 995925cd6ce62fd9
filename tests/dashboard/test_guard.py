"""The attacks of issue 17, each refused; the token and the viewers rule; settings validated."""

from __future__ import annotations

import logging
import time

import pytest
from dashboard_helpers import (
    fake_factory,
    guard_for_tests,
    operator_client,
    receive_update,
    short_config,
)
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from orbitscan.dashboard.guard import Guard, is_loopback, new_token
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

LOOPBACK = "http://127.0.0.1:8765"
WS = "ws://127.0.0.1:8765/ws"


@pytest.fixture
def served(tmp_path):
    session = FlightSession(short_config(tmp_path / "run", shots=24), vehicle_factory=fake_factory)
    guard = guard_for_tests()
    app = create_app(session, guard=guard)
    with operator_client(app, guard) as client:
        yield session, guard, app, client


def _bare(app, base=LOOPBACK) -> TestClient:
    return TestClient(app, base_url=base)


def test_a_foreign_page_cannot_pause_start_or_abort_with_a_plain_form(served, caplog):
    session, _guard, app, client = served
    caplog.set_level(logging.WARNING, logger="orbitscan.dashboard.guard")
    assert client.post("/api/start").json()["state"] == "flying"
    bare = _bare(app)
    form = {"Origin": "http://evil.example", "Content-Type": "text/plain"}
    for action in ("pause", "abort", "start", "settings"):
        r = bare.post(f"/api/{action}", headers=form, content=b"x=1")
        assert r.status_code == 403, (action, r.status_code)
        assert "access-control-allow-origin" not in r.headers
    # the same origin with a plain form (no JSON, no token) is refused as well
    r = bare.post("/api/pause", headers={"Origin": LOOPBACK, "Content-Type": "text/plain"})
    assert r.status_code == 415
    r = bare.post("/api/pause", headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert r.status_code == 415
    assert session.state == "flying"  # nothing above was obeyed
    reasons = " | ".join(rec.getMessage() for rec in caplog.records)
    assert "Origin 'http://evil.example' is not allowed" in reasons and "Content-Type" in reasons
    # no CORS: a preflight is not answered with an allow
    pre = bare.options(
        "/api/pause",
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert pre.status_code == 403 and "access-control-allow-origin" not in pre.headers
    session.abort()


def test_a_foreign_host_is_refused_dns_rebinding(served):
    _, guard, app, _ = served
    for base in ("http://evil.example:8765", "http://127.0.0.1:9999", "http://localhost.evil:8765"):
        with _bare(app, base) as c:
            r = c.get("/", headers={"X-Orbitscan-Token": guard.token})
            assert r.status_code == 421, base
            assert c.get("/api/state").status_code == 421
            assert "orbitscan-token" not in r.text
    for host in ("localhost:8765", "127.0.0.1:8765", "[::1]:8765"):
        r = _bare(app).get("/", headers={"Host": host})
        assert r.status_code == 200, host


def test_a_foreign_origin_websocket_is_refused(served):
    _, guard, _app, client = served
    proto = ["orbitscan", "orbitscan.token." + guard.token]
    with (
        pytest.raises(WebSocketDisconnect) as exc,
        client.websocket_connect(
            WS, subprotocols=proto, headers={"Origin": "http://evil.example"}
        ) as ws,
    ):
        ws.receive_json()
    assert exc.value.code == 1008
    # with the right origin and the token the feed opens
    with client.websocket_connect(WS, subprotocols=proto, headers={"Origin": LOOPBACK}) as ws:
        assert ws.receive_json()["type"] == "update"


def test_the_token_is_required_and_checked(served):
    session, guard, app, client = served
    bare = _bare(app)
    json_only = {"Content-Type": "application/json"}
    assert bare.post("/api/start", headers=json_only).status_code == 401
    wrong = {**json_only, "X-Orbitscan-Token": new_token()}
    assert bare.post("/api/start", headers=wrong).status_code == 403
    assert (
        bare.post("/api/start", headers={**json_only, "X-Orbitscan-Token": ""}).status_code == 403
    )
    assert session.state == "idle"
    # reads need it too (no --viewers): state, feed, run files
    assert bare.get("/api/state").status_code == 401
    assert bare.get("/api/state", headers={"X-Orbitscan-Token": "x" * 43}).status_code == 403
    assert bare.get("/runs/run/report.html").status_code == 401
    with (
        pytest.raises(WebSocketDisconnect),
        bare.websocket_connect(WS, subprotocols=["orbitscan"]) as ws,
    ):
        ws.receive_json()
    # the page itself is public and, on loopback, carries the token; the cookie it sets reads
    page = bare.get("/")
    assert page.status_code == 200 and f'content="{guard.token}"' in page.text
    assert "frame-ancestors 'none'" in page.headers["content-security-policy"]
    bare.cookies.set("orbitscan_token_8765", guard.token)
    assert bare.get("/api/state").status_code == 200
    assert bare.post("/api/start", headers=json_only).status_code == 401  # a cookie never controls
    # the right token controls (the client runs in the server's loop); only POST changes state
    assert client.get("/api/pause").status_code == 405
    assert client.post("/api/start").json()["state"] == "flying"
    assert client.post("/api/abort", content=b'{"now": 1}').status_code == 400
    assert client.post("/api/abort", content=b"[]").status_code == 400
    assert client.post("/api/abort").json()["state"] == "aborting"


def test_viewers_read_without_the_token_but_never_control(tmp_path):
    session = FlightSession(short_config(tmp_path / "run", shots=24), vehicle_factory=fake_factory)
    guard = guard_for_tests(viewers=True)
    app = create_app(session, guard=guard)
    with operator_client(app, guard) as op:
        viewer = _bare(app)
        assert viewer.get("/api/state").status_code == 200
        assert (
            viewer.post("/api/start", headers={"Content-Type": "application/json"}).status_code
            == 401
        )
        op.post("/api/start")
        sockets = [viewer.websocket_connect(WS, subprotocols=["orbitscan"]) for _ in range(3)]
        feeds = [s.__enter__() for s in sockets]
        try:
            firsts = [receive_update(ws) for ws in feeds]
            assert all(m["reset"] and m["scene"]["markers_xy"] for m in firsts)
            frames = [None] * len(feeds)
            end = time.monotonic() + 60
            while any(f is None for f in frames) and time.monotonic() < end:
                for i, ws in enumerate(feeds):
                    frames[i] = receive_update(ws).get("frame", frames[i])
            assert all(f is not None for f in frames), "a viewer got no frame"
        finally:
            for s in sockets:
                s.__exit__(None, None, None)
        # a page that reconnects starts over from the whole view: scene, history, path, frame
        op.post("/api/pause")
        end = time.monotonic() + 30
        while op.get("/api/state").json()["state"] != "paused":
            assert time.monotonic() < end, "no pause"
            time.sleep(0.02)
        with viewer.websocket_connect(WS, subprotocols=["orbitscan"]) as ws:
            again = receive_update(ws)
        assert again["reset"] and again["scene"] and again["path"]
        assert len(again["commands"]) == min(len(session.flight.commands), session.history)
        assert "frame" in again or session.flight.view is None
        op.post("/api/abort")


def test_settings_are_validated_like_cli_input(served, caplog):
    session, _, _, client = served
    caplog.set_level(logging.WARNING, logger="orbitscan.dashboard.server")
    for body, message in [
        (b'{"shots": NaN}', "shots"),
        (b'{"side_overlap": Infinity}', "side_overlap"),
        (b'{"side_overlap": 1.0}', "less than 1"),
        (b'{"levels": 0}', "levels"),
        (b'{"controller": "pid"}', "controller"),
        (b'{"scene": "../../etc/passwd"}', "scene must be one of"),
        (b'{"vehicle": "file:///dev/ttyS0"}', "MAVLink URL"),
        (b'{"shots": "12"}', "shots"),
        (b'{"shots": 12, "side_overlap": 0.8}', "not both"),
        (b'{"speed": 99}', "speed: Extra inputs"),
    ]:
        r = client.post("/api/settings", content=body)
        assert r.status_code == 422 and message in r.json()["error"], (body, r.text)
    assert client.post("/api/settings", content=b"not json").status_code == 400
    assert client.post("/api/settings", content=b"{" + b" " * 70_000 + b"}").status_code == 413
    assert any("refused /api/settings" in r.getMessage() for r in caplog.records)
    r = client.post(
        "/api/settings", json={"controller": "paper", "shots": 12, "levels": 2, "scene": "tower"}
    )
    cfg = r.json()["config"]
    assert (cfg["controller"], cfg["shots_per_round"], cfg["levels"], cfg["scene"]) == (
        "paper", 12, 2, "tower",
    )  # fmt: skip
    assert session.scene.name == "tower"
    client.post("/api/start")
    assert client.post("/api/settings", json={"shots": 16}).status_code == 409  # not in flight
    client.post("/api/abort")


def test_guard_parameters():
    assert is_loopback("::1") and not is_loopback("10.0.0.2")
    with pytest.raises(ValueError, match="token"):
        Guard(token="short", port=8765)
    with pytest.raises(ValueError, match="origin"):
        Guard(token=new_token(), port=8765, allow_origins=("tablet.local",))
    g = Guard(token=new_token(), port=8443, scheme="https", allow_origins=("https://pad.lan:8443",))
    assert "https://127.0.0.1:8443" in g.origins and "http://127.0.0.1:8443" not in g.origins
    assert "pad.lan:8443" in g.hosts and g.loopback
    wide = Guard(token=new_token(), port=8765, host="0.0.0.0")
    assert not wide.loopback and "127.0.0.1:8765" in wide.hosts

"""The dashboard's tracking mode: a tracking run of the simulator's car (app/track/) started from
the page; the live feed carries the detected box and the predicted point, and Chromium draws
them over the camera image."""

from __future__ import annotations

import time

import pytest
from dashboard_helpers import ServedApp, free_port, guard_for_tests, short_config

from orbitscan.app.track import TrackConfig
from orbitscan.core.tracking.follow import FollowParams
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


def test_the_target_box_and_the_predicted_point_on_the_page(chromium, tmp_path):
    track = TrackConfig(
        route="short", out=str(tmp_path / "unused"), video_size=(320, 240),
        still_size=(320, 240), video_fps=8.0, depart_after_s=4.0,
        follow=FollowParams(height_m=20.0, speed_m_s=8.0),
    )  # fmt: skip
    session = FlightSession(short_config(tmp_path / "track"), track=track)
    port = free_port()
    guard = guard_for_tests(port=port)
    served = ServedApp(create_app(session, guard=guard, fps=10.0), port)
    page = chromium.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
    try:
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("#link.link-up", timeout=20_000)
        page.click("#start")
        # the green box is drawn once the car is detected (the climb and the sweep come first)
        green = """() => { const c = document.getElementById('video');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0, cyan = 0;
            for (let i = 0; i < d.length; i += 4) {
              if (d[i] === 63 && d[i + 1] === 185 && d[i + 2] === 80) n++;
              if (d[i] === 57 && d[i + 1] === 208 && d[i + 2] === 216) cyan++;
            }
            return n > 20 && cyan > 5; }"""
        page.wait_for_function(green, timeout=240_000, polling=500)
        page.screenshot(path=str(tmp_path / "tracking.png"))
        state = session.snapshot()
        view = session.flight.view if session.flight is not None else None
        page.click("#abort")
        end = time.monotonic() + 120
        while session.state not in ("landed", "error") and time.monotonic() < end:
            time.sleep(0.2)
        final = session.snapshot()
    finally:
        page.close()
        served.stop()
    assert not errors, errors
    assert state["config"]["mode"] == "track" and state["config"]["route"] == "short"
    assert view is not None
    target = view.overlay["target"]
    u0, v0, u1, v1 = target["box"]
    u, v = target["uv"]
    assert u0 <= u <= u1 and v0 <= v <= v1
    pu, pv = target["predicted_uv"]
    # the prediction over the latency lies near the detection (the car moves < 2 m in 0.1 s)
    assert (
        abs(pu - u) < 0.25 * view.overlay["width"] and abs(pv - v) < 0.25 * view.overlay["height"]
    )
    assert final["state"] == "landed", final["error"]
    # the operator's abort ended the tracking run: hold, land, report
    assert final["summary"]["landed"] and final["summary"]["outcome"] == "aborted"
    assert (tmp_path / "track" / "report.html").is_file()

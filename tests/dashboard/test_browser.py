"""The page in a real headless Chromium: start, watch frames and commands arrive, abort, landed."""

from __future__ import annotations

import pytest
from dashboard_helpers import ServedApp, free_port, guard_for_tests, short_config

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


@pytest.fixture
def server_url(tmp_path):
    session = FlightSession(
        short_config(tmp_path / "run", shots=12, video_size=(320, 240), still_size=(160, 120))
    )
    port = free_port()
    served = ServedApp(create_app(session, guard=guard_for_tests(port=port)), port)
    yield f"http://127.0.0.1:{port}/"
    served.stop()


def test_start_watch_abort_in_chromium(chromium, server_url, tmp_path):
    # bypass_csp: playwright evaluates its predicates as strings, which the page's CSP forbids
    page = chromium.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
    try:
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server_url)
        state = page.locator("#state")
        assert state.get_attribute("data-state") == "idle"
        assert page.locator("#abort").is_disabled()
        page.wait_for_selector("#link.link-up", timeout=20_000)

        page.click("#start")
        page.wait_for_function(
            "Number(document.getElementById('video').dataset.frames) >= 3", timeout=120_000
        )
        page.wait_for_function(
            "document.querySelectorAll('#commands li').length >= 2", timeout=60_000
        )
        assert state.get_attribute("data-state") == "flying"
        # the camera image is on the canvas (not black), and overlays were drawn
        lit = page.evaluate(
            """() => { const c = document.getElementById('video');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let lit = 0, red = 0;
                for (let i = 0; i < d.length; i += 4) {
                  if (d[i] + d[i + 1] + d[i + 2] > 60) lit++;
                  if (d[i] === 255 && d[i + 1] === 59 && d[i + 2] === 48) red++;
                }
                return [lit / (d.length / 4), red]; }"""
        )
        assert lit[0] > 0.5, f"canvas mostly black: {lit}"
        assert lit[1] > 0, "the red near segment was not drawn"
        first = page.locator("#commands li").first.inner_text()
        assert "T+" in first
        page.screenshot(path=str(tmp_path / "flying.png"))

        page.click("#abort")
        page.wait_for_function(
            "document.getElementById('state').dataset.state === 'landed'", timeout=120_000
        )
        assert "LAND: operator abort" in page.locator("#commands li").first.inner_text()
        page.wait_for_selector("#report:not([hidden])", timeout=20_000)
        href = page.locator("#report").get_attribute("href")
        assert href == "/runs/run/report.html"
        assert page.locator("#start").is_enabled() and page.locator("#abort").is_disabled()
        assert not errors, errors
    finally:
        page.close()


EVIL_PAGE = """<!doctype html><html><body><script>
window.result = { post: "pending", ws: "pending", messages: 0 };
const target = "http://127.0.0.1:PORT";
// what any web page can send: a no-cors text/plain POST, then a WebSocket to the dashboard
fetch(target + "/api/start", { method: "POST", mode: "no-cors", body: "x=1",
  headers: { "Content-Type": "text/plain" } })
  .then(() => { window.result.post = "sent"; }).catch((e) => { window.result.post = "error"; });
const ws = new WebSocket("ws://127.0.0.1:PORT/ws", ["orbitscan"]);
ws.onmessage = () => { window.result.messages += 1; };
ws.onopen = () => { window.result.ws = "open"; };
ws.onclose = () => { if (window.result.ws === "pending") window.result.ws = "refused"; };
</script></body></html>"""


def test_a_foreign_page_in_chromium_cannot_start_or_watch(chromium, tmp_path, caplog):
    from dashboard_helpers import fake_factory
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse
    from starlette.routing import Route

    session = FlightSession(short_config(tmp_path / "run"), vehicle_factory=fake_factory)
    port, evil_port = free_port(), free_port()
    dashboard = ServedApp(create_app(session, guard=guard_for_tests(port=port)), port)
    page_html = EVIL_PAGE.replace("PORT", str(port))
    evil = ServedApp(Starlette(routes=[Route("/", lambda r: HTMLResponse(page_html))]), evil_port)
    page = chromium.new_page()
    try:
        page.goto(f"http://localhost:{evil_port}/")  # another origin on the same machine
        page.wait_for_function(
            "window.result.post !== 'pending' && window.result.ws !== 'pending'", timeout=20_000
        )
        result = page.evaluate("window.result")
    finally:
        page.close()
        evil.stop()
        dashboard.stop()
    assert result["ws"] == "refused" and result["messages"] == 0, result
    assert session.state == "idle" and session.flight is None  # the POST was not obeyed
    reasons = " | ".join(r.getMessage() for r in caplog.records)
    assert f"Origin 'http://localhost:{evil_port}' is not allowed" in reasons


def test_replay_of_a_finished_run_in_chromium(chromium, finished_run, tmp_path):
    from dashboard_helpers import fake_factory

    from orbitscan.dashboard.replay import load_replay

    session = FlightSession(
        short_config(tmp_path / "live"), vehicle_factory=fake_factory, runs_dir=finished_run.parent
    )
    port = free_port()
    served = ServedApp(create_app(session, guard=guard_for_tests(port=port), replay="statue"), port)
    expected = load_replay(finished_run)
    page = chromium.new_page(viewport={"width": 1280, "height": 900}, bypass_csp=True)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("#replay-bar:not([hidden])", timeout=20_000)
        page.wait_for_function("Number(document.getElementById('video').dataset.frames) >= 1")
        assert page.locator("#run-list").input_value() == "statue"
        assert page.locator("#replay-report").get_attribute("href") == expected["report"]
        assert page.locator("#replay-model").get_attribute("href") == expected["model"]
        # to the end of the flight with the slider: every command, the last photo
        page.evaluate(
            """() => { const s = document.getElementById('replay-t');
                s.value = s.max; s.dispatchEvent(new Event('input')); }"""
        )
        n = len(expected["commands"])
        page.wait_for_function(f"document.querySelectorAll('#commands li').length === {n}")
        assert "LAND: round complete" in page.locator("#commands li").first.inner_text()
        page.wait_for_function(
            f"document.getElementById('video').dataset.seq === '{len(expected['timeline'])}'"
        )
        photos = len(expected["photos"])
        assert page.locator("#t-images").inner_text() == f"{photos} / {photos}"
        # the photo (the fake vehicle's are black, 64x48) under the frame's overlays
        drawn = page.evaluate(
            """() => { const c = document.getElementById('video');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let red = 0; for (let i = 0; i < d.length; i += 4)
                  if (d[i] === 255 && d[i + 1] === 59 && d[i + 2] === 48) red++;
                return [red, S.img.naturalWidth, S.img.src]; }"""
        )
        assert drawn[0] > 0 and drawn[1] == 64, drawn
        assert drawn[2].endswith(expected["photos"][-1]["url"])
        # back to the middle: fewer commands, an earlier photo
        page.evaluate(
            """() => { const s = document.getElementById('replay-t');
                s.value = (Number(s.min) + Number(s.max)) / 2; s.dispatchEvent(new Event('input')); }"""
        )
        page.wait_for_function(f"document.querySelectorAll('#commands li').length < {n}")
        page.click("#replay-live")
        page.wait_for_selector("#replay-bar[hidden]", state="attached")
        page.wait_for_selector("#link.link-up", timeout=20_000)
        assert not errors, errors
    finally:
        page.close()
        served.stop()

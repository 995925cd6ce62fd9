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


def test_the_whole_job_on_a_phone_offline(chromium, finished_run, tmp_path):
    """390x844: nothing overflows, every control is reachable; setup, the calibration by a tap,
    a flight, thumbnails; the page asks nothing of any host but the dashboard; no CSP breach."""
    from types import SimpleNamespace

    from dashboard_helpers import fake_factory

    from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame

    params = SyntheticParams(
        width_px=320, height_px=240, n_balls=4, n_shadowed=0, radius_px=(8.0, 10.0),
        n_distractors=0, n_specks=0,
    )  # fmt: skip
    reference = make_synthetic_frame(params, seed=1)

    def factory(cfg, scene):
        veh = fake_factory(cfg, scene)

        async def reference_photo():
            return SimpleNamespace(image=reference.image)

        veh.reference_photo = reference_photo  # type: ignore[method-assign]
        return veh

    session = FlightSession(
        short_config(tmp_path / "phone", shots=8), vehicle_factory=factory,
        runs_dir=finished_run.parent,
    )  # fmt: skip
    port = free_port()
    served = ServedApp(create_app(session, guard=guard_for_tests(port=port)), port)
    base = f"http://127.0.0.1:{port}/"
    page = chromium.new_page(viewport={"width": 390, "height": 844}, is_mobile=True, has_touch=True)
    requests: list[str] = []
    console: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.on("console", lambda m: console.append(m.text))
    try:
        page.goto(base)
        page.wait_for_selector("#link.link-up", timeout=20_000)
        page.wait_for_selector("#s-scene option[value='default']", state="attached")
        width = page.evaluate("document.documentElement.scrollWidth")
        assert width <= 390, f"the page is {width} px wide on a 390 px screen"
        for sel in (
            "#start",
            "#pause",
            "#abort",
            "#s-apply",
            "#c-photo",
            "#replay-open",
            "#ov-hud",
        ):
            reach = page.evaluate(
                """(sel) => { const el = document.querySelector(sel); el.scrollIntoView({block: 'center'});
                    const r = el.getBoundingClientRect();
                    const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
                    return [r.left, r.right, r.width, el === hit || el.contains(hit)]; }""",
                sel,
            )
            assert reach[0] >= 0 and reach[1] <= 390 and reach[2] > 0 and reach[3], (sel, reach)

        # before the flight: the settings, then the calibration by a tap on the ball
        page.select_option("#s-controller", "paper")
        page.fill("#s-spacing-value", "12")
        page.tap("#s-apply")
        page.wait_for_selector("#setup-note:not(:empty)")
        assert page.inner_text("#setup-note") == "applied", page.inner_text("#toast")
        assert session.cfg.shots_per_round == 12 and session.cfg.controller == "paper"
        page.tap("#c-photo")
        page.wait_for_selector("#calib:not([hidden])")
        page.wait_for_function(
            "document.getElementById('calib').width === 320", polling=100, timeout=10_000
        )
        box = page.locator("#calib").bounding_box()
        ball = reference.balls[0]
        page.mouse.click(box["x"] + (ball.u + 0.5) / 320 * box["width"],
                         box["y"] + (ball.v + 0.5) / 240 * box["height"])  # fmt: skip
        page.wait_for_selector("#c-note:has-text('4 ball(s) found')", timeout=20_000)
        assert not page.locator("#c-table").is_hidden()
        assert session.calibration.file is not None

        # the flight, then the run's thumbnails
        page.tap("#start")
        page.wait_for_selector("#state[data-state='landed']", timeout=60_000)
        page.wait_for_selector("#thumbs img", timeout=10_000)
        n = page.locator("#thumbs img").count()
        assert n == session.snapshot()["counts"]["photos"] > 0
        assert page.evaluate("document.documentElement.scrollWidth") <= 390
    finally:
        page.close()
        served.stop()
    foreign = [u for u in requests if not (u.startswith(base) or u.startswith("data:"))]
    assert not foreign, f"requests off the dashboard: {foreign}"
    assert not [c for c in console if "Content Security Policy" in c], console

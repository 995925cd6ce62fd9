"""The pre-flight checks panel in Chromium: each check's line with its value, a box to force a
failure by name, and the reason Start is refused (the readings judged by app/vehicle_checks.py;
the whole path against the SITL is tests/dashboard/test_mavlink_page.py)."""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses

import pytest
from dashboard_helpers import (
    ServedApp,
    fake_for_tests,
    free_port,
    guard_for_tests,
    short_config,
)

from orbitscan.app.vehicle_checks import judge_readiness
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


def test_failed_checks_are_shown_and_forced_by_name_in_chromium(chromium, tmp_path):
    with concurrent.futures.ThreadPoolExecutor(1) as pool:  # the browser owns this loop
        ready = pool.submit(asyncio.run, fake_for_tests().readiness()).result()
    reading = dataclasses.replace(
        ready, failsafe_params={**ready.failsafe_params, "NAV_DLL_ACT": 0}
    )
    session = FlightSession(short_config(tmp_path / "run"))
    url = "udpin://127.0.0.1:14599"
    session.configure({"vehicle": url})
    session.checks.begin(url)
    session.checks.finish(judge_readiness(reading))
    port = free_port()
    served = ServedApp(create_app(session, guard=guard_for_tests(port=port)), port)
    page = chromium.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("#checks-list li", timeout=20_000)
        assert page.is_visible("#checks-box")
        rows = page.eval_on_selector_all(
            "#checks-list li", "els => els.map(li => [li.dataset.name, li.dataset.result])"
        )
        note = page.inner_text("#checks-note")
        line = page.inner_text('#checks-list li[data-name="failsafe-link"]')
        page.click('#checks-list li[data-name="failsafe-link"] input[type=checkbox]')
        page.wait_for_function(
            "document.getElementById('checks-list').dataset.ready === '1'", timeout=20_000
        )
        forced = page.get_attribute('#checks-list li[data-name="failsafe-link"]', "data-result")
        page.screenshot(path=str(tmp_path / "checks.png"))
    finally:
        page.close()
        served.stop()
    results = dict(rows)
    assert results["failsafe-link"] == "fail" and results["gps"] == "pass"
    assert sum(r == "fail" for r in results.values()) == 1
    assert "NAV_DLL_ACT=0" in line and "need NAV_DLL_ACT 1, 2 or 3" in line
    assert note.startswith("Start refused: pre-flight checks failed: failsafe-link")
    assert forced == "forced" and session.options["force"] == ("failsafe-link",)
    assert session.checks.refusal(url, session.options["force"]) is None

"""The in-flight photo checks on the page: each thumbnail with its verdict, the photos put aside
(images/rejected/) beside the kept ones, live and in replay."""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses

import pytest
from dashboard_helpers import ServedApp, free_port, guard_for_tests, operator_client

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.dashboard.live import LiveFlight
from orbitscan.dashboard.replay import load_replay
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def checked_run(tmp_path_factory):
    """A simulated flight in which photos 3 (blurred) and 5 (dark) fail their check and are
    shot again (the faults app/faults.py injects)."""
    from orbitscan.app.runner import run_flight
    from orbitscan.sim.scene import load_scene

    runs = tmp_path_factory.mktemp("runs")
    cfg = load_fly_config(
        shots=24, detector="truth", video_size=(160, 120), still_size=(240, 180),
        out=str(runs / "checked"), seed=1,
    )  # fmt: skip
    cfg = dataclasses.replace(
        cfg,
        mission={**cfg.mission, "round_fraction": 0.25, "overlap": 0.0},
        faults=parse_faults(["blur-photo@3", "dark-photo@5"]),
    )
    with concurrent.futures.ThreadPoolExecutor(1) as pool:  # the browser may own this loop
        pool.submit(asyncio.run, run_flight(cfg, scene=load_scene())).result()
    return runs / "checked"


def test_the_live_view_pairs_each_photo_with_its_verdict(checked_run) -> None:
    f = LiveFlight(number=1, cfg=load_fly_config(), run_dir=checked_run)
    f.ingest()
    assert f.photos and all(p["verdict"] == "keep" for p in f.photos)
    assert [r["verdict"] for r in f.rejected] == ["reshoot", "reshoot"]
    assert any("sharpness" in x for x in f.rejected[0]["reasons"])
    assert any("brightness" in x for x in f.rejected[1]["reasons"])
    for r in f.rejected:  # the file the thumbnail links to is the one put aside
        assert (checked_run / "images" / r["image"]).is_file()
    # the re-shot photo follows the one put aside
    assert min(p["t_s"] for p in f.photos if p["t_s"] > f.rejected[0]["t_s"]) > f.rejected[0]["t_s"]


def test_replay_thumbnails_show_the_verdicts_in_chromium(chromium, checked_run, tmp_path):
    data = load_replay(checked_run)
    assert len(data["rejected"]) == 2 and all(r["url"] for r in data["rejected"])
    session = FlightSession(load_fly_config(out=str(tmp_path / "next")),
                            runs_dir=checked_run.parent)  # fmt: skip
    port = free_port()
    guard = guard_for_tests(port=port)
    app = create_app(session, guard=guard, replay="checked")
    with operator_client(app, guard) as client:  # the rejected photo is served
        assert client.get(data["rejected"][0]["url"]).status_code == 200
    served = ServedApp(app, port)
    page = chromium.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("document.querySelectorAll('#thumbs a').length >= 4", timeout=30_000)
        verdicts = page.eval_on_selector_all(
            "#thumbs a", "els => els.map(a => [a.dataset.verdict, a.title])"
        )
        page.screenshot(path=str(tmp_path / "verdicts.png"))
    finally:
        page.close()
        served.stop()
    assert len(verdicts) == len(data["photos"]) + 2
    assert [v for v, _ in verdicts].count("reshoot") == 2
    assert {v for v, _ in verdicts} == {"keep", "reshoot"}
    reshot = [title for v, title in verdicts if v == "reshoot"]
    assert reshot[0].startswith("rejected/REJ_0001.jpg: ") and "sharpness" in reshot[0]

"""A dashboard started again on the folder of its earlier flight: one dataset, never two mixed."""

from __future__ import annotations

import asyncio

from dashboard_helpers import fake_factory, short_config

from orbitscan.dashboard.session import FlightSession
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.dataset_repair import check_dataset
from orbitscan.io.flightlog import read_flight_log


def _fly_once(run) -> dict:
    session = FlightSession(short_config(run, shots=8), vehicle_factory=fake_factory)

    async def go() -> None:
        await session.start()
        await session.wait(120)

    asyncio.run(go())
    return session.snapshot()["summary"]


def test_a_restarted_dashboard_replaces_the_earlier_run_whole(tmp_path):
    run = tmp_path / "run"
    first = _fly_once(run)
    (run / "colmap" / "sparse").mkdir(parents=True)  # models of the first flight's photos
    (run / "model").mkdir()
    (run / "notes.txt").write_text("mine")
    # a new dashboard process: its first flight goes to the same folder
    second = _fly_once(run)
    rows = read_poses_csv(run / "poses.csv")
    images = sorted(p.name for p in (run / "images").glob("*.jpg"))
    summaries = [r for r in read_flight_log(run / "flight.jsonl") if r.get("message") == "summary"]
    assert first["images"] >= 8 and second["images"] >= 8
    assert len(rows) == len(images) == second["images"]
    assert check_dataset(run).ok
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times)  # one flight's clock, not two interleaved
    assert len(summaries) == 1  # one flight in the log
    assert not (run / "colmap").exists() and not (run / "model").exists()  # stale models
    assert (run / "notes.txt").read_text() == "mine"

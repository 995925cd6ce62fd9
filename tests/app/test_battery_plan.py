"""The battery plan before take-off: from the battery's charge at take-off (a partly used
battery needs more sorties), and for a resumed run only what is left of the job."""

from __future__ import annotations

import asyncio
from dataclasses import replace
from pathlib import Path

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.prepare import battery_plan, takeoff_charge
from orbitscan.app.runner import run_flight
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene


def _plan(cfg, **kw):
    scene = load_scene(cfg.scene)
    return battery_plan(cfg, find_camera(scene.camera), float(scene.start.height_m), **kw)


def test_a_battery_at_25_percent_needs_a_second_battery() -> None:
    cfg = load_fly_config(shots=48)
    full = _plan(cfg)
    assert full.batteries == 1 and full.photos == 50
    low = _plan(replace(cfg, faults=parse_faults(["battery@25"])))
    assert takeoff_charge(parse_faults(["battery@25"])) == 0.25
    assert low.batteries == 2 and low.sorties[0].last_photo < 50
    assert low.sorties[1].first_photo == low.sorties[0].last_photo + 1
    assert "2 batteries" in low.describe()
    # a drop later in the flight is no charge at take-off
    assert _plan(replace(cfg, faults=parse_faults(["battery@25:60"]))).batteries == 1
    # the charge the vehicle reports wins over the faults' guess
    assert _plan(cfg, charge=0.25).batteries == 2
    # a battery that cannot reach one photo: the plan says to change it before take-off
    assert "change it first" in _plan(cfg, charge=0.201).describe()


def test_the_flight_plans_on_the_charge_it_reports_at_take_off(tmp_path: Path) -> None:
    cfg = load_fly_config(
        shots=16, detector="truth", video_size=(160, 120), still_size=(160, 120),
        out=str(tmp_path / "run"),
    )  # fmt: skip
    cfg = replace(
        cfg,
        mission={**cfg.mission, "round_fraction": 0.25, "overlap": 0.0},
        faults=parse_faults(["battery@21.5"]),
    )
    s = asyncio.run(run_flight(cfg)).summary
    assert s["battery_plan"]["batteries"] == 2
    (event,) = [r for r in read_flight_log(tmp_path / "run" / "flight.jsonl")
                if r.get("message") == "battery plan"]  # fmt: skip
    assert abs(event["charge"] - 0.215) < 1e-6 and event["batteries"] == 2

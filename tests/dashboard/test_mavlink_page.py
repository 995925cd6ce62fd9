"""A real drone from the page, against the project's SITL (`orbitscan sitl` in a child process on
free loopback ports): the pre-flight checks run from the page API and show each value; Start is
refused until they pass or each failure is forced by name; then a short orbit is flown over
MAVLink (MAVSDK, the SITL's MJPEG video, its camera protocol) and the drone lands."""

from __future__ import annotations

import asyncio
import dataclasses
import sys
import time
from pathlib import Path

import pytest
from dashboard_helpers import guard_for_tests, operator_client, short_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl"))

from sitl_process import sitl_process

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession
from orbitscan.vehicles.mavlink import MavlinkParams

pytestmark = pytest.mark.slow

FORCE = ["failsafe-link", "failsafe-battery"]  # PX4's defaults NAV_DLL_ACT=0, COM_LOW_BAT_ACT=0


def _reference_photo():
    """The operator's reference photo of one ball (the SITL flies the same default scene)."""
    from orbitscan.sim.scene import load_scene
    from orbitscan.vehicles.sim import SimVehicle

    async def take():
        veh = SimVehicle(load_scene(), video_size=(160, 120), still_size=(640, 480))
        try:
            return (await veh.reference_photo()).image
        finally:
            await veh.close()

    return asyncio.run(take())


def _poll(client, pred, timeout_s: float) -> dict:
    end = time.monotonic() + timeout_s
    while True:
        state = client.get("/api/state").json()
        if pred(state):
            return state
        assert time.monotonic() < end, f"not reached in {timeout_s} s: {state['state']}"
        time.sleep(0.25)


def test_checks_gate_the_start_then_a_short_orbit_over_mavlink_lands(tmp_path: Path) -> None:
    cfg = short_config(tmp_path / "run", shots=8, detector="default", max_duration_s=240.0)
    cfg = dataclasses.replace(cfg, mission={**cfg.mission, "round_fraction": 0.25})
    # a loaded test machine stalls the SITL now and then (benchmarks/sitl_fly.py --link-timeout)
    session = FlightSession(
        cfg, mavlink=MavlinkParams(link_timeout_s=20.0, command_timeout_s=15.0, system_id=1)
    )
    photo = _reference_photo()
    guard = guard_for_tests()
    app = create_app(session, guard=guard)
    with (
        sitl_process("--video-fps", "8", duration_s=400.0) as sitl,
        operator_client(app, guard) as client,
    ):
        # the marker calibration: the clicked ball of the reference photo
        session.calibration.set_photo(photo)
        h, w = photo.shape[:2]
        assert client.post(
            "/api/calibration", json={"marker_uv": [w / 2 - 0.5, h / 2 - 0.5]}
        ).is_success
        r = client.post("/api/settings", json={"vehicle": sitl.mavsdk_url,
                                               "video": f"{sitl.http}/video.mjpg"})  # fmt: skip
        assert r.status_code == 200 and r.json()["checks"]["state"] == "none"
        refused = client.post("/api/start")
        assert refused.status_code == 409 and "run the pre-flight checks" in refused.json()["error"]
        assert client.post("/api/settings", json={"force": ["gps", "warp"]}).status_code == 422

        checks = client.post("/api/checks").json()["checks"]
        assert checks["state"] == "done", checks
        by_name = {c["name"]: c for c in checks["checks"]}
        assert by_name["gps"]["ok"] and by_name["gps"]["line"].startswith("PASS   gps: FIX_3D")
        assert (
            not by_name["failsafe-link"]["ok"]
            and "NAV_DLL_ACT=0" in by_name["failsafe-link"]["value"]
        )
        assert by_name["camera"]["ok"] and by_name["landed"]["ok"]
        refused = client.post("/api/start")
        assert refused.status_code == 409
        assert "failsafe-link" in refused.json()["error"] and "force" in refused.json()["error"]

        forced = client.post("/api/settings", json={"force": FORCE}).json()["checks"]
        assert forced["refusal"] is None
        assert {c["name"] for c in forced["checks"] if c["forced"]} == set(FORCE)
        assert client.post("/api/start").json()["state"] == "flying"
        flying = _poll(client, lambda s: s["counts"]["frames"] >= 5 or s["state"] != "flying", 240)
        assert flying["state"] == "flying", flying["error"]
        assert flying["telemetry"]["in_air"]
        done = _poll(client, lambda s: s["state"] in ("landed", "error"), 300)
    assert done["state"] == "landed", done["error"]
    assert done["outcome"] == "completed" and done["summary"]["landed"]
    # the page shows the state after the landing (height on the ground; MAVSDK's in_air flag
    # can still read True just after the disarm the landing waits for)
    assert done["counts"]["photos"] >= 2 and abs(done["telemetry"]["height_m"]) < 0.3, done
    assert (tmp_path / "run" / "report.html").is_file()

"""`orbitscan track --connect`: the tracking runner on a MAVLink drone, against the project's
SITL (`orbitscan sitl` in a child process on free loopback ports): the pre-flight checks refuse
in one line before anything arms; forced, the drone takes off, sweeps for the car (the SITL's
world has none), gives up, holds and lands, and the run folder is complete."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sitl"))

from sitl_process import sitl_process

from orbitscan.app.track import TrackConfig, TrackRunnerParams
from orbitscan.app.track.mavlink import track_mavlink
from orbitscan.core.tracking.follow import FollowParams
from orbitscan.io.flightlog import read_flight_log
from orbitscan.vehicles.mavlink import MavlinkParams

pytestmark = pytest.mark.slow

# the SITL's autopilot defaults fail these (PX4's NAV_DLL_ACT=0, COM_LOW_BAT_ACT=0)
FORCE = ("failsafe-link", "failsafe-battery")


def test_failed_checks_refuse_in_one_line_before_arming(tmp_path: Path) -> None:
    with sitl_process("--video-fps", "5") as sitl:
        done = subprocess.run(
            [sys.executable, "-m", "orbitscan", "track", "--connect", sitl.mavsdk_url,
             "--system-id", "1", "--height", "6", "--out", str(tmp_path / "run")],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert any(x.startswith("PASS   gps: ") for x in lines), done.stderr
    assert any(x.startswith("FAIL   failsafe-link: NAV_DLL_ACT=0") for x in lines)
    assert lines[-1].startswith("orbitscan: error: pre-flight checks failed, not arming: ")
    assert not (tmp_path / "run" / "flight.jsonl").exists()  # nothing flew


def test_forced_checks_fly_sweep_give_up_and_land(tmp_path: Path) -> None:
    cfg = TrackConfig(
        out=str(tmp_path / "run"),
        follow=FollowParams(height_m=6.0, speed_m_s=4.0),
        runner=TrackRunnerParams(acquire_timeout_s=6.0),
    )
    reported = []
    with sitl_process("--video-fps", "8") as sitl:
        # a loaded test machine stalls the SITL now and then (benchmarks/sitl_fly.py --link-timeout)
        params = MavlinkParams(
            video_url=f"{sitl.http}/video.mjpg", system_id=1, link_timeout_s=20.0
        )
        result = asyncio.run(
            asyncio.wait_for(
                track_mavlink(cfg, sitl.mavsdk_url, params=params, force=FORCE,
                              report=reported.append),
                150.0,
            )
        )  # fmt: skip
    assert {r.name for r in reported if r.forced} == set(FORCE)
    assert all(r.ok for r in reported if r.name not in FORCE)
    s = result.summary
    assert s["outcome"] == "target not found" and s["landed"] is True
    records = read_flight_log(result.run_dir / "flight.jsonl")
    frames = [r for r in records if r["kind"] == "frame"]
    assert len(frames) >= 10  # the MAVLink video fed the loop
    assert {r["phase"] for r in frames} <= {"acquire", "sweep"}  # never found: never tracked
    # the sweep turned the drone (yaw-rate setpoints reached the SITL and were flown)
    rates = [abs(r["telemetry"]["yaw_rate"]) for r in frames]
    assert max(rates) > 0.3  # rad/s: the sweep's 30 deg/s
    assert (result.run_dir / "report.html").is_file()

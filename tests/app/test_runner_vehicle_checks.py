"""Pre-flight checks of a real vehicle (pass/fail with the value, --force), the landing signals,
and a MAVLink flight refused on the SITL before anything arms."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import signal
import socket
from pathlib import Path

import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.app.signals import landing_on_signals
from orbitscan.app.vehicle_checks import (
    CHECK_NAMES,
    VehicleChecksFailed,
    judge_readiness,
    refuse_unless_forced,
    run_vehicle_checks,
)
from orbitscan.io.cameras import find_camera
from orbitscan.sim.scene import load_scene
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.vehicles.base import Readiness
from orbitscan.vehicles.fake import FakeVehicle


def fake(scene, cls=FakeVehicle) -> FakeVehicle:
    cam = find_camera(scene.camera)
    st = scene.start
    return cls(
        markers_in_world=scene.markers_in_world(),
        start_position_in_world=st.position_in_world,
        start_yaw=st.yaw,
        video=cam.intrinsics.scaled(640, 480),
        still=cam.intrinsics.scaled(64, 48),
    )


def ready(**kw) -> Readiness:
    base = asyncio.run(fake(load_scene()).readiness())
    return dataclasses.replace(base, **kw)


def by_name(results):
    return {r.name: r for r in results}


def test_a_ready_drone_passes_every_check() -> None:
    results = judge_readiness(ready())
    assert [r.name for r in results] == list(CHECK_NAMES) and all(r.ok for r in results)
    assert by_name(results)["gps"].line == "PASS   gps: FIX_3D, 12 satellites"


def test_each_failure_names_the_value_and_what_it_needs() -> None:
    r = by_name(
        judge_readiness(
            ready(
                satellites=4, battery_frac=0.01, home_set=False, gimbal=False, link_age_s=3.0,
                failsafe_params={"NAV_RCL_ACT": 2.0, "NAV_DLL_ACT": 0.0, "COM_LOW_BAT_ACT": None},
            )
        )
    )  # fmt: skip
    assert not r["gps"].ok and "4 satellites" in r["gps"].line and ">= 6" in r["gps"].line
    assert not r["battery"].ok and r["battery"].value == "1%"
    assert r["failsafe-rc"].ok
    assert r["failsafe-link"].line.startswith("FAIL   failsafe-link: NAV_DLL_ACT=0 (disabled)")
    assert "not readable" in r["failsafe-battery"].value
    assert not (r["home"].ok or r["gimbal"].ok or r["link"].ok)


def test_two_autopilots_on_the_link_need_the_system_id() -> None:
    r = by_name(judge_readiness(ready(autopilots_heard=(1, 7))))["link"]
    assert not r.ok and "autopilots heard [1, 7]" in r.value and "--system-id" in r.need
    assert by_name(judge_readiness(ready(autopilots_heard=(1, 7), system_id_checked=True)))[
        "link"
    ].ok


def test_ardupilot_failsafe_names() -> None:
    params = {"FS_THR_ENABLE": 1.0, "FS_GCS_ENABLE": 0.0, "BATT_FS_LOW_ACT": 2.0}
    r = by_name(judge_readiness(ready(autopilot="ardupilot", failsafe_params=params)))
    assert r["failsafe-rc"].ok and r["failsafe-battery"].ok
    assert r["failsafe-link"].value == "FS_GCS_ENABLE=0 (disabled)"


def test_failures_refuse_unless_forced_by_name() -> None:
    results = judge_readiness(ready(satellites=3, gimbal=False))
    with pytest.raises(VehicleChecksFailed) as err:
        refuse_unless_forced(results, ["gps"])
    msg = str(err.value)
    assert "\n" not in msg and "gimbal" in msg and "gps:" not in msg and "--force gimbal" in msg
    marked = by_name(refuse_unless_forced(results, ["gps,gimbal"]))
    assert marked["gps"].forced and marked["gps"].line.startswith("FORCED gps")
    with pytest.raises(ValueError, match="not a pre-flight check; accepted: link, gps"):
        refuse_unless_forced(results, ["gsp"])


def test_the_simulator_has_nothing_to_check() -> None:
    from orbitscan.vehicles.observed import ObservedVehicle

    class Bare:
        pass

    assert asyncio.run(run_vehicle_checks(Bare())) == []
    assert len(asyncio.run(run_vehicle_checks(ObservedVehicle(fake(load_scene()))))) == 10


def test_sigterm_only_raises_the_flag_and_the_handler_comes_back() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with landing_on_signals() as flag:
        assert not flag()
        os.kill(os.getpid(), signal.SIGTERM)
        assert flag() and flag.reason == "SIGTERM: hold and land"
    assert signal.getsignal(signal.SIGTERM) is before


class HangUpDuringTakeoff(FakeVehicle):
    async def takeoff(self, height_m: float) -> None:
        await super().takeoff(height_m)
        os.kill(os.getpid(), signal.SIGHUP)  # the terminal closes during the climb


def test_sighup_during_the_climb_lands(tmp_path: Path) -> None:
    scene = load_scene()
    veh = fake(scene, HangUpDuringTakeoff)
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)

    async def fly():
        with landing_on_signals() as flag:
            return await run_flight(cfg, vehicle=veh, scene=scene, abort=flag)

    result = asyncio.run(fly())
    assert [c[1] for c in veh.commands] == ["takeoff", "hold", "land"]
    assert result.summary["landed"] and not veh.in_air


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_over_the_cli_failed_checks_refuse_and_a_denied_arm_is_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    from orbitscan.io.flightlog import read_flight_log
    from orbitscan.sitl.params import Fault

    def fly(s: Sitl, *extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "orbitscan", "fly", "--connect",
             f"udpin://127.0.0.1:{s.params.port}", "--system-id", "1", "--detector", "truth",
             "--out", str(tmp_path / "run"), "--overwrite", *extra],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip

    faults = (Fault(kind="arm-denied"),)
    with Sitl(params=SitlParams(port=free_udp_port(), camera=False, faults=faults)) as s:
        # PX4's default NAV_DLL_ACT=0 disables the data-link failsafe: orbitscan will not arm
        refused = fly(s, "--force", "camera,gimbal")
        assert not s.armed
        denied = fly(s, "--force", "failsafe-link,failsafe-battery,camera,gimbal")
        assert not s.armed
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 2, refused.stderr
    assert "PASS   gps: FIX_3D, 14 satellites" in lines
    assert any(x.startswith("FAIL   failsafe-link: NAV_DLL_ACT=0 (disabled) (need") for x in lines)
    assert any(x.startswith("FORCED camera: no camera answers") for x in lines)
    err = lines[-1]
    assert err.startswith("orbitscan: error: pre-flight checks failed, not arming: ")
    assert "failsafe-link: NAV_DLL_ACT=0" in err and "camera" not in err.split("--force")[0]
    # the checks forced, the autopilot denies the arming: its reason, and a valid run folder
    err = denied.stderr.strip().splitlines()[-1]
    assert denied.returncode == 2, denied.stderr
    assert err.startswith("orbitscan: error: the vehicle: arm: refused: COMMAND_DENIED")
    assert "the autopilot says: Arming denied" in err
    records = read_flight_log(tmp_path / "run" / "flight.jsonl")
    assert records[-1]["message"] == "summary" and records[-1]["images"] == 0


def test_geofence_option_parses_and_refuses_in_one_line() -> None:
    import math

    from orbitscan.app.mavlink_flight import parse_geofence

    fence = parse_geofence("max-distance=50,max-height=60,min-height=2,max-speed=3,max-yaw-rate=45")
    assert (fence.max_distance_m, fence.max_height_m, fence.min_height_m) == (50, 60, 2)
    assert fence.max_speed_m_s == 3 and fence.max_yaw_rate == pytest.approx(math.radians(45))
    assert parse_geofence(None).max_height_m == 120.0
    for bad, match in (
        ("max-height=nan", "Geofence.max_height_m"),
        ("ceiling=50", "accepted: KEY=NUMBER"),
        ("max-speed=fast", "not a number"),
        ("min-height=200", "min_height_m"),
    ):
        with pytest.raises(ValueError, match=match) as err:
            parse_geofence(bad)
        assert "\n" not in str(err.value)

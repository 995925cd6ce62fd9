"""The opening every MAVLink flight shares (`app/vehicle_checks.py::connect_checked`): connect,
check, report each check, refuse in one line and close the link; on a fake backend standing in
for the connection (the real SITL flies it in tests/app/test_track_mavlink.py and
tests/app/test_runner_vehicle_checks.py)."""

from __future__ import annotations

import asyncio
import dataclasses

import pytest

from orbitscan.app.vehicle_checks import VehicleChecksFailed, connect_checked
from orbitscan.io.cameras import find_camera
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.base import Readiness, VehicleError
from orbitscan.vehicles.fake import FakeVehicle
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle


class _Drone(FakeVehicle):
    """A fake vehicle whose readiness fails the data-link failsafe check, counting closes."""

    closes = 0

    async def readiness(self) -> Readiness:
        base = await super().readiness()
        return dataclasses.replace(base, failsafe_params={**base.failsafe_params, "NAV_DLL_ACT": 0})

    async def close(self) -> None:
        type(self).closes += 1
        await super().close()


def _drone() -> _Drone:
    scene = load_scene()
    cam = find_camera(scene.camera)
    return _Drone(
        markers_in_world=scene.markers_in_world(),
        start_position_in_world=scene.start.position_in_world,
        start_yaw=scene.start.yaw,
        video=cam.intrinsics.scaled(64, 48),
        still=cam.intrinsics.scaled(64, 48),
    )


@pytest.fixture
def connects(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    urls: list[str] = []

    async def connect(url: str, params: MavlinkParams | None = None) -> _Drone:
        urls.append(url)
        if url.endswith(":1"):
            raise VehicleError("no autopilot within 5 s", action="connect")
        return _drone()

    monkeypatch.setattr(MavlinkVehicle, "connect", staticmethod(connect))
    _Drone.closes = 0
    return urls


def test_failed_checks_refuse_in_one_line_and_close_the_link(connects: list[str]) -> None:
    reported = []
    with pytest.raises(VehicleChecksFailed, match="^pre-flight checks failed, not arming: "):
        asyncio.run(connect_checked("udpin://127.0.0.1:9", MavlinkParams(), report=reported.append))
    assert _Drone.closes == 1
    failed = [r for r in reported if not r.ok]
    assert [r.name for r in failed] == ["failsafe-link"] and not failed[0].forced


def test_forced_checks_are_reported_forced_and_the_vehicle_comes_back_open(
    connects: list[str],
) -> None:
    reported = []
    veh = asyncio.run(
        connect_checked(
            "udpin://127.0.0.1:9", MavlinkParams(), force=["failsafe-link"], report=reported.append
        )
    )
    assert isinstance(veh, _Drone) and _Drone.closes == 0
    assert [r.name for r in reported if r.forced] == ["failsafe-link"]
    assert all(r.ok for r in reported if not r.forced)


def test_a_bad_force_name_is_refused_before_connecting(connects: list[str]) -> None:
    with pytest.raises(ValueError, match="--force gsp: not a pre-flight check; accepted: link"):
        asyncio.run(connect_checked("udpin://127.0.0.1:9", MavlinkParams(), force=["gsp"]))
    assert connects == []


def test_a_failed_connection_is_one_line_naming_the_url(connects: list[str]) -> None:
    with pytest.raises(ValueError, match=r"^--connect udpin://127.0.0.1:1: connect: no autopilot"):
        asyncio.run(connect_checked("udpin://127.0.0.1:1", MavlinkParams()))

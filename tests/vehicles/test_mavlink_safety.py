"""The MAVLink backend's safety over the real SITL (loopback UDP, MAVSDK): the battery's
percent, the autopilot's system id, a stale setpoint zeroed, the geofence, refusals with the
autopilot's reason, a dropped link mid-flight."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Awaitable, Iterator
from typing import TypeVar

import numpy as np
import pytest

from orbitscan.core.geofence import Geofence
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.sitl.params import Fault
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

T = TypeVar("T")
GUARD_S = 90.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(coro: Awaitable[T]) -> T:
    async def guarded() -> T:
        return await asyncio.wait_for(coro, GUARD_S)

    return asyncio.run(guarded())


def sitl(**kw: object) -> Sitl:
    return Sitl(params=SitlParams(port=free_udp_port(), camera=False, **kw))  # type: ignore[arg-type]


@pytest.fixture()
def plain() -> Iterator[Sitl]:
    with sitl() as s:
        yield s


def url(s: Sitl) -> str:
    return f"udpin://127.0.0.1:{s.params.port}"


def test_system_id_battery_stale_setpoint_and_fence(plain: Sitl) -> None:
    fence = Geofence(max_distance_m=3.0)

    async def go() -> None:
        with pytest.raises(VehicleError, match=r"system id 42 .*heard system id\(s\) \[1\]"):
            await MavlinkVehicle.connect(
                url(plain), MavlinkParams(system_id=42, connect_timeout_s=3.0)
            )
        v = await MavlinkVehicle.connect(url(plain), MavlinkParams(geofence=fence, system_id=1))
        try:
            # a full SITL battery: MAVSDK 4 reports 0..100, never read as 1 % = 100 %
            assert (await v.telemetry()).battery_frac > 0.9 and v.system_id == 1
            await v.takeoff(2.0)
            p0 = plain.true_position_in_world
            await v.set_velocity(1.0, 0.0, 0.0, 0.0)
            await asyncio.sleep(3.0)  # a photo or a frame wait, not the vehicle's sleep
            moved = float(np.linalg.norm((plain.true_position_in_world - p0)[:2]))
            assert moved < 2.0, moved  # ~1 s of flight (1.2 m measured), not 3 s
            assert np.linalg.norm((await v.telemetry()).velocity_in_world) < 0.3
            assert v.stale_setpoints == 1
            # flying on: the fence (3 m from the take-off point) stops it
            with pytest.raises(VehicleError, match="geofence") as err:
                for _ in range(100):
                    await v.set_velocity(1.0, 0.0, 0.0, 0.0)
                    await v.sleep(0.2)
            assert err.value.action == "geofence"
            await asyncio.sleep(1.5)
            tel = await v.telemetry()
            assert np.linalg.norm(tel.velocity_in_world) < 0.3
            assert np.linalg.norm(tel.position_in_world[:2] - v._home_in_world[:2]) < 3.6
            await v.land()
            assert not (await v.telemetry()).armed
        finally:
            await v.close()

    run(go())


def test_offboard_rejected_carries_the_autopilot_reason_and_stops_the_stream() -> None:
    # (arm denied: over the CLI, tests/app/test_runner_vehicle_checks.py)
    with sitl(faults=(Fault(kind="offboard-rejected"),)) as s:

        async def offboard() -> None:
            v = await MavlinkVehicle.connect(url(s))
            try:
                await v.takeoff(2.0)
                with pytest.raises(VehicleError, match="refused") as err:
                    await v.set_velocity(0.5, 0.0, 0.0, 0.0)
                msg = str(err.value)
                assert "\n" not in msg and "the autopilot says: Offboard rejected" in msg, msg
                assert not v._streaming  # MAVSDK re-sends nothing
                await v.land()
            finally:
                await v.close()

        run(offboard())


def test_a_downlink_dropout_stops_the_stream_and_the_drone_holds() -> None:
    # telemetry lost, commands still heard: orbitscan stops its setpoints and asks for Hold
    with sitl(faults=(Fault(kind="drop-downlink", at_s=6.0, duration_s=3.0),)) as s:

        async def go() -> None:
            v = await MavlinkVehicle.connect(url(s))
            try:
                await v.takeoff(2.0)
                with pytest.raises(VehicleError, match="link lost"):
                    for _ in range(200):
                        await v.set_velocity(0.8, 0.0, 0.0, 0.0)
                        await v.sleep(0.1)
                assert not v._streaming
                p_lost = s.true_position_in_world
                for _ in range(50):  # the link comes back
                    await asyncio.sleep(0.1)
                    if not v._link_lost:
                        break
                assert s.mode == "HOLD"  # the Hold asked for blind arrived
                tel = await v.telemetry()
                assert np.linalg.norm(tel.velocity_in_world) < 0.3  # not flying its last setpoint
                assert np.linalg.norm((s.true_position_in_world - p_lost)[:2]) < 1.0
                await v.land()
                assert not (await v.telemetry()).armed
            finally:
                await v.close()

        run(go())


def test_a_pilot_mode_switch_stops_all_commands() -> None:
    # PX4 POSCTL from the remote; ArduPilot's GUIDED/LOITER as orbitscan's own modes are on
    # the recording fakes (test_mavlink_logic_safety.py), an autopilot RTL there too
    mode = seen = "POSCTL"  # MAVSDK names it as PX4 does
    with sitl(faults=(Fault(kind="mode-change", at_s=6.0, mode=mode),)) as s:

        async def go() -> None:
            v = await MavlinkVehicle.connect(url(s))
            try:
                await v.takeoff(2.0)
                with pytest.raises(VehicleError, match=f"took over \\(flight mode {seen}"):
                    for _ in range(200):
                        await v.set_velocity(0.5, 0.0, 0.0, 0.0)
                        await v.sleep(0.1)
                for call in (v.hold(), v.land()):  # never a mode switch over the pilot
                    with pytest.raises(VehicleError, match="took over"):
                        await call
                await asyncio.sleep(1.0)
                assert s.mode == mode  # still the mode the pilot (autopilot) chose
            finally:
                await v.close()

        run(go())

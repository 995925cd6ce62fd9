"""The MAVLink backend's safety logic on recording stand-ins for MAVSDK's plugins: what goes out
on a lost link, a stale setpoint, a pilot's take-over, a geofence breach, a 1 % battery."""

from __future__ import annotations

import asyncio
import math
import time
from types import SimpleNamespace as NS

import numpy as np
import pytest
from mavlink_fakes import flying, names, pv, velocities

from orbitscan.core.geofence import Geofence
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams

ZERO = (0.0, 0.0, 0.0, 0.0)


def lose_link(v) -> None:
    v._last_position_wall = time.monotonic() - 10.0


def test_a_1_percent_battery_reads_as_1_percent() -> None:
    v, _ = flying()
    for percent, frac in ((1.0, 0.01), (0.5, 0.005), (100.0, 1.0), (37.0, 0.37)):
        v._latest["battery"] = NS(remaining_percent=percent)
        assert asyncio.run(v.telemetry()).battery_frac == pytest.approx(frac)


def test_hold_and_land_are_sent_on_a_lost_link() -> None:
    v, sent = flying()

    async def go() -> None:
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        lose_link(v)
        await v.hold()  # the link check does not block it
        with pytest.raises(VehicleError, match="link lost"):
            await v.land()  # sent; waiting for the touch-down needs the link

    asyncio.run(go())
    assert names(sent)[-2:] == ["offboard.stop", "action.land"]


def test_a_zero_setpoint_goes_out_on_a_lost_link_and_a_motion_does_not() -> None:
    v, sent = flying()

    async def go() -> None:
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        lose_link(v)
        await v.set_velocity(0.0, 0.0, 0.0, 0.0)
        n = len(velocities(sent))
        with pytest.raises(VehicleError, match="link lost"):
            await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        assert set(velocities(sent)[n - 1 :]) == {ZERO}  # the motion never left
        assert names(sent)[-1] == "offboard.stop"  # and the stream stopped

    asyncio.run(go())


def test_send_stick_sends_its_zero_before_it_raises() -> None:
    v, sent = flying(MavlinkParams(link_timeout_s=0.3, watchdog_period_s=10.0))

    async def go() -> None:
        v._last_position_wall = time.monotonic()  # then no telemetry: lost after 0.3 s
        with pytest.raises(VehicleError, match="link lost"):
            await v.send_stick(1.0, 0.0, 0.0, 0.0, 2.0)

    asyncio.run(go())
    assert velocities(sent)[0] == (1.0, 0.0, 0.0, 0.0)
    assert velocities(sent)[-1] == ZERO
    assert names(sent)[-1] == "offboard.stop"  # and MAVSDK no longer re-sends it


def test_the_stream_stops_on_a_refused_setpoint() -> None:
    v, sent = flying()

    async def refuse() -> None:
        from mavsdk.asyncio import MavsdkError

        raise MavsdkError("COMMAND_DENIED: 'Command Denied'")

    async def go() -> None:
        v._offboard.start = refuse
        with pytest.raises(VehicleError, match="refused: COMMAND_DENIED"):
            await v.set_velocity(0.5, 0.0, 0.0, 0.0)

    asyncio.run(go())
    assert velocities(sent)[-1] == ZERO and names(sent)[-1] == "offboard.stop"


def test_the_watchdog_zeroes_a_stale_setpoint_and_stops_on_a_lost_link() -> None:
    p = MavlinkParams(setpoint_max_age_s=0.2, watchdog_period_s=0.02, link_timeout_s=0.6)
    v, sent = flying(p)

    async def go() -> None:
        watchdog = asyncio.ensure_future(v._watch_setpoints())
        v._last_position_wall = time.monotonic()
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        await asyncio.sleep(0.4)  # a slow await that is not the vehicle's sleep (a photo)
        assert velocities(sent)[-1] == ZERO and v.stale_setpoints == 1
        await v.set_velocity(0.5, 0.0, 0.0, 0.0)
        await asyncio.sleep(0.6)  # the telemetry stops (a downlink-only dropout)
        watchdog.cancel()

    asyncio.run(go())
    assert names(sent)[-1] == "offboard.stop" and velocities(sent)[-1] == ZERO
    assert not v._streaming


def test_a_pilot_take_over_stops_all_commands_and_switches_no_mode() -> None:
    v, sent = flying()

    async def go() -> None:
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        v._on_mode("OFFBOARD")
        v._on_mode("POSCTL")  # the pilot flips the mode switch
        await asyncio.sleep(0.05)  # the zero setpoint goes out at once
        n = len(sent)
        for call in (v.hold(), v.land(), v.set_velocity(0.2, 0.0, 0.0, 0.0)):
            with pytest.raises(VehicleError, match="took over"):
                await call
        assert len(sent) == n

    asyncio.run(go())
    assert velocities(sent)[-1] == ZERO
    assert "offboard.stop" not in names(sent) and "action.hold" not in names(sent)


def test_an_autopilot_rtl_is_a_take_over_too() -> None:
    v, _ = flying()
    v._on_mode("HOLD")  # after the take-off

    async def go() -> None:
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        v._on_mode("HOLD")  # still the mode before offboard: not a take-over
        assert v._modes.taken_over is None
        v._on_mode("OFFBOARD")
        v._on_mode("RETURN_TO_LAUNCH")
        with pytest.raises(VehicleError, match="RETURN_TO_LAUNCH"):
            await v.set_velocity(0.2, 0.0, 0.0, 0.0)

    asyncio.run(go())


def test_a_setpoint_leaving_the_fence_holds_and_raises() -> None:
    fence = Geofence(max_distance_m=10.0, max_speed_m_s=2.0, max_yaw_rate=math.radians(30))
    v, sent = flying(MavlinkParams(geofence=fence))
    v._home_in_world = np.zeros(3)

    async def go() -> None:
        await v.set_velocity(3.0, 0.0, 0.0, math.radians(90))  # clamped
        assert velocities(sent)[-1] == pytest.approx((2.0, 0.0, 0.0, -30.0))
        v._latest["pv"] = pv(n=9.5)  # facing north, 9.5 m out
        with pytest.raises(VehicleError, match="geofence") as err:
            await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        assert err.value.action == "geofence"

    asyncio.run(go())
    assert names(sent)[-1] == "offboard.stop"
    assert velocities(sent)[-1] == pytest.approx((2.0, 0.0, 0.0, -30.0))  # nothing more left


def test_take_off_above_the_ceiling_is_refused() -> None:
    v, sent = flying()
    v._latest["armed"] = v._latest["in_air"] = False
    with pytest.raises(VehicleError, match="ceiling of 120 m"):
        asyncio.run(v.takeoff(150.0))
    assert sent == []


def test_a_slow_offboard_start_does_not_age_the_new_setpoint() -> None:
    v, sent = flying(MavlinkParams(setpoint_max_age_s=0.2, watchdog_period_s=0.02))

    async def slow_start() -> None:
        await asyncio.sleep(0.3)  # ArduPilot's GUIDED switch, acknowledged late

    async def go() -> None:
        v._offboard.start = slow_start
        watchdog = asyncio.ensure_future(v._watch_setpoints())
        await v.set_velocity(0.5, 0.0, 0.0, 0.0)
        watchdog.cancel()

    asyncio.run(go())
    assert velocities(sent) == [(0.5, 0.0, 0.0, 0.0)] and v.stale_setpoints == 0


def test_ardupilot_takes_off_in_guided_without_a_false_take_over() -> None:
    v, _ = flying()
    v._modes.autopilot = "ardupilot"
    v._on_mode("STABILIZED")  # on the ground, the pilot's mode
    v._modes.commanding("TAKEOFF")
    for mode in ("STABILIZED", "OFFBOARD", "HOLD"):  # MAVSDK: GUIDED = OFFBOARD, LOITER = HOLD
        v._on_mode(mode)
    assert v._modes.taken_over is None
    v._on_mode("ALTCTL")  # AltHold from the remote
    assert v._modes.taken_over == "ALTCTL"

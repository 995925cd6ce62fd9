"""The MAVLink backend on the vehicle's clock, and a photo taken flying on the setpoint.

Logic tests on the recording fakes (mavlink_fakes.py); the same code flies the SITL in
tests/sitl/test_sitl_camera.py and benchmarks/sitl_fly.py."""

from __future__ import annotations

import asyncio
import time

import pytest
from mavlink_fakes import flying, velocities

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams

ZERO = (0.0, 0.0, 0.0, 0.0)


def test_telemetry_time_is_the_vehicles_boot_clock() -> None:
    v, _ = flying()
    v._pos_history.add(41.20, [0, 0, -5, 0, 0, 0])
    v._att_history.add(41.25, [0, 0, 0, 0])
    v._heard_wall = time.monotonic()
    assert asyncio.run(v.telemetry()).t_s == pytest.approx(41.25)  # the newest state's instant


def test_the_wait_clock_runs_on_for_a_moment_then_on_the_wall_once_the_link_is_lost() -> None:
    v, _ = flying(MavlinkParams(link_timeout_s=2.0))
    v._att_history.add(10.0, [0, 0, 0, 0])
    now = time.monotonic()
    v._heard_wall = now - 0.05  # the last sample 50 ms ago: carried on by the wall
    assert v._wait_clock_s() == pytest.approx(10.05, abs=0.02)
    v._heard_wall = now - 1.0  # a vehicle that stalls (a loaded SITL): its clock stops
    assert v._wait_clock_s() == pytest.approx(10.1, abs=0.02)
    v._heard_wall = now - 5.0  # link lost: the wall carries it, so that waits end
    assert v._wait_clock_s() == pytest.approx(10.1 + 3.0, abs=0.02)
    v._heard_wall = now  # never back in time
    assert v._wait_clock_s() >= 13.0


def test_a_photo_is_taken_flying_on_the_setpoint_within_its_hold() -> None:
    p = MavlinkParams(setpoint_max_age_s=0.2, watchdog_period_s=0.02, photo_hold_s=1.0)
    v, sent = flying(p)

    async def slow_photo(seconds: float) -> str:
        await asyncio.sleep(seconds)
        return "photo"

    async def go() -> None:
        watchdog = asyncio.ensure_future(v._watch_setpoints())
        v._last_position_wall = time.monotonic()
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        # a 0.5 s photo: longer than the setpoint's age, within the hold: the orbit flies on
        assert await v._flying_during("capture_photo", slow_photo(0.5), 1.0) == "photo"
        assert velocities(sent)[-1] == (1.0, 0.0, 0.0, 0.0) and v.stale_setpoints == 0
        # the same photo without the hold (the plain watchdog) stopped it: the behaviour before
        await asyncio.sleep(0.5)
        assert velocities(sent)[-1] == ZERO and v.stale_setpoints == 1
        # a photo longer than the hold: hover after it, the photo still comes
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        v._last_position_wall = time.monotonic()
        assert await v._flying_during("capture_photo", slow_photo(1.5), 1.0) == "photo"
        assert velocities(sent)[-1] == ZERO and v.stale_setpoints == 2
        watchdog.cancel()

    asyncio.run(go())


def test_a_photo_that_fails_stops_the_stream_first() -> None:
    v, sent = flying()

    async def failing() -> None:
        await asyncio.sleep(0.05)
        raise VehicleError("the camera answered: failed", action="capture_photo")

    async def go() -> None:
        v._last_position_wall = time.monotonic()
        await v.set_velocity(1.0, 0.0, 0.0, 0.0)
        with pytest.raises(VehicleError, match="failed"):
            await v._flying_during("capture_photo", failing(), 2.0)

    asyncio.run(go())
    assert velocities(sent)[-1] == ZERO and not v._streaming

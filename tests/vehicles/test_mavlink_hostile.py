"""The MAVLink backend's telemetry with NaN/inf values from the autopilot: a bad sample is
dropped (the last good one stays, a NaN position never refreshes the link), never a NaN
Telemetry."""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator
from types import SimpleNamespace as NS
from typing import Any

import numpy as np
import pytest

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

NAN, INF = math.nan, math.inf


def pv(n: float, e: float, d: float, vn: float = 0.0) -> Any:
    return NS(
        position=NS(north_m=n, east_m=e, down_m=d),
        velocity=NS(north_m_s=vn, east_m_s=0.0, down_m_s=0.0),
    )


def feed(vehicle: MavlinkVehicle, name: str, *values: Any) -> None:
    async def stream() -> AsyncIterator[Any]:
        for v in values:
            yield v

    asyncio.run(vehicle._follow(name, stream))


def test_nan_telemetry_keeps_the_last_good_values() -> None:
    v = MavlinkVehicle("udpin://127.0.0.1:1", MavlinkParams(link_timeout_s=60.0))
    v._system = object()
    feed(v, "pv", pv(1.0, 2.0, -3.0))
    feed(v, "attitude", NS(roll_deg=0.0, pitch_deg=0.0, yaw_deg=90.0))
    feed(v, "battery", NS(remaining_percent=80.0))
    good_wall = v._last_position_wall
    feed(v, "pv", pv(NAN, 2.0, -3.0), pv(1.0, INF, -3.0), pv(1.0, 2.0, -3.0, vn=NAN))
    feed(v, "attitude", NS(roll_deg=0.0, pitch_deg=NAN, yaw_deg=90.0))
    feed(v, "battery", NS(remaining_percent=NAN), NS(remaining_percent=INF))
    assert v._last_position_wall == good_wall  # a NaN position is no fresh position
    tel = asyncio.run(v.telemetry())
    assert np.allclose(tel.position_in_world, [2.0, 1.0, 3.0])
    assert all(math.isfinite(x) for x in (*tel.velocity_in_world, tel.pitch, tel.yaw))
    assert tel.battery_frac == pytest.approx(0.8)


def test_only_nan_positions_count_as_a_lost_link() -> None:
    v = MavlinkVehicle("udpin://127.0.0.1:1", MavlinkParams(link_timeout_s=0.5))
    v._system = object()
    feed(v, "pv", pv(NAN, NAN, NAN))
    assert "pv" not in v._latest
    with pytest.raises(VehicleError, match="link lost"):
        asyncio.run(v.telemetry())

"""Stand-ins for MAVSDK's plugins, for unit tests of the MAVLink backend's safety logic.

They record what the backend sends; the same behaviours are flown end to end over the SITL in
test_mavlink_safety.py.
"""

from __future__ import annotations

import time
from types import SimpleNamespace as NS
from typing import Any

from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle


class Recorder:
    def __init__(self, sent: list[tuple[Any, ...]], name: str) -> None:
        self.sent, self.name = sent, name

    def __getattr__(self, method: str) -> Any:
        async def call(*args: Any) -> None:
            self.sent.append((f"{self.name}.{method}", *args))

        return call


def pv(n: float = 0.0, e: float = 0.0, d: float = -5.0) -> Any:
    return NS(
        position=NS(north_m=n, east_m=e, down_m=d),
        velocity=NS(north_m_s=0.0, east_m_s=0.0, down_m_s=0.0),
    )


def flying(params: MavlinkParams | None = None) -> tuple[MavlinkVehicle, list[tuple[Any, ...]]]:
    """A MavlinkVehicle in the air at 5 m, facing north, with recording plugins."""
    v = MavlinkVehicle("udpin://127.0.0.1:1", params or MavlinkParams())
    sent: list[tuple[Any, ...]] = []
    v._system = object()
    v._offboard = Recorder(sent, "offboard")
    v._action = Recorder(sent, "action")
    v._latest.update(
        pv=pv(),
        attitude=NS(roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0),
        armed=True,
        in_air=True,
    )
    v._last_position_wall = time.monotonic()
    return v, sent


def names(sent: list[tuple[Any, ...]]) -> list[str]:
    return [s[0] for s in sent]


def velocities(sent: list[tuple[Any, ...]]) -> list[tuple[float, float, float, float]]:
    return [
        (s[1].forward_m_s, s[1].right_m_s, s[1].down_m_s, s[1].yawspeed_deg_s)
        for s in sent
        if s[0] == "offboard.set_velocity_body"
    ]

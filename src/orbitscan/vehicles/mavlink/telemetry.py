"""The latest MAVSDK telemetry samples (NED, degrees) as one orbitscan Telemetry (ENU, radians)."""

from __future__ import annotations

import math
from typing import Any

from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.telemetry import Telemetry
from orbitscan.vehicles.mavlink.convert import enu_from_ned

__all__ = ["height_m", "speed_m_s", "telemetry_from_samples"]


def height_m(latest: dict[str, Any]) -> float:
    """Height above home, m: the relative altitude when known, else -NED down."""
    pos = latest.get("position")
    if pos is not None and math.isfinite(pos.relative_altitude_m):
        return float(pos.relative_altitude_m)
    pv = latest["pv"]
    return float(-pv.position.down_m)


def speed_m_s(latest: dict[str, Any]) -> float:
    """Ground-frame speed, m/s."""
    v = latest["pv"].velocity
    return math.sqrt(v.north_m_s**2 + v.east_m_s**2 + v.down_m_s**2)


def telemetry_from_samples(
    latest: dict[str, Any], *, t_s: float, gimbal: tuple[float, float]
) -> Telemetry:
    """One Telemetry from the newest sample of each stream (``pv`` and ``attitude`` needed).

    Parameters
    ----------
    latest
        Stream name -> newest MAVSDK sample (``pv``, ``position``, ``attitude``, ``rates``,
        ``battery``, ``armed``, ``in_air``).
    t_s
        Time of the telemetry, s since the connection.
    gimbal
        Gimbal (pitch, yaw) relative to the vehicle, rad.
    """
    pv = latest["pv"]
    att = latest["attitude"]
    rates = latest.get("rates")
    battery = latest.get("battery")
    frac = 1.0
    if battery is not None and math.isfinite(battery.remaining_percent):
        # MAVSDK >= 2 reports 0..100 (MAVLink's battery_remaining, %); 1.0 is 1 %, not 100 %
        frac = battery.remaining_percent / 100.0
    yaw_rate = 0.0
    if rates is not None and math.isfinite(rates.yaw_rad_s):
        yaw_rate = -float(rates.yaw_rad_s)  # FRD z down -> FLU z up
    return Telemetry(
        t_s=t_s,
        position_in_world=enu_from_ned(pv.position.north_m, pv.position.east_m, pv.position.down_m),
        velocity_in_world=enu_from_ned(
            pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s
        ),
        yaw=yaw_from_heading_deg(float(att.yaw_deg)),
        pitch=math.radians(att.pitch_deg),  # FRD pitch: nose up positive, as in FLU
        roll=math.radians(att.roll_deg),  # right wing down positive in both
        yaw_rate=yaw_rate,
        gimbal_pitch=gimbal[0],
        gimbal_yaw=gimbal[1],
        height_agl_m=height_m(latest),
        battery_frac=float(min(max(frac, 0.0), 1.0)),
        armed=bool(latest.get("armed", False)),
        in_air=bool(latest.get("in_air", False)),
    )

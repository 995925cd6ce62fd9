"""The mission's geofence and motion limits, checked on every velocity setpoint before it leaves.

A real drone gets a fence around its take-off point: at most ``max_distance_m`` away
horizontally, between ``min_height_m`` and ``max_height_m`` above the take-off point (120 m is
the ceiling of the EU open category and the US Part 107 rule), no faster than
``max_speed_m_s`` and no faster a turn than ``max_yaw_rate``. :func:`fence_setpoint` clamps the
speed and the yaw rate, and calls a setpoint a breach when the drone is outside the fence, or
when flying the setpoint for ``lookahead_s`` would take it outside and the setpoint moves it
further out (near the edge, a setpoint along or back from it is allowed). Pure: the caller
holds and reports on a breach.

Frames: world ENU (m), body FLU (forward, left, up m/s), yaw counter-clockwise from east (rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["FenceDecision", "Geofence", "fence_setpoint", "fence_violation"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Geofence:
    """Where and how fast the drone may fly, relative to its take-off point."""

    max_distance_m: float = 300.0  # horizontal, from the take-off point (an orbit is ~10 m)
    max_height_m: float = 120.0  # above the take-off point: EU open category / FAA Part 107
    min_height_m: float = 1.0  # above the take-off point, once airborne (not while landing)
    max_speed_m_s: float = 5.0  # of the commanded velocity (PX4 MPC_XY_CRUISE default)
    max_yaw_rate: float = math.radians(60.0)  # rad/s of the commanded yaw rate
    lookahead_s: float = 1.0  # a setpoint flown this long must stay inside

    def __post_init__(self) -> None:
        for name in ("max_distance_m", "max_height_m", "max_speed_m_s", "max_yaw_rate"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"Geofence.{name} must be a finite number > 0, got {value!r}")
        if not (0 <= self.min_height_m < self.max_height_m):
            raise ValueError(
                f"Geofence.min_height_m must be in [0, max_height_m={self.max_height_m}), "
                f"got {self.min_height_m!r}"
            )
        if not (0 <= self.lookahead_s <= 10 and math.isfinite(self.lookahead_s)):
            raise ValueError(f"Geofence.lookahead_s must be in [0, 10] s, got {self.lookahead_s!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class FenceDecision:
    """A setpoint after the fence: the one to send, what was clamped, or why it is a breach."""

    forward_m_s: float
    left_m_s: float
    up_m_s: float
    yaw_rate_rad_s: float
    clamped: tuple[str, ...] = ()  # "speed", "yaw rate"
    breach: str | None = None  # a sentence when the setpoint must not leave: hold instead

    @property
    def setpoint(self) -> tuple[float, float, float, float]:
        return (self.forward_m_s, self.left_m_s, self.up_m_s, self.yaw_rate_rad_s)


def fence_violation(fence: Geofence, distance_m: float, height_m: float) -> str | None:
    """Why a point ``distance_m`` from take-off and ``height_m`` above it is outside, or None.

    >>> fence_violation(Geofence(), 10.0, 130.0)
    '130.0 m above take-off, above the ceiling of 120 m'
    >>> fence_violation(Geofence(), 10.0, 30.0) is None
    True
    """
    if not (math.isfinite(distance_m) and math.isfinite(height_m)):
        return f"position unknown (distance {distance_m}, height {height_m})"
    if distance_m > fence.max_distance_m:
        return f"{distance_m:.1f} m from take-off, beyond the fence of {fence.max_distance_m:g} m"
    if height_m > fence.max_height_m:
        return f"{height_m:.1f} m above take-off, above the ceiling of {fence.max_height_m:g} m"
    if height_m < fence.min_height_m:
        return f"{height_m:.1f} m above take-off, below the floor of {fence.min_height_m:g} m"
    return None


def fence_setpoint(
    fence: Geofence,
    setpoint: tuple[float, float, float, float],
    *,
    home_in_world: ArrayLike,
    position_in_world: ArrayLike,
    height_m: float,
    yaw: float,
) -> FenceDecision:
    """Clamp a body-velocity setpoint to the limits and check it against the fence.

    Parameters
    ----------
    fence
        The limits.
    setpoint
        (forward, left, up m/s, yaw rate rad/s CCW), FLU.
    home_in_world
        Take-off point, world ENU (m), shape (2,) or (3,).
    position_in_world
        The drone now, world ENU (m), shape (2,) or (3,).
    height_m
        The drone's height above the take-off point (m).
    yaw
        Heading, rad CCW from east.

    Examples
    --------
    >>> d = fence_setpoint(Geofence(max_speed_m_s=2.0), (4.0, 0.0, 0.0, 0.0),
    ...                    home_in_world=[0, 0], position_in_world=[0, 0], height_m=5.0, yaw=0.0)
    >>> d.setpoint, d.clamped, d.breach
    ((2.0, 0.0, 0.0, 0.0), ('speed',), None)
    """
    fwd, left, up, wz = (float(v) for v in setpoint)
    clamped: list[str] = []
    if not all(math.isfinite(v) for v in (fwd, left, up, wz)):
        return FenceDecision(
            forward_m_s=0.0, left_m_s=0.0, up_m_s=0.0, yaw_rate_rad_s=0.0,
            breach=f"setpoint not finite: {setpoint}",
        )  # fmt: skip
    speed = math.sqrt(fwd * fwd + left * left + up * up)
    if speed > fence.max_speed_m_s:
        k = fence.max_speed_m_s / speed
        fwd, left, up = fwd * k, left * k, up * k
        clamped.append("speed")
    if abs(wz) > fence.max_yaw_rate:
        wz = math.copysign(fence.max_yaw_rate, wz)
        clamped.append("yaw rate")
    home = np.asarray(home_in_world, float).reshape(-1)[:2]
    here = np.asarray(position_in_world, float).reshape(-1)[:2]
    c, s = math.cos(yaw), math.sin(yaw)
    v_xy = np.array([c * fwd - s * left, s * fwd + c * left])
    distance = float(np.linalg.norm(here - home))
    breach = fence_violation(fence, distance, float(height_m))
    if breach is None and fence.lookahead_s > 0:
        t = fence.lookahead_s
        ahead_d = float(np.linalg.norm(here + v_xy * t - home))
        ahead_h = float(height_m) + up * t
        ahead = fence_violation(fence, ahead_d, ahead_h)
        outward = (
            (ahead_d > fence.max_distance_m and ahead_d > distance)
            or (ahead_h > fence.max_height_m and up > 0)
            or (ahead_h < fence.min_height_m and up < 0)
        )
        if ahead is not None and outward:
            breach = f"the setpoint would leave the fence within {t:g} s ({ahead})"
    elif breach is not None:
        breach = f"outside the fence: {breach}"
    return FenceDecision(
        forward_m_s=fwd,
        left_m_s=left,
        up_m_s=up,
        yaw_rate_rad_s=wz,
        clamped=tuple(clamped),
        breach=breach,
    )

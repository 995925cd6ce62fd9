"""The vehicle's own motion over the analysis time (the mission's latency compensation)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angle
from orbitscan.core.telemetry import Telemetry
from orbitscan.vehicles.base import Vehicle

__all__ = ["odometry_since", "travel_during"]


async def travel_during(
    veh: Vehicle, start: Telemetry, duration_s: float, step_s: float = 0.1
) -> NDArray[np.float64] | None:
    """Wait ``duration_s`` on the vehicle clock and return the horizontal displacement (m,
    world) its reported velocity integrates to (trapezoids at ``step_s``); None when a
    velocity is not finite. Velocity is unbiased where position drifts (the simulator's
    position bias wanders ~5 cm in 3 s, more than a hovering drone moves in calm air)."""
    v_prev = np.asarray(start.velocity_in_world, float)[:2]
    t_prev = start.t_s
    total = np.zeros(2)
    ok = bool(np.isfinite(v_prev).all())
    left = duration_s
    while left > 1e-9:
        dt = min(step_s, left)
        await veh.sleep(dt)
        left -= dt
        tel = await veh.telemetry()
        v = np.asarray(tel.velocity_in_world, float)[:2]
        ok = ok and bool(np.isfinite(v).all())
        if ok:
            total += 0.5 * (v + v_prev) * max(tel.t_s - t_prev, 0.0)
        v_prev, t_prev = v, tel.t_s
    return total if ok else None


def odometry_since(
    then: Telemetry,
    now: Telemetry,
    max_speed_m_s: float = 10.0,
    travelled: NDArray[np.float64] | None = None,
    *,
    slack_m: float = 0.1,
) -> tuple[float, float, float] | None:
    """The vehicle's own motion from ``then`` to ``now`` (m forward, m left in the heading
    frame of ``then``; yaw rad counter-clockwise), for :class:`Observation`'s ``motion``.

    The displacement is ``travelled`` (m, world: the integrated velocity) when given, else the
    difference of the two positions. None when no time passed (the analysis took none: the
    difference would be the telemetry's noise alone), when the vehicle does not report a
    finite displacement or yaw, or when it moved more than ``max_speed_m_s`` times the time
    plus ``slack_m`` (a reset of its estimator, not a motion).
    """
    dt = now.t_s - then.t_s
    if dt < 1e-3:
        return None
    d = (
        np.asarray(travelled, float)[:2]
        if travelled is not None
        else np.asarray(now.position_in_world, float)[:2]
        - np.asarray(then.position_in_world, float)[:2]
    )
    dyaw = wrap_angle(float(now.yaw) - float(then.yaw))
    if not (np.isfinite(d).all() and math.isfinite(dyaw)):
        return None
    if float(np.hypot(*d)) > max_speed_m_s * dt + slack_m:
        return None
    c, s = math.cos(then.yaw), math.sin(then.yaw)
    return (float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1]), float(dyaw))

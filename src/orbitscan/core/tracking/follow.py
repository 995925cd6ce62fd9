"""Where the drone flies while it tracks: ``follow`` (fixed height, fixed speed, the gimbal does
the tracking: seed 003 §6) and ``standoff`` (a fixed horizontal distance behind the target).

Both return a horizontal world velocity (m/s) and a climb rate that holds the height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["FollowParams", "Mode", "follow_velocity", "smooth_velocity"]

Mode = Literal["follow", "standoff"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FollowParams:
    """The drone's path while tracking."""

    mode: Mode = "follow"
    speed_m_s: float = 8.0  # follow: the fixed cruise speed
    height_m: float = 30.0
    follow_distance_frac: float = 0.5  # follow: closest approach = this x height (ground m)
    standoff_m: float | None = None  # standoff: horizontal distance (default: the height)
    standoff_bearing: float = math.pi  # standoff: direction from the target, rel. to its heading
    max_speed_m_s: float = 15.0  # standoff may go faster than the cruise speed to keep up
    k_position: float = 0.6  # 1/s
    k_height: float = 0.8  # 1/s
    max_climb_m_s: float = 2.0
    # Velocity changes are spread at this acceleration: a hard acceleration tilts the
    # simulated body and shakes its yaw, which smears the target during the exposure.
    max_accel_m_s2: float = 2.0
    # ... and the acceleration itself changes at most this fast (an S-curve, not a step of
    # 2 m/s^2 at each new setpoint: a step in acceleration is a step in the body's tilt)
    max_jerk_m_s3: float = 6.0

    def __post_init__(self) -> None:
        if self.mode not in ("follow", "standoff"):
            raise ValueError(f"mode must be follow or standoff, got {self.mode!r}")
        if not (math.isfinite(self.speed_m_s) and 0.5 <= self.speed_m_s <= 16):
            raise ValueError(f"speed_m_s must be in [0.5, 16] m/s, got {self.speed_m_s}")
        if not (math.isfinite(self.height_m) and 5 <= self.height_m <= 120):
            raise ValueError(f"height_m must be in [5, 120] m, got {self.height_m}")
        if self.standoff_m is not None and not 0 <= self.standoff_m <= 200:
            raise ValueError(f"standoff_m must be in [0, 200] m, got {self.standoff_m}")
        for name in (
            "follow_distance_frac",
            "max_speed_m_s",
            "k_position",
            "k_height",
            "max_climb_m_s",
            "max_accel_m_s2",
            "max_jerk_m_s3",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def _clip_norm(v: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def follow_velocity(
    drone_in_world: NDArray[np.float64],
    height_agl_m: float,
    target_in_world: NDArray[np.float64],
    target_velocity_in_world: NDArray[np.float64],
    params: FollowParams,
) -> tuple[NDArray[np.float64], float]:
    """World velocity (2,) and climb rate (m/s) for one step.

    ``follow`` flies straight at the target at the fixed speed until it is
    ``follow_distance_frac x height`` away (ground distance), then keeps that distance riding
    along (never faster than the fixed speed, nor faster than it can brake at
    ``max_accel_m_s2`` before that distance: it must not overfly a car that stops); ``standoff`` holds the point ``standoff_m`` from
    the target at ``standoff_bearing`` from its heading, with the target's velocity fed forward.

    >>> v, up = follow_velocity(np.zeros(3), 30.0, np.array([100.0, 0.0]), np.zeros(2),
    ...                         FollowParams(speed_m_s=8.0))
    >>> np.round(v, 6).tolist(), up
    ([8.0, 0.0], 0.0)
    """
    p = params
    climb = max(-p.max_climb_m_s, min(p.max_climb_m_s, p.k_height * (p.height_m - height_agl_m)))
    d = np.asarray(target_in_world, float)[:2] - np.asarray(drone_in_world, float)[:2]
    vt = np.asarray(target_velocity_in_world, float)[:2]
    dist = float(np.linalg.norm(d))
    if p.mode == "follow":
        keep = p.follow_distance_frac * p.height_m
        if dist < 1e-6:
            return np.zeros(2), climb
        along = d / dist
        gap = dist - keep
        closing = p.k_position * gap
        if gap > 0:  # never faster than it can brake at max_accel before the follow distance
            closing = min(closing, math.sqrt(2.0 * p.max_accel_m_s2 * gap))
        v = along * (max(float(vt @ along), 0.0) + closing)
        return _clip_norm(v, p.speed_m_s), climb
    standoff = p.height_m if p.standoff_m is None else p.standoff_m
    speed = float(np.linalg.norm(vt))
    heading = math.atan2(vt[1], vt[0]) if speed > 0.5 else math.atan2(-d[1], -d[0]) + math.pi
    b = heading + p.standoff_bearing
    goal = np.asarray(target_in_world, float)[:2] + standoff * np.array([math.cos(b), math.sin(b)])
    err = goal - np.asarray(drone_in_world, float)[:2]
    return _clip_norm(vt + p.k_position * err, p.max_speed_m_s), climb


def _speed_to_stop(accel: float, jerk: float, dt: float) -> float:
    """Speed (m/s) still gained while ``accel`` falls to zero in steps of ``jerk x dt``."""
    n = math.ceil(accel / (jerk * dt) - 1e-9)
    return sum(max(accel - k * jerk * dt, 0.0) * dt for k in range(1, n + 1))


def smooth_velocity(
    previous: NDArray[np.float64],
    previous_accel: NDArray[np.float64],
    wanted: NDArray[np.float64],
    dt_s: float,
    params: FollowParams,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The velocity setpoint (2,) one step of ``dt_s`` along an S-curve towards ``wanted``,
    and its acceleration (2,): at most ``max_accel_m_s2``, changing by at most
    ``max_jerk_m_s3 x dt`` a step (twice that on the step that lands on ``wanted``), and
    reduced in time to reach ``wanted`` without overshoot.

    >>> p = FollowParams(max_accel_m_s2=2.0, max_jerk_m_s3=6.0)
    >>> v, a = np.zeros(2), np.zeros(2)
    >>> for _ in range(100):
    ...     v, a = smooth_velocity(v, a, np.array([4.0, 0.0]), 0.05, p)
    >>> np.round(v, 3).tolist(), np.round(a, 3).tolist()
    ([4.0, 0.0], [0.0, 0.0])
    >>> v, a = smooth_velocity(np.zeros(2), np.zeros(2), np.array([4.0, 0.0]), 0.05, p)
    >>> round(float(a[0]), 3)  # the first step: the jerk limit, not the acceleration limit
    0.3
    """
    v0 = np.asarray(previous, float)
    a0 = np.asarray(previous_accel, float)
    target = np.asarray(wanted, float)
    dt = max(float(dt_s), 1e-6)
    j, a_max = params.max_jerk_m_s3, params.max_accel_m_s2
    err = target - v0
    gap = float(np.linalg.norm(err))
    if gap <= 2.0 * j * dt * dt:  # within two jerk steps: land on it
        return target.copy(), np.zeros(2)
    u = err / gap
    a_along = float(a0 @ u)
    # more acceleration, the same, or less: the largest that can still stop at ``wanted``
    mag = max(0.0, a_along - j * dt)
    for candidate in (min(a_max, a_along + j * dt), min(a_max, a_along)):
        if candidate >= 0 and candidate * dt + _speed_to_stop(candidate, j, dt) <= gap:
            mag = candidate
            break
    a = a0 + _clip_norm(u * mag - a0, j * dt)
    v = v0 + a * dt
    if float((target - v) @ err) <= 0.0:  # reached it within this step
        return target.copy(), np.zeros(2)
    return v, a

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

__all__ = ["FollowParams", "Mode", "follow_velocity", "limit_acceleration"]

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


def limit_acceleration(
    previous: NDArray[np.float64], wanted: NDArray[np.float64], dt_s: float, max_accel_m_s2: float
) -> NDArray[np.float64]:
    """``wanted`` velocity, moved from ``previous`` by at most ``max_accel x dt``.

    >>> np.round(limit_acceleration(np.zeros(2), np.array([3.0, 4.0]), 0.5, 2.0), 9).tolist()
    [0.6, 0.8]
    """
    step = np.asarray(wanted, float) - np.asarray(previous, float)
    return np.asarray(previous, float) + _clip_norm(step, max_accel_m_s2 * max(dt_s, 0.0))

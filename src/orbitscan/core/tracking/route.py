"""A ground vehicle's route: straight runs and arcs at set speeds, and its state at any time.

The route is built from legs (:class:`Straight`, :class:`Arc`); the car enters each leg at the
speed it left the previous one and changes to the leg's speed at a bounded acceleration. Angles
are ENU radians (counter-clockwise from east); an arc's ``turn`` is positive to the left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["Arc", "DriveRoute", "Straight", "TargetState", "route_state", "sample_route"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Straight:
    """A straight run of ``length_m`` driven at ``speed_m_s``."""

    length_m: float
    speed_m_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise ValueError(f"length_m must be > 0, got {self.length_m}")
        _check_speed(self.speed_m_s)


@dataclass(frozen=True, kw_only=True, slots=True)
class Arc:
    """A turn by ``turn`` rad (positive left) on a circle of ``radius_m`` at ``speed_m_s``.

    A 90-degree turn is ``turn = ±pi/2``, a U-turn ``±pi``."""

    turn: float
    radius_m: float
    speed_m_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.turn) and 0 < abs(self.turn) <= 2 * math.pi):
            raise ValueError(f"turn must be in (0, 2 pi] rad in magnitude, got {self.turn}")
        if not (math.isfinite(self.radius_m) and self.radius_m >= 2.0):
            raise ValueError(
                f"radius_m must be >= 2 m (a car's turning circle), got {self.radius_m}"
            )
        _check_speed(self.speed_m_s)

    @property
    def length_m(self) -> float:
        return abs(self.turn) * self.radius_m


def _check_speed(v: float) -> None:
    if not (math.isfinite(v) and 0 < v <= 40):
        raise ValueError(f"speed_m_s must be in (0, 40] m/s, got {v}")


Leg = Straight | Arc


@dataclass(frozen=True, kw_only=True, slots=True)
class TargetState:
    """The car at one instant: centre on the ground (m, ENU), heading (rad), speed, turn rate."""

    t_s: float
    position_in_world: NDArray[np.float64]  # (2,) x, y
    heading: float
    speed_m_s: float
    yaw_rate: float  # rad/s, counter-clockwise
    leg: int  # index of the leg being driven (len(legs) after the end: stopped)


@dataclass(frozen=True, kw_only=True, slots=True)
class DriveRoute:
    """A route: start point and heading, the legs, and the acceleration between speeds.

    Examples
    --------
    >>> r = DriveRoute(start_in_world=(0.0, 0.0), heading=0.0, start_speed_m_s=10.0,
    ...                legs=(Straight(length_m=50.0, speed_m_s=10.0),))
    >>> s = route_state(r, 2.0)
    >>> [round(float(x), 3) for x in s.position_in_world], round(r.duration_s, 3)
    ([20.0, 0.0], 5.0)
    """

    name: str = "route"
    start_in_world: tuple[float, float]
    heading: float
    start_speed_m_s: float
    legs: tuple[Leg, ...]
    accel_m_s2: float = 2.0  # a car's gentle acceleration and braking
    _table: tuple[_LegTiming, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.legs:
            raise ValueError("a route needs at least one leg")
        if not all(math.isfinite(float(x)) for x in (*self.start_in_world, self.heading)):
            raise ValueError("start and heading must be finite")
        _check_speed(self.start_speed_m_s)
        if not (math.isfinite(self.accel_m_s2) and 0.2 <= self.accel_m_s2 <= 10):
            raise ValueError(f"accel_m_s2 must be in [0.2, 10], got {self.accel_m_s2}")
        object.__setattr__(self, "_table", tuple(_leg_table(self)))

    @property
    def duration_s(self) -> float:
        return float(self._table[-1].t_end)

    @property
    def length_m(self) -> float:
        return float(sum(leg.length_m for leg in self.legs))


@dataclass(frozen=True, slots=True)
class _LegTiming:
    t0: float
    t_end: float
    v0: float
    v1: float  # the speed reached (may fall short of the leg's speed on a short leg)
    t_acc: float
    accel: float  # signed
    p0: tuple[float, float]
    heading0: float


def _leg_table(route: DriveRoute) -> list[_LegTiming]:
    out = []
    t, v = 0.0, route.start_speed_m_s
    p, h = (float(route.start_in_world[0]), float(route.start_in_world[1])), float(route.heading)
    for leg in route.legs:
        target, length = leg.speed_m_s, leg.length_m
        a = math.copysign(route.accel_m_s2, target - v) if target != v else 0.0
        t_acc = abs(target - v) / route.accel_m_s2
        s_acc = 0.5 * (v + target) * t_acc
        if s_acc > length:  # the leg ends before the new speed is reached
            v1 = math.sqrt(max(v * v + 2 * a * length, 0.01))
            t_acc = abs(v1 - v) / route.accel_m_s2
            duration = t_acc
        else:
            v1 = target
            duration = t_acc + (length - s_acc) / target
        out.append(_LegTiming(t, t + duration, v, v1, t_acc, a, p, h))
        p, h = _leg_point(leg, p, h, length)
        t, v = t + duration, v1
    return out


def _leg_point(
    leg: Leg, p0: tuple[float, float], h0: float, s: float
) -> tuple[tuple[float, float], float]:
    """Position and heading ``s`` metres into ``leg`` entered at ``p0`` with heading ``h0``."""
    if isinstance(leg, Straight):
        return (p0[0] + s * math.cos(h0), p0[1] + s * math.sin(h0)), h0
    sign = 1.0 if leg.turn > 0 else -1.0
    r = leg.radius_m
    dh = sign * s / r
    # centre of the turn, left (or right) of the entry heading
    cx, cy = p0[0] - sign * r * math.sin(h0), p0[1] + sign * r * math.cos(h0)
    h = h0 + dh
    return (cx + sign * r * math.sin(h), cy - sign * r * math.cos(h)), h


def route_state(route: DriveRoute, t_s: float) -> TargetState:
    """Where the car is at time ``t_s`` (s from the start); before 0 it waits at the start,
    after the end it stands at the end (speed 0)."""
    table = route._table
    t = max(0.0, float(t_s))
    if t >= table[-1].t_end:
        last = table[-1]
        p, h = _leg_point(route.legs[-1], last.p0, last.heading0, route.legs[-1].length_m)
        return TargetState(
            t_s=t_s,
            position_in_world=np.array(p),
            heading=h,
            speed_m_s=0.0,
            yaw_rate=0.0,
            leg=len(route.legs),
        )
    i = next(k for k, row in enumerate(table) if t < row.t_end)
    row, leg = table[i], route.legs[i]
    tau = t - row.t0
    if tau < row.t_acc:
        s = row.v0 * tau + 0.5 * row.accel * tau * tau
        v = row.v0 + row.accel * tau
    else:
        s_acc = 0.5 * (row.v0 + row.v1) * row.t_acc
        s = s_acc + row.v1 * (tau - row.t_acc)
        v = row.v1
    p, h = _leg_point(leg, row.p0, row.heading0, min(s, leg.length_m))
    rate = 0.0 if isinstance(leg, Straight) else math.copysign(v / leg.radius_m, leg.turn)
    return TargetState(
        t_s=t_s, position_in_world=np.array(p), heading=h, speed_m_s=v, yaw_rate=rate, leg=i
    )


def sample_route(route: DriveRoute, dt_s: float = 0.1) -> NDArray[np.float64]:
    """(N, 2) positions of the route every ``dt_s`` seconds from start to end."""
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    ts = np.arange(0.0, route.duration_s + 1e-9, dt_s)
    return np.array([route_state(route, float(t)).position_in_world for t in ts])

"""What a route costs: the photos it takes, distance, flight time, battery use and where to split
it when one battery is not enough."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbitscan.core.camera import CameraSpec
from orbitscan.core.planning.route import Route

__all__ = [
    "BudgetParams",
    "FlightBudget",
    "PhotoShot",
    "Sortie",
    "SortiePlan",
    "battery_capacity_wh",
    "estimate_flight",
    "home_of",
    "plan_sorties",
    "route_photos",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotoShot:
    """One photo a route takes: camera position (ENU m), drone yaw and gimbal pitch (rad; None
    when the route leaves them to the autopilot), and the index of the waypoint it belongs to
    (distance-triggered photos carry the index of the leg's start waypoint)."""

    position_in_world: tuple[float, float, float]
    yaw: float | None
    gimbal_pitch: float | None
    waypoint_index: int


def route_photos(route: Route) -> tuple[PhotoShot, ...]:
    """Every photo of a route: waypoints with ``take_photo`` plus the distance-triggered photos
    (one at each trigger start, then one every ``trigger_distance_m`` metres of path until a
    waypoint sets it to 0)."""
    shots: list[PhotoShot] = []
    spacing = 0.0
    carried = 0.0  # path length since the last distance-triggered photo
    yaw: float | None = None
    pitch: float | None = None
    wps = route.waypoints
    for i, w in enumerate(wps):
        if w.yaw is not None:
            yaw = w.yaw
        if w.gimbal_pitch is not None:
            pitch = w.gimbal_pitch
        if i > 0 and spacing > 0:
            a, b = wps[i - 1].xyz, w.xyz
            seg = float(np.linalg.norm(b - a))
            s = spacing - carried
            while s <= seg + 1e-9:
                p = a + (b - a) * (s / seg) if seg > 0 else b
                shots.append(PhotoShot(position_in_world=tuple(p), yaw=yaw, gimbal_pitch=pitch,
                                       waypoint_index=i - 1))  # fmt: skip
                s += spacing
            carried = seg - (s - spacing)
        if w.trigger_distance_m is not None:
            if w.trigger_distance_m > 0 and spacing == 0:
                shots.append(PhotoShot(position_in_world=w.position_in_world, yaw=yaw,
                                       gimbal_pitch=pitch, waypoint_index=i))  # fmt: skip
                carried = 0.0
            spacing = w.trigger_distance_m
        if w.take_photo:
            shots.append(PhotoShot(position_in_world=w.position_in_world, yaw=yaw,
                                   gimbal_pitch=pitch, waypoint_index=i))  # fmt: skip
    return tuple(shots)


def home_of(route: Route) -> tuple[float, float, float]:
    """Where the drone takes off and lands: on the ground below the first waypoint (ENU m)."""
    if not route.waypoints:
        return (0.0, 0.0, 0.0)
    x, y, _ = route.waypoints[0].position_in_world
    return (x, y, 0.0)


@dataclass(frozen=True, kw_only=True, slots=True)
class BudgetParams:
    """Flight-time model: straight legs at cruise speed, vertical climb and descent, a stop per
    waypoint photo, and a battery reserve."""

    climb_m_s: float = 3.0  # typical multirotor ascent limit
    descent_m_s: float = 2.0
    photo_stop_s: float = 1.5  # slow down, settle, shoot, for waypoint photos
    turn_s: float = 1.0  # per waypoint: decelerate and turn
    reserve: float = 0.2  # keep 20 % of the battery for the way home and surprises
    forward_power_factor: float = 1.1  # forward flight draws about hover power, slightly more
    # per sortie of a marker orbit: back above the take-off spot, gimbal, markers found (the
    # simulator's default scene: 12-16 s from take-off to the first photo)
    setup_s: float = 15.0

    def __post_init__(self) -> None:
        # `not (x > 0)` / `not (x >= 0)` with isfinite: NaN and infinities are refused too
        for name in ("climb_m_s", "descent_m_s", "forward_power_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        for name in ("photo_stop_s", "turn_s", "setup_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        if not 0.0 <= self.reserve < 1.0:
            raise ValueError(f"reserve must be a fraction in [0, 1), got {self.reserve}")


@dataclass(frozen=True, kw_only=True, slots=True)
class FlightBudget:
    """Estimate for one route. ``split_after`` is the last waypoint index one battery reaches
    and still returns home with the reserve (None when one battery flies it all);
    ``split_points`` lists that for every battery change, ``batteries`` counts the sorties."""

    distance_m: float
    time_s: float
    photos: int
    energy_wh: float
    battery_fraction: float  # of one full battery, reserve not included
    batteries: int
    one_battery: bool
    split_after: int | None
    warning: str
    split_points: tuple[int, ...] = ()  # last waypoint of every sortie but the final one


def _leg_time(a: np.ndarray, b: np.ndarray, speed: float, params: BudgetParams) -> float:
    horizontal = float(np.hypot(*(b[:2] - a[:2])))
    dz = float(b[2] - a[2])
    vertical = dz / params.climb_m_s if dz > 0 else -dz / params.descent_m_s
    return max(horizontal / speed, vertical)


def estimate_flight(
    route: Route, spec: CameraSpec, params: BudgetParams | None = None
) -> FlightBudget:
    """Flight time, distance, photo count and battery use of a route flown by the drone of
    ``spec`` (its cruise speed, hover power and battery), from take-off below the first waypoint
    back to landing there.

    >>> from orbitscan.io.cameras import find_camera
    >>> from orbitscan.core.planning.route import Route, Waypoint
    >>> r = Route(waypoints=(Waypoint(position_in_world=(0, 0, 30)),
    ...                      Waypoint(position_in_world=(100, 0, 30))))
    >>> b = estimate_flight(r, find_camera("phantom4"))
    >>> round(b.distance_m), b.one_battery
    (234, True)
    """
    p = params or BudgetParams()
    home = np.array(home_of(route))
    pts = [home, *[w.xyz for w in route.waypoints], home]
    cruise = spec.cruise_speed_m_s
    photos = route_photos(route)
    waypoint_photos = {
        s.waypoint_index for s in photos if route.waypoints[s.waypoint_index].take_photo
    }
    t = 0.0
    for i in range(1, len(pts)):
        speed = cruise
        if 1 <= i <= len(route.waypoints):
            w = route.waypoints[i - 1]
            speed = min(w.speed_m_s or cruise, spec.max_speed_m_s)
        t += _leg_time(pts[i - 1], pts[i], speed, p)
        if 1 <= i <= len(route.waypoints):
            w = route.waypoints[i - 1]
            t += w.hold_s + p.turn_s + (p.photo_stop_s if (i - 1) in waypoint_photos else 0.0)
    distance = float(sum(np.linalg.norm(pts[i] - pts[i - 1]) for i in range(1, len(pts))))
    power = spec.hover_power_w * p.forward_power_factor
    energy = power * t / 3600.0
    capacity_wh = battery_capacity_wh(spec)
    usable_wh = capacity_wh * (1.0 - p.reserve)
    fraction = energy / capacity_wh
    one = energy <= usable_wh
    warning = ""
    splits: list[int] = []
    if not one:
        splits, unreachable = _sorties(route, home, cruise, spec.max_speed_m_s, waypoint_photos,
                                       p, usable_wh * 3600.0 / power)  # fmt: skip
        if unreachable is not None:
            where = f"waypoint {unreachable} is too far to reach and come back on one battery"
        else:
            where = "land and swap after waypoint " + ", ".join(str(i) for i in splits)
            where += f" of {len(route.waypoints)}"
        warning = (
            f"one battery is not enough: {energy:.1f} Wh needed, {usable_wh:.1f} Wh usable "
            f"({p.reserve:.0%} reserve); {where}"
        )
    return FlightBudget(
        distance_m=distance,
        time_s=t,
        photos=len(photos),
        energy_wh=energy,
        battery_fraction=fraction,
        batteries=len(splits) + 1 if not one else 1,
        one_battery=one,
        split_after=splits[0] if splits else None,
        split_points=tuple(splits),
        warning=warning,
    )


def _sorties(
    route: Route,
    home: np.ndarray,
    cruise: float,
    max_speed: float,
    waypoint_photos: set[int],
    p: BudgetParams,
    budget_s: float,
) -> tuple[list[int], int | None]:
    """Greedy battery changes: each sortie flies from home to its first waypoint, on as far as
    it can while still getting home within ``budget_s``, and back. Returns the last waypoint of
    each sortie but the final one, and the first waypoint no sortie can reach (or None)."""
    wps = route.waypoints
    stop = [w.hold_s + p.turn_s + (p.photo_stop_s if i in waypoint_photos else 0.0)
            for i, w in enumerate(wps)]  # fmt: skip
    leg = [0.0] + [
        _leg_time(wps[i - 1].xyz, wps[i].xyz, min(wps[i].speed_m_s or cruise, max_speed), p)
        for i in range(1, len(wps))
    ]
    splits: list[int] = []
    start = 0
    while start < len(wps):
        t = _leg_time(home, wps[start].xyz, cruise, p) + stop[start]
        if t + _leg_time(wps[start].xyz, home, cruise, p) > budget_s:
            return splits, start
        i = start
        while i + 1 < len(wps):
            t_next = t + leg[i + 1] + stop[i + 1]
            if t_next + _leg_time(wps[i + 1].xyz, home, cruise, p) > budget_s:
                break
            t, i = t_next, i + 1
        if i == len(wps) - 1:
            break
        splits.append(i)
        start = i + 1
    return splits, None


def battery_capacity_wh(spec: CameraSpec) -> float:
    """One battery's energy (Wh): the rated flight time at hover power, or the battery's rating
    when that is less."""
    capacity_wh = spec.hover_power_w * spec.battery_min * 60.0 / 3600.0
    if spec.battery_wh > 0:
        capacity_wh = min(capacity_wh, spec.battery_wh)
    return capacity_wh


@dataclass(frozen=True, kw_only=True, slots=True)
class Sortie:
    """One battery's part of a photo job: photos ``first_photo``..``last_photo`` (1-based, of
    the job), ending at ``ends_at_deg`` of heading into its level's round."""

    number: int
    first_photo: int
    last_photo: int
    level: int
    ends_at_deg: float
    time_s: float
    battery_left: float  # charge at the landing (fraction of a full battery)


@dataclass(frozen=True, kw_only=True, slots=True)
class SortiePlan:
    """How many batteries a photo job takes and where each sortie ends."""

    batteries: int
    photos: int
    time_s: float  # flight time of all sorties
    energy_wh: float
    usable_wh: float  # per battery, above the reserve
    sorties: tuple[Sortie, ...]
    warning: str = ""

    def describe(self) -> str:
        """One line: ``2 batteries for 150 photos: sortie 1 ends after photo 96 (level 2 at
        216 deg), sortie 2 ...``."""
        head = (
            f"{self.batteries} batter{'y' if self.batteries == 1 else 'ies'} for "
            f"{self.photos} photos ({self.time_s / 60.0:.1f} min of flight, "
            f"{self.energy_wh:.1f} Wh, {self.usable_wh:.1f} Wh usable per battery)"
        )
        if self.batteries == 1 and self.sorties:
            tail = f"; {self.warning}" if self.warning else ""
            return f"{head}; lands with {self.sorties[0].battery_left:.0%} left{tail}"
        parts = [
            f"sortie {s.number} photos {s.first_photo}-{s.last_photo}, ends at level {s.level} "
            f"{s.ends_at_deg:.0f} deg ({s.battery_left:.0%} left)"
            for s in self.sorties
        ]
        return head + ": " + "; ".join(parts) + (f"; {self.warning}" if self.warning else "")


def _check_job(
    photos_per_level: int,
    levels: int,
    photo_period_s: float,
    overhead_s: float,
    reserve: float,
    charge: float,
    first_photo: int,
) -> None:
    """Refuse a photo job :func:`plan_sorties` cannot plan (ValueError naming the field)."""
    for name, v in (("photo_period_s", photo_period_s), ("overhead_s", overhead_s)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 s, got {v}")
    if photos_per_level < 1 or levels < 1:
        raise ValueError("photos_per_level and levels must be >= 1")
    if not 1 <= first_photo <= photos_per_level * levels + 1:
        raise ValueError(
            f"first_photo must be in 1..{photos_per_level * levels + 1}, got {first_photo}"
        )
    if not (0 <= reserve < 1 and 0 < charge <= 1):
        raise ValueError(f"reserve must be in [0, 1) and charge in (0, 1], got {reserve}, {charge}")


def plan_sorties(
    *,
    photos_per_level: int,
    levels: int,
    photo_period_s: float,
    round_deg: float,
    spec: CameraSpec,
    reserve: float,
    overhead_s: float,
    climb_s: float = 0.0,
    charge: float = 1.0,
    first_photo: int = 1,
    params: BudgetParams | None = None,
) -> SortiePlan:
    """Split a photo job (``levels`` rounds of ``photos_per_level`` photos, one every
    ``photo_period_s``, each round ``round_deg`` of heading) into battery sorties, greedily.

    Each sortie spends ``overhead_s`` (take-off, the way to the start of its part, finding the
    markers, landing) and lands when the next photo would take it below ``reserve``; ``climb_s``
    is spent between levels. The first battery starts at ``charge`` (1: full). A job resumed
    part way starts at photo ``first_photo`` of it (the plan then counts what is left, the
    sorties' photo numbers the job's). Power is hover
    power times ``params.forward_power_factor``; the battery is :func:`battery_capacity_wh`.

    >>> from orbitscan.io.cameras import find_camera
    >>> p = plan_sorties(photos_per_level=50, levels=1, photo_period_s=2.06, round_deg=370.0,
    ...                  spec=find_camera("phantom4"), reserve=0.2, overhead_s=40.0)
    >>> p.batteries, p.sorties[0].last_photo
    (1, 50)
    >>> p = plan_sorties(photos_per_level=50, levels=1, photo_period_s=2.06, round_deg=370.0,
    ...                  spec=find_camera("phantom4"), reserve=0.2, overhead_s=40.0, charge=0.25)
    >>> p.batteries, p.sorties[0].last_photo < 50
    (2, True)
    >>> p = plan_sorties(photos_per_level=50, levels=1, photo_period_s=2.06, round_deg=370.0,
    ...                  spec=find_camera("phantom4"), reserve=0.2, overhead_s=40.0, first_photo=37)
    >>> p.batteries, p.photos, p.sorties[0].first_photo
    (1, 14, 37)
    """
    p = params or BudgetParams()
    _check_job(photos_per_level, levels, photo_period_s, overhead_s, reserve, charge, first_photo)
    capacity = battery_capacity_wh(spec)
    power_w = spec.hover_power_w * p.forward_power_factor
    usable_s = capacity * (1.0 - reserve) * 3600.0 / power_w  # a full battery, to the reserve
    total = photos_per_level * levels
    step_deg = round_deg / max(photos_per_level - 1, 1)
    sorties: list[Sortie] = []
    photo, charge_now, flown = first_photo, charge, 0.0
    while photo <= total and len(sorties) < total:
        budget = (charge_now - reserve) * capacity * 3600.0 / power_w
        t = overhead_s
        first = photo
        while photo <= total:
            new_level = photo > 1 and (photo - 1) % photos_per_level == 0
            extra = photo_period_s + (climb_s if new_level else 0.0)
            if t + extra > budget and photo > first:
                break
            if t + extra > budget and charge_now < 1.0:
                break  # not even one photo on what is left: start on a fresh battery
            t += extra
            photo += 1
        last = photo - 1
        if last >= first:
            level = (last - 1) // photos_per_level + 1
            in_level = (last - 1) % photos_per_level
            left = charge_now - t * power_w / 3600.0 / capacity
            sorties.append(
                Sortie(
                    number=len(sorties) + 1,
                    first_photo=first,
                    last_photo=last,
                    level=level,
                    ends_at_deg=in_level * step_deg,
                    time_s=t,
                    battery_left=left,
                )
            )
            flown += t
        charge_now = 1.0
    warning = ""
    if usable_s < overhead_s + photo_period_s:
        warning = f"one battery does not reach one photo ({usable_s:.0f} s usable)"
    elif charge < 1.0 and (not sorties or sorties[0].battery_left > charge):
        warning = f"the battery at {charge:.0%} does not reach one photo: change it first"
    return SortiePlan(
        batteries=len(sorties),
        photos=total - first_photo + 1,
        time_s=flown,
        energy_wh=flown * power_w / 3600.0,
        usable_wh=capacity * (1.0 - reserve),
        sorties=tuple(sorties),
        warning=warning,
    )

"""Route files of a ground vehicle (TOML): straight runs, turns, U-turns and speed changes.

A file gives the start point (ENU metres), the compass heading there, the start speed, and a
list of ``[[leg]]`` tables, each either ``straight_m = L`` or ``turn = "left" | "right"`` (with
``angle_deg``, default 90, 180 for a U-turn, and ``radius_m``, default 8); any leg may set a new
``speed_m_s`` (default: the previous one's), reached at ``accel_m_s2``::

    name = "block"
    start = [15.0, -10.0]
    heading_deg = 90.0
    speed_m_s = 8.0

    [[leg]]
    straight_m = 50.0
    speed_m_s = 12.0

    [[leg]]
    turn = "left"
    radius_m = 8.0

Shipped routes (``orbitscan/data/routes/*.toml``) are found by name.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.tracking.route import Arc, DriveRoute, Leg, Straight

__all__ = ["load_route", "parse_route", "route_names"]

_MIN_LENGTH_M = 20.0  # a shorter route is no tracking task
_MIN_DURATION_S = 3.0
_TOP_KEYS = {"name", "start", "heading_deg", "speed_m_s", "accel_m_s2", "leg"}
_LEG_KEYS = {"straight_m", "turn", "angle_deg", "radius_m", "speed_m_s"}


def _routes_dir() -> Path:
    return Path(str(resources.files("orbitscan.data"))) / "routes"


def route_names() -> list[str]:
    """Names of the shipped routes."""
    return sorted(p.stem for p in _routes_dir().glob("*.toml"))


def load_route(name_or_path: str | Path) -> DriveRoute:
    """A shipped route by name, or a route file; ``ValueError`` naming the problem otherwise."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        shipped = _routes_dir() / f"{name_or_path}.toml"
        if not shipped.is_file():
            raise ValueError(
                f"no route named {name_or_path!r} (shipped: {', '.join(route_names())}; "
                "or give a .toml file)"
            )
        p = shipped
    if not p.is_file():
        raise ValueError(f"route file {p} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"route file {p}: not UTF-8 text") from exc
    return parse_route(text, source=str(p), default_name=p.stem)


def _number(where: str, key: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{where}: {key} must be finite, got {v}")
    if not lo <= v <= hi:
        raise ValueError(f"{where}: {key} must be in [{lo:g}, {hi:g}], got {v:g}")
    return v


def _leg(where: str, raw: Any, speed: float) -> Leg:
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: must be a table")
    extra = set(raw) - _LEG_KEYS
    if extra:
        raise ValueError(
            f"{where}: unknown key(s) {', '.join(sorted(extra))} "
            f"(accepted: {', '.join(sorted(_LEG_KEYS))})"
        )
    if "speed_m_s" in raw:
        speed = _number(where, "speed_m_s", raw["speed_m_s"], 0.5, 40.0)
    if ("straight_m" in raw) == ("turn" in raw):
        raise ValueError(f"{where}: give exactly one of straight_m and turn")
    if "straight_m" in raw:
        if {"angle_deg", "radius_m"} & set(raw):
            raise ValueError(f"{where}: angle_deg and radius_m belong to a turn")
        return Straight(
            length_m=_number(where, "straight_m", raw["straight_m"], 0.5, 10000.0), speed_m_s=speed
        )
    side = raw["turn"]
    if side not in ("left", "right"):
        raise ValueError(f'{where}: turn must be "left" or "right", got {side!r}')
    angle = _number(where, "angle_deg", raw.get("angle_deg", 90.0), 1.0, 360.0)
    radius = _number(where, "radius_m", raw.get("radius_m", 8.0), 2.0, 500.0)
    sign = 1.0 if side == "left" else -1.0
    return Arc(turn=sign * math.radians(angle), radius_m=radius, speed_m_s=speed)


def parse_route(text: str, *, source: str = "<route>", default_name: str = "route") -> DriveRoute:
    """Validate route TOML text into a :class:`DriveRoute`.

    >>> r = parse_route('start = [0.0, 0.0]\\nheading_deg = 90\\nspeed_m_s = 10\\n'
    ...                 '[[leg]]\\nstraight_m = 40\\n[[leg]]\\nturn = "left"\\nangle_deg = 180\\n')
    >>> len(r.legs), round(r.length_m, 2)
    (2, 65.13)
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"route {source}: not valid TOML ({exc})") from exc
    where = f"route {source}"
    extra = set(raw) - _TOP_KEYS
    if extra:
        raise ValueError(
            f"{where}: unknown key(s) {', '.join(sorted(extra))} "
            f"(accepted: {', '.join(sorted(_TOP_KEYS))})"
        )
    start = raw.get("start")
    if not (isinstance(start, list) and len(start) == 2):
        raise ValueError(f"{where}: start must be [x, y] in metres (ENU)")
    x = _number(where, "start[0]", start[0], -5000.0, 5000.0)
    y = _number(where, "start[1]", start[1], -5000.0, 5000.0)
    heading = _number(where, "heading_deg", raw.get("heading_deg", 90.0), -360.0, 360.0)
    speed = start_speed = _number(where, "speed_m_s", raw.get("speed_m_s", 8.0), 0.5, 40.0)
    accel = _number(where, "accel_m_s2", raw.get("accel_m_s2", 2.0), 0.2, 10.0)
    legs_raw = raw.get("leg", [])
    if not isinstance(legs_raw, list) or not legs_raw:
        raise ValueError(f"{where}: needs at least one [[leg]] table")
    legs: list[Leg] = []
    for i, leg_raw in enumerate(legs_raw, start=1):
        leg = _leg(f"{where}: leg {i}", leg_raw, speed)
        legs.append(leg)
        speed = leg.speed_m_s
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}: name must be a non-empty string")
    route = DriveRoute(
        name=name,
        start_in_world=(x, y),
        heading=yaw_from_heading_deg(heading),
        start_speed_m_s=start_speed,
        legs=tuple(legs),
        accel_m_s2=accel,
    )
    if route.length_m < _MIN_LENGTH_M or route.duration_s < _MIN_DURATION_S:
        raise ValueError(
            f"{where}: too short ({route.length_m:.1f} m, {route.duration_s:.1f} s); a route "
            f"needs at least {_MIN_LENGTH_M:g} m and {_MIN_DURATION_S:g} s"
        )
    return route

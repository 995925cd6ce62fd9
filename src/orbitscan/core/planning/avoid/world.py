"""The 2.5D world of obstacle avoidance: towers and poles (cylinders), houses (polygon prisms),
the flight rules (safety margin, altitude band, bounds), and their parsing from TOML/JSON tables.

Every obstacle stands on the ground (z = 0) up to its height.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from orbitscan.core.planning.route import GeodeticOrigin

__all__ = [
    "MAX_CORNERS",
    "MAX_EXTENT_M",
    "MAX_OBSTACLES",
    "MAX_OBSTACLE_HEIGHT_M",
    "Cylinder",
    "Obstacle",
    "Prism",
    "World",
    "box_footprint",
    "obstacle_from_mapping",
    "world_from_mapping",
]


# What a world may hold. ENU metres are a flat map only near the origin: within 50 km the
# horizontal error stays below 0.01 %. The tallest masts stand about 600 m.
MAX_EXTENT_M = 50_000.0  # every coordinate within +-this of the origin
MAX_OBSTACLE_HEIGHT_M = 1_000.0
MAX_RADIUS_M = 10_000.0  # also the largest box side
MAX_MARGIN_M = 100.0
MAX_CEILING_M = 500.0  # z_max_m: the legal ceiling asked for, 120 m by default
MAX_OBSTACLES = 500  # the planners visit each one per check: 500 in a square km plan in < 10 s
MAX_CORNERS = 10_000  # per footprint


def _in_extent(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) and abs(v) <= MAX_EXTENT_M for v in values)


def _check_height(name: str, height_m: float) -> None:
    if not (math.isfinite(height_m) and 0 < height_m <= MAX_OBSTACLE_HEIGHT_M):
        raise ValueError(
            f"{name}: height_m must be above 0 and at most {MAX_OBSTACLE_HEIGHT_M:g} m, "
            f"got {height_m}"
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class Cylinder:
    """A tower or pole: vertical cylinder standing on the ground (ENU metres)."""

    center_xy_m: tuple[float, float]
    radius_m: float
    height_m: float
    name: str = "tower"

    def __post_init__(self) -> None:
        if len(self.center_xy_m) != 2 or not _in_extent(self.center_xy_m):
            raise ValueError(
                f"{self.name}: center_m must be two numbers (x, y in metres) within "
                f"+-{MAX_EXTENT_M:g} m of the origin, got {self.center_xy_m}"
            )
        if not (math.isfinite(self.radius_m) and 0 < self.radius_m <= MAX_RADIUS_M):
            raise ValueError(
                f"{self.name}: radius_m must be > 0, at most {MAX_RADIUS_M:g} m, got "
                f"{self.radius_m}"
            )
        _check_height(self.name, self.height_m)

    @property
    def bbox_xy(self) -> tuple[float, float, float, float]:
        x, y = self.center_xy_m
        r = self.radius_m
        return (x - r, y - r, x + r, y + r)


@dataclass(frozen=True, kw_only=True, slots=True)
class Prism:
    """A house or any building: a simple polygon footprint (ENU metres, either orientation)
    extruded from the ground to ``height_m``."""

    footprint_xy_m: tuple[tuple[float, float], ...]
    height_m: float
    name: str = "house"

    def __post_init__(self) -> None:
        if not 3 <= len(self.footprint_xy_m) <= MAX_CORNERS:
            raise ValueError(
                f"{self.name}: a footprint needs at least 3 corners (at most {MAX_CORNERS}), got "
                f"{len(self.footprint_xy_m)}"
            )
        for p in self.footprint_xy_m:
            if len(p) != 2 or not _in_extent(p):
                raise ValueError(
                    f"{self.name}: footprint corners must be [x, y] pairs of numbers within "
                    f"+-{MAX_EXTENT_M:g} m of the origin, got {p}"
                )
        _check_height(self.name, self.height_m)
        xy = np.asarray(self.footprint_xy_m, dtype=float)
        area = 0.5 * float(
            np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
        )
        if abs(area) < 1e-9:
            raise ValueError(f"{self.name}: footprint has zero area")

    @property
    def bbox_xy(self) -> tuple[float, float, float, float]:
        xy = np.asarray(self.footprint_xy_m, dtype=float)
        return (
            float(xy[:, 0].min()),
            float(xy[:, 1].min()),
            float(xy[:, 0].max()),
            float(xy[:, 1].max()),
        )


Obstacle = Cylinder | Prism


def box_footprint(
    center_xy_m: Sequence[float], size_xy_m: Sequence[float], yaw_rad: float = 0.0
) -> tuple[tuple[float, float], ...]:
    """Corners of a rectangle of ``size_xy_m`` (x, y extents) centred at ``center_xy_m`` and
    rotated by ``yaw_rad`` (CCW from east).

    >>> box_footprint((0, 0), (2, 4))
    ((-1.0, -2.0), (1.0, -2.0), (1.0, 2.0), (-1.0, 2.0))
    """
    sx, sy = float(size_xy_m[0]) / 2, float(size_xy_m[1]) / 2
    if not (0 < sx <= MAX_RADIUS_M / 2 and 0 < sy <= MAX_RADIUS_M / 2):
        raise ValueError(
            f"box size_m must be two numbers above 0, at most {MAX_RADIUS_M:g} m, got "
            f"{list(size_xy_m)}"
        )
    if not math.isfinite(yaw_rad):
        raise ValueError(f"box yaw must be a finite angle, got {yaw_rad}")
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    out = []
    for dx, dy in ((-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy)):
        out.append(
            (
                round(float(center_xy_m[0]) + c * dx - s * dy, 12) + 0.0,
                round(float(center_xy_m[1]) + s * dx + c * dy, 12) + 0.0,
            )
        )
    return tuple(out)


@dataclass(frozen=True, kw_only=True, slots=True)
class World:
    """Obstacles plus the flight rules: safety margin and altitude band (ground clearance, legal
    ceiling), optional horizontal bounds (xmin, ymin, xmax, ymax) in ENU metres."""

    obstacles: tuple[Obstacle, ...] = ()
    margin_m: float = 2.0  # keep-out distance around every obstacle surface
    z_min_m: float = 2.0  # ground clearance
    z_max_m: float = 120.0  # legal ceiling (EU open category)
    bounds_xy_m: tuple[float, float, float, float] | None = None
    origin: GeodeticOrigin = field(default_factory=lambda: GeodeticOrigin(lat_deg=0.0, lon_deg=0.0))
    name: str = "world"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin_m) and 0 <= self.margin_m <= MAX_MARGIN_M):
            raise ValueError(f"margin_m must be from 0 to {MAX_MARGIN_M:g} m, got {self.margin_m}")
        if not (0 <= self.z_min_m < self.z_max_m <= MAX_CEILING_M):
            raise ValueError(
                f"altitude limits need 0 <= z_min_m < z_max_m <= {MAX_CEILING_M:g} m, got "
                f"{self.z_min_m}, {self.z_max_m}"
            )
        if self.bounds_xy_m is not None:
            b = self.bounds_xy_m
            if len(b) != 4 or not (_in_extent(b) and b[0] < b[2] and b[1] < b[3]):
                raise ValueError(
                    f"bounds_m must be [xmin, ymin, xmax, ymax] with min < max, each within "
                    f"+-{MAX_EXTENT_M:g} m of the origin, got {list(b)}"
                )
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ValueError(
                f"a world holds at most {MAX_OBSTACLES} obstacles, got {len(self.obstacles)}"
            )

    @property
    def cylinders(self) -> tuple[Cylinder, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, Cylinder))

    @property
    def prisms(self) -> tuple[Prism, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, Prism))

    def bounds_for(
        self, points: ArrayLike, pad_m: float = 10.0
    ) -> tuple[float, float, float, float]:
        """The explicit bounds, or the box around obstacles and ``points`` padded by
        ``pad_m`` plus the margin."""
        if self.bounds_xy_m is not None:
            return self.bounds_xy_m
        pts = np.asarray(points, dtype=float).reshape(-1, 3)[:, :2]
        boxes = [o.bbox_xy for o in self.obstacles]
        xs = list(pts[:, 0]) + [b[0] for b in boxes] + [b[2] for b in boxes]
        ys = list(pts[:, 1]) + [b[1] for b in boxes] + [b[3] for b in boxes]
        pad = pad_m + self.margin_m
        return (min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a bad field may hold a whole file)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _num(entry: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in entry:
        if default is None:
            raise ValueError(f"{where}: missing {key!r}")
        return default
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(
            f"{where}: {key} must be a number, not NaN or infinite; got {_short(value)}"
        )
    return float(value)


def _pair(entry: Mapping[str, Any], key: str, where: str) -> tuple[float, float]:
    value = entry.get(key)
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise ValueError(
            f"{where}: {key} must be [x, y], two finite numbers in metres, got {_short(value)}"
        )
    return (float(value[0]), float(value[1]))


_OBSTACLE_KEYS = {
    "cylinder": {"type", "name", "center_m", "radius_m", "height_m"},
    "box": {"type", "name", "center_m", "size_m", "yaw_deg", "height_m"},
    "polygon": {"type", "name", "footprint_m", "height_m"},
}
_TYPE_ALIASES = {
    "cylinder": "cylinder",
    "tower": "cylinder",
    "pole": "cylinder",
    "box": "box",
    "house": "box",
    "polygon": "polygon",
    "building": "polygon",
}
_WORLD_KEYS = {"name", "margin_m", "z_min_m", "z_max_m", "bounds_m", "origin", "obstacles"}


def obstacle_from_mapping(entry: Mapping[str, Any], where: str) -> Obstacle:
    """One obstacle table: ``type`` cylinder|tower|pole (center_m, radius_m, height_m),
    box|house (center_m, size_m, yaw_deg, height_m) or polygon|building (footprint_m,
    height_m)."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a table")
    raw_type = entry.get("type")
    kind = _TYPE_ALIASES.get(str(raw_type).lower()) if raw_type is not None else None
    if kind is None:
        raise ValueError(
            f"{where}: type must be one of {sorted(_TYPE_ALIASES)}, got {_short(raw_type)}"
        )
    unknown = set(entry) - _OBSTACLE_KEYS[kind]
    if unknown:
        raise ValueError(
            f"{where}: unknown field(s) {sorted(unknown)} for a {kind}; "
            f"accepted: {sorted(_OBSTACLE_KEYS[kind])}"
        )
    name = _name(entry, where, where)
    height = _num(entry, "height_m", where)
    try:
        if kind == "cylinder":
            return Cylinder(
                center_xy_m=_pair(entry, "center_m", where),
                radius_m=_num(entry, "radius_m", where),
                height_m=height,
                name=name,
            )
        if kind == "box":
            footprint = box_footprint(
                _pair(entry, "center_m", where),
                _pair(entry, "size_m", where),
                math.radians(_num(entry, "yaw_deg", where, 0.0)),
            )
            return Prism(footprint_xy_m=footprint, height_m=height, name=name)
        corners = entry.get("footprint_m")
        if not isinstance(corners, list | tuple) or not 3 <= len(corners) <= MAX_CORNERS:
            raise ValueError(
                f"{where}: footprint_m must be a list of [x, y] corners, at least 3 corners "
                f"and at most {MAX_CORNERS}"
            )
        pts = tuple(
            _pair({f"corner {j}": c}, f"corner {j}", f"{where}: footprint_m")
            for j, c in enumerate(corners)
        )
        return Prism(footprint_xy_m=pts, height_m=height, name=name)
    except ValueError as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(where) else f"{where}: {message}") from None


def _name(entry: Mapping[str, Any], where: str, default: str) -> str:
    """The ``name`` field: a short text (a number is taken as its text)."""
    value = entry.get("name", default)
    if isinstance(value, bool) or not isinstance(value, str | int | float) or len(str(value)) > 200:
        raise ValueError(f"{where}: name must be a text of at most 200 characters, got "
                         f"{_short(value)}")  # fmt: skip
    return str(value)


def world_from_mapping(data: Mapping[str, Any], *, source: str = "world") -> World:
    """Build a :class:`World` from a parsed TOML/JSON mapping.

    Accepted keys: ``name``, ``margin_m``, ``z_min_m``, ``z_max_m``, ``bounds_m`` = [xmin, ymin,
    xmax, ymax], ``origin`` = {lat_deg, lon_deg, alt_m} and ``[[obstacles]]`` tables (see
    :func:`obstacle_from_mapping`).

    >>> w = world_from_mapping({"margin_m": 1, "obstacles": [
    ...     {"type": "tower", "center_m": [5, 5], "radius_m": 1, "height_m": 30}]})
    >>> w.obstacles[0].radius_m, w.margin_m
    (1.0, 1.0)
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: expected a table of world settings")
    unknown = set(data) - _WORLD_KEYS
    if unknown:
        raise ValueError(
            f"{source}: unknown key(s) {sorted(unknown)}; accepted: {sorted(_WORLD_KEYS)}"
        )
    raw_obs = data.get("obstacles", [])
    if not isinstance(raw_obs, list | tuple) or len(raw_obs) > MAX_OBSTACLES:
        raise ValueError(
            f"{source}: obstacles must be a list of at most {MAX_OBSTACLES} [[obstacles]] tables"
        )
    obstacles = tuple(
        obstacle_from_mapping(o, f"{source}: obstacles[{i}]") for i, o in enumerate(raw_obs)
    )
    bounds = None
    if "bounds_m" in data:
        b = data["bounds_m"]
        if not isinstance(b, list | tuple) or len(b) != 4:
            raise ValueError(f"{source}: bounds_m must be [xmin, ymin, xmax, ymax] in metres")
        bounds = tuple(_num({"v": v}, "v", f"{source}: bounds_m") for v in b)
    origin = GeodeticOrigin(lat_deg=0.0, lon_deg=0.0)
    if "origin" in data:
        o = data["origin"]
        if not isinstance(o, Mapping):
            raise ValueError(f"{source}: origin must be a table with lat_deg, lon_deg, alt_m")
        extra = set(o) - {"lat_deg", "lon_deg", "alt_m"}
        if extra:
            raise ValueError(
                f"{source}: unknown origin key(s) {sorted(map(str, extra))}; accepted: "
                "lat_deg, lon_deg, alt_m"
            )
        where = f"{source}: origin"
        try:
            origin = GeodeticOrigin(
                lat_deg=_num(o, "lat_deg", where),
                lon_deg=_num(o, "lon_deg", where),
                alt_m=_num(o, "alt_m", where, 0.0),
            )
        except ValueError as exc:
            message = str(exc)
            raise ValueError(message if message.startswith(where) else f"{where}: {exc}") from None
    defaults = World()
    name = _name(data, source, "world")
    try:
        return World(
            obstacles=obstacles,
            margin_m=_num(data, "margin_m", source, defaults.margin_m),
            z_min_m=_num(data, "z_min_m", source, defaults.z_min_m),
            z_max_m=_num(data, "z_max_m", source, defaults.z_max_m),
            bounds_xy_m=bounds,  # type: ignore[arg-type]
            origin=origin,
            name=name,
        )
    except ValueError as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(source) else f"{source}: {exc}") from None

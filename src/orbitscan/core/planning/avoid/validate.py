"""Validation of a route against the true obstacles and the flight rules (margin, altitude band,
bounds, heading change), and of a problem's start and goal."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.planning.avoid.clearance import (
    CompiledObstacles,
    clearance_at,
    polyline_clearance,
)
from orbitscan.core.planning.avoid.world import MAX_EXTENT_M, World

__all__ = ["RouteCheck", "check_endpoints", "heading_changes", "validate_path"]


@dataclass(frozen=True, kw_only=True, slots=True)
class RouteCheck:
    """Result of validating a polyline against the true obstacles and the flight rules."""

    ok: bool
    reason: str
    min_clearance_m: float
    max_heading_change_rad: float
    length_m: float

    def __bool__(self) -> bool:
        return self.ok


def heading_changes(points: ArrayLike) -> NDArray[np.float64]:
    """Angle (rad) between consecutive segment directions at each interior vertex of a polyline
    (N, D); zero-length segments are skipped.

    >>> heading_changes([[0, 0], [1, 0], [1, 1]]).round(4).tolist()
    [1.5708]
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 3:
        return np.zeros(0)
    seg = np.diff(p, axis=0)
    n = np.linalg.norm(seg, axis=1)
    seg = seg[n > 1e-9] / n[n > 1e-9, None]
    if len(seg) < 2:
        return np.zeros(0)
    cos = np.clip((seg[:-1] * seg[1:]).sum(axis=1), -1.0, 1.0)
    return np.arccos(cos)


def validate_path(
    world: World,
    points_in_world: ArrayLike,
    *,
    max_heading_change_rad: float | None = math.radians(45.0),
    check_step_m: float = 0.05,
    bounds_xy_m: tuple[float, float, float, float] | None = None,
) -> RouteCheck:
    """Check a polyline (N, 3), ENU metres, against the true obstacles with the world's margin,
    the altitude band, the bounds and the heading-change limit.

    The clearance reported is a guaranteed lower bound (sampled every ``check_step_m`` minus half
    the step); a route passes when it is >= ``world.margin_m`` (to 1 mm).
    """
    pts = np.asarray(points_in_world, dtype=float).reshape(-1, 3)
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0
    turns = heading_changes(pts)
    max_turn = float(turns.max()) if len(turns) else 0.0
    clearance = math.nan
    reason: str | None
    if len(pts) < 2:
        reason = "a route needs at least two points"
    elif not np.all(np.isfinite(pts)):
        reason = "route has non-finite coordinates"
    else:
        clearance = polyline_clearance(
            CompiledObstacles.of(world.obstacles), pts, check_step_m, near_m=world.margin_m
        )
        b = bounds_xy_m if bounds_xy_m is not None else world.bounds_xy_m
        reason = _broken_rule(world, pts, clearance, max_turn, max_heading_change_rad, b)
    return RouteCheck(
        ok=reason is None,
        reason=reason or "ok",
        min_clearance_m=clearance,
        max_heading_change_rad=max_turn,
        length_m=length,
    )


def _broken_rule(
    world: World,
    pts: NDArray[np.float64],
    clearance: float,
    max_turn: float,
    max_heading_change_rad: float | None,
    bounds: tuple[float, float, float, float] | None,
) -> str | None:
    """The first flight rule the route (N, 3) breaks, or None: margin, altitude band, bounds,
    heading change."""
    if clearance < world.margin_m - 1e-3:
        return f"clearance {clearance:.2f} m is below the safety margin {world.margin_m:.2f} m"
    zmin, zmax = float(pts[:, 2].min()), float(pts[:, 2].max())
    if zmin < world.z_min_m - 1e-6 or zmax > world.z_max_m + 1e-6:
        return (
            f"altitude {zmin:.1f}..{zmax:.1f} m leaves the band {world.z_min_m}..{world.z_max_m} m"
        )
    if bounds is not None:
        eps = 1e-6
        b = bounds
        if (
            pts[:, 0].min() < b[0] - eps
            or pts[:, 0].max() > b[2] + eps
            or pts[:, 1].min() < b[1] - eps
            or pts[:, 1].max() > b[3] + eps
        ):
            return f"route leaves the bounds {list(b)}"
    if max_heading_change_rad is not None and max_turn > max_heading_change_rad + 1e-6:
        return (
            f"heading change {math.degrees(max_turn):.1f} deg exceeds "
            f"{math.degrees(max_heading_change_rad):.1f} deg"
        )
    return None


def check_endpoints(world: World, start: Sequence[float], goal: Sequence[float]) -> None:
    """Raise ValueError if start or goal is outside the altitude band or within the margin of an
    obstacle (the message names which and by how much)."""
    for label, p in (("start", start), ("goal", goal)):
        if len(p) != 3 or not all(math.isfinite(float(c)) for c in p):
            raise ValueError(f"{label} must be three finite numbers x,y,z in metres")
        if not (abs(float(p[0])) <= MAX_EXTENT_M and abs(float(p[1])) <= MAX_EXTENT_M):
            raise ValueError(
                f"{label} ({', '.join(f'{float(v):g}' for v in p)}) is too far from the origin; "
                f"accepted: x and y within +-{MAX_EXTENT_M:g} m (the local ENU frame is flat)"
            )
        z = float(p[2])
        if not world.z_min_m <= z <= world.z_max_m:
            raise ValueError(
                f"{label} altitude {z:g} m is outside the allowed band "
                f"{world.z_min_m:g}..{world.z_max_m:g} m (z_min_m, z_max_m)"
            )
        c = float(clearance_at(world, [p])[0])
        if c < world.margin_m:
            inside = "inside an obstacle" if c < 0 else "within the safety margin of an obstacle"
            raise ValueError(
                f"{label} ({', '.join(f'{float(v):g}' for v in p)}) is {inside} "
                f"(clearance {c:.2f} m < margin {world.margin_m:g} m)"
            )
        b = world.bounds_xy_m
        if b is not None and not (b[0] <= p[0] <= b[2] and b[1] <= p[1] <= b[3]):
            raise ValueError(f"{label} is outside the world bounds {list(b)}")

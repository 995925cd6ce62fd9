"""The last step of every planner: smooth a raw polyline, validate it against the true obstacles
and wrap it as an :class:`AvoidResult` with a :class:`Route`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles, polyline_clearance
from orbitscan.core.planning.avoid.grid import OccupancyGrid
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.smoothing import corner_speeds, drop_spikes, fillet_corners
from orbitscan.core.planning.avoid.validate import validate_path
from orbitscan.core.planning.avoid.world import World
from orbitscan.core.planning.route import Route, Waypoint

__all__ = ["finish_path", "route_from_points"]


def route_from_points(
    points: NDArray[np.float64],
    world: World,
    *,
    name: str,
    speeds_m_s: Sequence[float] | NDArray[np.float64] | None = None,
) -> Route:
    """A :class:`Route` through the points (N, 3), yaw along the next leg."""
    wps = []
    for i, p in enumerate(points):
        j = min(i, len(points) - 2)
        d = points[j + 1] - points[j]
        yaw = math.atan2(float(d[1]), float(d[0])) if np.hypot(d[0], d[1]) > 1e-9 else None
        speed = None if speeds_m_s is None else float(speeds_m_s[min(i, len(speeds_m_s) - 1)])
        wps.append(
            Waypoint(
                position_in_world=(float(p[0]), float(p[1]), float(p[2])), yaw=yaw, speed_m_s=speed
            )
        )
    return Route(waypoints=tuple(wps), origin=world.origin, name=name)


def finish_path(
    world: World,
    points: NDArray[np.float64],
    *,
    params: AvoidParams,
    planner: str,
    stages: dict[str, NDArray[np.float64]],
    grid: OccupancyGrid | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    smooth: bool = True,
    notes: tuple[str, ...] = (),
) -> AvoidResult:
    """Smooth a raw polyline (N, 3) with corner fillets (3D), validate it against the true
    obstacles and wrap it as an :class:`AvoidResult` (failed when invalid)."""
    comp = CompiledObstacles.of(world.obstacles)
    radii = np.zeros(0)
    pts = drop_spikes(points, params.spike_turn_rad)
    if smooth and len(points) > 2:

        def accept(poly: NDArray[np.float64]) -> bool:
            clearance = polyline_clearance(
                comp, poly, params.fillet_check_step_m, near_m=world.margin_m
            )
            return clearance >= world.margin_m

        pts, radii = fillet_corners(
            pts,
            params.turn_radius_m,
            max_step_rad=params.arc_step_rad,
            accept=accept,
            min_radius_m=params.min_fillet_radius_m,
        )
        stages = {**stages, "smoothed": pts}
    check = validate_path(
        world, pts, max_heading_change_rad=params.max_heading_change_rad, bounds_xy_m=bounds
    )
    trace = AvoidTrace(stages=stages, grid=grid, notes=notes, corner_radii_m=radii)
    if not check:
        return AvoidResult.failed(f"{planner}: {check.reason}", planner, check=check, trace=trace)
    speeds = corner_speeds(pts, params)
    route = route_from_points(pts, world, name=f"avoid-{planner}", speeds_m_s=speeds)
    return AvoidResult(ok=True, reason="ok", planner=planner, route=route, check=check, trace=trace)

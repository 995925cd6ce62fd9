"""The default planner: any-angle routes on an inflated occupancy grid (2.5D).

It tries the straight line first; otherwise it searches an inflated occupancy grid (optimistic,
then conservative; finer cells when nothing is found), pulls the grid path taut with
line-of-sight shortcuts, refines it against the true geometry (visibility graph over the corners
of the obstacles it runs along, or taut pulling), then rounds every corner with a fillet of the
drone's turn radius and validates the result against the true obstacles (:mod:`.finish`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles, densify, segments_clear
from orbitscan.core.planning.avoid.finish import finish_path
from orbitscan.core.planning.avoid.grid import (
    OccupancyGrid,
    grid_cells,
    grid_shortest_path,
    nearest_free_visible,
    occupancy_grid,
)
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.problem import PlanarProblem, planar_problem
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.visibility import (
    refine_taut,
    shortcut_path,
    visibility_shortest_path,
)
from orbitscan.core.planning.avoid.world import World

__all__ = ["plan_avoid"]


def plan_avoid(
    world: World,
    start: Sequence[float],
    goal: Sequence[float],
    params: AvoidParams | None = None,
) -> AvoidResult:
    """Plan an obstacle-free route from ``start`` to ``goal`` (x, y, z ENU metres) with the default
    any-angle planner (2.5D: horizontal avoidance, altitude interpolated linearly along the path).

    Raises ValueError when start or goal is inside an obstacle or its margin, or outside the
    altitude band. Returns a failed result (falsy, with reason) when no route exists at the
    finest grid tried.

    >>> from orbitscan.core.planning.avoid.world import Cylinder
    >>> w = World(margin_m=1.0, obstacles=(Cylinder(center_xy_m=(10, 0), radius_m=2, height_m=30),))
    >>> r = plan_avoid(w, (0, 0, 10), (20, 0, 10))
    >>> bool(r), r.check.min_clearance_m >= 1.0, 20.0 < r.length_m < 21.5
    (True, True, True)
    """
    params = params or AvoidParams()
    prob = planar_problem(world, start, goal)
    inflate = world.margin_m + params.smoothing_buffer_m
    # Straight line first: no search needed when it is clear.
    straight = np.stack([prob.start[:2], prob.goal[:2]])
    if segments_clear(prob.comp, straight, inflate, params.check_step_m):
        return finish_path(
            world,
            prob.lift(straight),
            params=params,
            planner="default",
            stages={"straight": prob.lift(straight)},
            bounds=prob.bounds,
        )
    return _search_grids(world, prob, params, inflate)


def _search_grids(
    world: World, prob: PlanarProblem, params: AvoidParams, inflate: float
) -> AvoidResult:
    """Grid routes from ``params.cell_m`` down to ``params.min_cell_m`` (halving): the first one
    that validates, or the failure of the last one tried."""
    notes: list[str] = []
    cell = params.cell_m
    grid = None
    last: AvoidResult | None = None
    while cell >= params.min_cell_m - 1e-12:
        if cell < params.cell_m and grid_cells(prob.bounds, cell) > params.max_grid_cells:
            notes.append(
                f"finer grids not tried: {cell:g} m cells would need about "
                f"{grid_cells(prob.bounds, cell):.3g} cells, more than the limit of "
                f"{params.max_grid_cells}"
            )
            break
        # Optimistic grid first (cell centres keep the keep-out: finds every passage the grid
        # resolves), conservative second (whole cells keep it: grid moves are always clear).
        for conservative in (False, True):
            grid = occupancy_grid(
                prob.obstacles,
                prob.bounds,
                cell,
                inflate,
                conservative=conservative,
                max_cells=params.max_grid_cells,
            )
            attempt = _route_on_grid(world, prob, params, grid, inflate, tuple(notes))
            if attempt is None:
                notes.append(f"no grid route at {cell:g} m cells")
                break  # the conservative grid is a subset: no route there either
            last = attempt
            if last:
                return last
            notes.append(
                f"{'conservative' if conservative else 'optimistic'} {cell:g} m grid route "
                f"rejected: {last.reason}"
            )
        cell /= 2
    if last is not None:
        return AvoidResult.failed(
            last.reason,
            "default",
            check=last.check,
            trace=AvoidTrace(stages=last.trace.stages, grid=grid, notes=tuple(notes)),
        )
    return AvoidResult.failed(
        f"default: no route from start to goal (searched grids down to "
        f"{params.min_cell_m:g} m with {inflate:.2f} m keep-out)",
        "default",
        trace=AvoidTrace(stages={}, grid=grid, notes=tuple(notes)),
    )


def _route_on_grid(
    world: World,
    prob: PlanarProblem,
    params: AvoidParams,
    grid: OccupancyGrid,
    inflate: float,
    notes: tuple[str, ...],
) -> AvoidResult | None:
    """The grid path from start to goal, shortcut, refined, smoothed and validated; None when
    the grid has no path."""
    s, g, comp = prob.start, prob.goal, prob.comp
    sc = nearest_free_visible(grid, comp, s[:2], inflate, params.check_step_m)
    gc = nearest_free_visible(grid, comp, g[:2], inflate, params.check_step_m)
    path = grid_shortest_path(grid.free, sc, gc) if sc is not None and gc is not None else None
    if not path:
        return None
    assert path is not None
    centers = np.array([grid.center(rc) for rc in path.cells])
    raw = np.vstack([s[:2], centers, g[:2]])
    short = shortcut_path(comp, raw, inflate)
    stages = {"grid": prob.lift(raw), "shortcut": prob.lift(short)}
    stage, taut = _refine(prob, params, short, inflate)
    stages[stage] = prob.lift(taut)
    return finish_path(
        world,
        prob.lift(taut),
        params=params,
        planner="default",
        stages=stages,
        grid=grid,
        bounds=prob.bounds,
        notes=notes,
    )


def _refine(
    prob: PlanarProblem, params: AvoidParams, short: NDArray[np.float64], inflate: float
) -> tuple[str, NDArray[np.float64]]:
    """Exact-shortest refinement of the shortcut path: the visibility graph over the corners of
    the obstacles it runs along (edges checked against all obstacles) when that is shorter, else
    the shortcut path pulled taut. Returns the stage name and the path (N, 2)."""
    comp = prob.comp
    near = _active_obstacles(comp, short, inflate + params.active_pad_m)
    vis = (
        visibility_shortest_path(
            comp,
            prob.start[:2],
            prob.goal[:2],
            inflate,
            obstacle_indices=near,
            bounds=prob.bounds,
            extra_nodes=short[1:-1],
        )
        if near
        else None
    )
    if vis is not None and _length(vis) < _length(short) - 1e-9:
        return "visibility", vis
    taut = refine_taut(
        comp,
        short,
        inflate,
        step_m=params.check_step_m,
        iterations=params.refine_iterations,
        bounds=prob.bounds,
    )
    return "taut", taut


def _length(pts: NDArray[np.float64]) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _active_obstacles(
    comp: CompiledObstacles, pts: NDArray[np.float64], within_m: float
) -> list[int]:
    """Indices (order of ``comp.boxes``) of obstacles within ``within_m`` of the polyline
    (sampled every 0.5 m, so 0.25 m is added for the points between samples)."""
    if len(comp.boxes) == 0:
        return []
    dense = densify(pts, 0.5)
    d = comp.per_obstacle_planar(dense).min(axis=0)  # per obstacle
    return [int(i) for i in np.flatnonzero(d < within_m + 0.25)]

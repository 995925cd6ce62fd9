"""Full 3D obstacle avoidance with OMPL: BIT* with a time budget, RRT-Connect as fallback.

The state space is the box of the world's bounds and altitude band. A state is valid when it is
above a conservative "blocked up to" height map: for every cell, the highest point any obstacle's
inflated shape reaches over that cell (obstacles stand on the ground, so this is exact up to the
cell size, which is added to the inflation). Motions are checked by OMPL at a fine resolution;
the final path is shortcut, filleted and validated against the true obstacles by
:func:`orbitscan.core.planning.avoid.finish.finish_path`, so a path OMPL got wrong between its
checks is reported as failed, never returned.

OMPL seeds its random generator once per process (``ompl.util.RNG.setSeed`` only works before
any sampler is created), so runs are reproducible per process, not per call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles, polyline_clearance
from orbitscan.core.planning.avoid.finish import finish_path
from orbitscan.core.planning.avoid.grid import (
    SQRT2,
    check_grid_cells,
    grid_cells,
    planar_distance_windows,
)
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.validate import check_endpoints
from orbitscan.core.planning.avoid.world import World

__all__ = ["HeightMap", "OmplParams", "blocked_height_map", "plan_avoid_3d"]

_SEEDED: list[int] = []

# The height map and OMPL's checks against it take about 60 bytes per cell at the peak: four
# million cells stay under 0.3 GB.
MAX_HEIGHT_MAP_CELLS = 4_000_000


@dataclass(frozen=True, kw_only=True, slots=True)
class OmplParams:
    """OMPL planner settings."""

    planner: str = "bitstar"  # "bitstar" or "rrtconnect"
    time_budget_s: float = 0.4  # BIT* keeps improving until the budget ends
    fallback_time_s: float = 1.0  # RRT-Connect if BIT* found nothing
    cell_m: float = 0.5  # height-map resolution
    extra_margin_m: float = 0.3  # keep-out added while planning (room for smoothing)
    seed: int = 1
    simplify_time_s: float = 0.05  # OMPL's path simplification budget
    shortcut_step_m: float = 0.1  # 3D clearance sampling of the shortcuts after OMPL
    max_cells: int = MAX_HEIGHT_MAP_CELLS

    def __post_init__(self) -> None:
        if self.planner not in ("bitstar", "rrtconnect"):
            raise ValueError(f"planner must be 'bitstar' or 'rrtconnect', got {self.planner!r}")
        # `not (x >= 0)` patterns: NaN is refused too
        if not (0 < self.time_budget_s <= 600 and 0 <= self.fallback_time_s <= 600):
            raise ValueError("time_budget_s must be in (0, 600] s and fallback_time_s in [0, 600]")
        if not (math.isfinite(self.cell_m) and self.cell_m > 0):
            raise ValueError(f"cell_m must be a finite size > 0, got {self.cell_m}")
        if not (math.isfinite(self.extra_margin_m) and self.extra_margin_m >= 0):
            raise ValueError(
                f"extra_margin_m must be a finite distance >= 0, got {self.extra_margin_m}"
            )
        if not 0 <= self.simplify_time_s <= 600:
            raise ValueError(f"simplify_time_s must be >= 0, got {self.simplify_time_s}")
        if self.max_cells < 1:
            raise ValueError(f"max_cells must be >= 1, got {self.max_cells}")
        if not (math.isfinite(self.shortcut_step_m) and self.shortcut_step_m > 0):
            raise ValueError(f"shortcut_step_m must be > 0, got {self.shortcut_step_m}")


@dataclass(frozen=True, kw_only=True, slots=True)
class HeightMap:
    """``top_m[row, col]``: lowest valid altitude over the cell whose centre is at
    (x0 + (col + 0.5) * cell, y0 + (row + 0.5) * cell); -inf where nothing is near."""

    top_m: NDArray[np.float64]
    x0_m: float
    y0_m: float
    cell_m: float


def blocked_height_map(
    world: World,
    bounds: tuple[float, float, float, float],
    cell_m: float,
    inflate_m: float,
    *,
    max_cells: float = MAX_HEIGHT_MAP_CELLS,
) -> HeightMap:
    """Conservative blocked-height map of the world's obstacles inflated by ``inflate_m``; a map
    of more than ``max_cells`` is refused (ValueError) before anything is allocated."""
    check_grid_cells(bounds, cell_m, max_cells, what="height map")
    x0, y0, x1, y1 = bounds
    cols = max(1, math.ceil((x1 - x0) / cell_m))
    rows = max(1, math.ceil((y1 - y0) / cell_m))
    xs = x0 + (np.arange(cols) + 0.5) * cell_m
    ys = y0 + (np.arange(rows) + 0.5) * cell_m
    top = np.full((rows, cols), -np.inf)
    half_diag = cell_m * SQRT2 / 2
    comp = CompiledObstacles.of(world.obstacles)
    heights = list(comp.cyl[:, 3]) + list(comp.poly_top)
    for k, window, d in planar_distance_windows(comp, xs, ys, cell_m, inflate_m + half_diag):
        dh = np.maximum(d - half_diag, 0.0)
        reach = np.where(
            dh < inflate_m, heights[k] + np.sqrt(np.maximum(inflate_m**2 - dh**2, 0.0)), -np.inf
        )
        top[window] = np.maximum(top[window], reach)
    return HeightMap(top_m=top, x0_m=x0, y0_m=y0, cell_m=cell_m)


def _shortcut_3d(
    comp: CompiledObstacles, pts: NDArray[np.float64], clearance_m: float, step_m: float
) -> NDArray[np.float64]:
    """Greedy shortcutting with exact 3D clearance checks (lower bounds)."""
    if len(pts) <= 2:
        return pts
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1:
            if (
                polyline_clearance(comp, np.stack([pts[i], pts[j]]), step_m, clearance_m)
                >= clearance_m
            ):
                break
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


@dataclass(frozen=True, kw_only=True, slots=True)
class _OmplRun:
    """What OMPL found: the planner that answered, its path (N, 3) and OMPL's simplification of
    it (None when nothing was found), and notes."""

    planner: str
    raw: NDArray[np.float64] | None
    simplified: NDArray[np.float64] | None
    notes: tuple[str, ...]


def plan_avoid_3d(
    world: World,
    start: Sequence[float],
    goal: Sequence[float],
    params: AvoidParams | None = None,
    ompl_params: OmplParams | None = None,
) -> AvoidResult:
    """Plan a full 3D route (may fly over obstacles) with OMPL, then smooth and validate it.

    Raises ValueError for a start or goal inside an obstacle's margin or outside the altitude
    band; returns a failed result (falsy) when OMPL finds nothing within its budget or the path
    does not validate.
    """
    params = params or AvoidParams()
    op = ompl_params or OmplParams()
    check_endpoints(world, start, goal)
    s = np.asarray(start, dtype=float)
    g = np.asarray(goal, dtype=float)
    bounds = world.bounds_for(np.stack([s, g]))
    cells = grid_cells(bounds, op.cell_m)
    if cells > op.max_cells:
        return AvoidResult.failed(
            f"rrt3d: the {op.cell_m:g} m height map would need about {cells:.3g} cells, more "
            f"than the limit of {op.max_cells}",
            "rrt3d",
        )
    hmap = blocked_height_map(
        world, bounds, op.cell_m, world.margin_m + op.extra_margin_m, max_cells=op.max_cells
    )
    run = _run_ompl(world, bounds, hmap, s, g, op)
    name = f"rrt3d-{run.planner}"
    if run.raw is None or run.simplified is None:
        return AvoidResult.failed(
            f"{name}: no route found within the time budget",
            name,
            trace=AvoidTrace(notes=run.notes),
        )
    comp = CompiledObstacles.of(world.obstacles)
    short = _shortcut_3d(
        comp, run.simplified, world.margin_m + params.smoothing_buffer_m, op.shortcut_step_m
    )
    stages = {"ompl": run.raw, "simplified": run.simplified, "shortcut": short}
    return finish_path(
        world, short, params=params, planner=name, stages=stages, bounds=bounds, notes=run.notes
    )


def _height_map_validity(hmap: HeightMap) -> Callable[[Any], bool]:
    """OMPL's state validity: inside the map and at or above its blocked height."""
    top = hmap.top_m
    rows, cols = top.shape
    x0, y0, cell = hmap.x0_m, hmap.y0_m, hmap.cell_m
    top_list = top.tolist()

    def valid(state: Any) -> bool:
        x, y, z = state[0], state[1], state[2]
        c = int((x - x0) / cell)
        r = int((y - y0) / cell)
        if r < 0 or c < 0 or r >= rows or c >= cols:
            return False
        return bool(z >= top_list[r][c])

    return valid


def _run_ompl(
    world: World,
    bounds: tuple[float, float, float, float],
    hmap: HeightMap,
    s: NDArray[np.float64],
    g: NDArray[np.float64],
    op: OmplParams,
) -> _OmplRun:
    """Set up OMPL's problem on the height map and solve it (BIT*, then RRT-Connect)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    if not _SEEDED:
        ou.RNG.setSeed(op.seed)
        _SEEDED.append(op.seed)

    space = ob.RealVectorStateSpace(3)
    b = ob.RealVectorBounds(3)
    for axis, (lo, hi) in enumerate(
        ((bounds[0], bounds[2]), (bounds[1], bounds[3]), (world.z_min_m, world.z_max_m))
    ):
        b.setLow(axis, float(lo))
        b.setHigh(axis, float(hi))
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    valid = _height_map_validity(hmap)
    ss.setStateValidityChecker(valid)
    st = space.allocState()
    gl = space.allocState()
    for i in range(3):
        st[i] = float(s[i])
        gl[i] = float(g[i])
    ss.setStartAndGoalStates(st, gl)
    si = ss.getSpaceInformation()
    extent = max(bounds[2] - bounds[0], bounds[3] - bounds[1], world.z_max_m - world.z_min_m)
    si.setStateValidityCheckingResolution(min(0.5, 0.25 * hmap.cell_m / extent))
    notes: list[str] = []
    if not valid(st) or not valid(gl):
        notes.append("start or goal is inside the planning keep-out (margin + extra)")
    ss.getProblemDefinition().setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    solved = False
    used = op.planner
    if op.planner == "bitstar":
        ss.setPlanner(og.BITstar(si))
        ss.solve(op.time_budget_s)
        solved = bool(ss.haveExactSolutionPath())
    if not solved and (op.planner == "rrtconnect" or op.fallback_time_s > 0):
        ss.clear()
        ss.setPlanner(og.RRTConnect(si))
        ss.solve(op.fallback_time_s if op.planner == "bitstar" else op.time_budget_s)
        solved = bool(ss.haveExactSolutionPath())
        used = "rrtconnect"
        if op.planner == "bitstar":
            notes.append("BIT* found nothing in its budget; RRT-Connect fallback")
    if not solved:
        return _OmplRun(planner=used, raw=None, simplified=None, notes=tuple(notes))
    raw = _path_points(ss.getSolutionPath())
    ss.simplifySolution(op.simplify_time_s)
    simplified = _path_points(ss.getSolutionPath())
    return _OmplRun(planner=used, raw=raw, simplified=simplified, notes=tuple(notes))


def _path_points(path: Any) -> NDArray[np.float64]:
    """An OMPL geometric path as points (N, 3)."""
    return np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])

"""Planar grids: the inflated occupancy grid, 8-connected octile A* and scipy Dijkstra without
corner cutting, per-obstacle distance windows, and the nearest free cell reachable from a point."""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles, segments_clear
from orbitscan.core.planning.avoid.world import Obstacle

__all__ = [
    "MAX_GRID_CELLS",
    "SQRT2",
    "GridPath",
    "OccupancyGrid",
    "astar_grid",
    "check_grid_cells",
    "grid_cells",
    "grid_shortest_path",
    "nearest_free_visible",
    "occupancy_grid",
    "planar_distance_windows",
]

SQRT2 = math.sqrt(2.0)

_NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))

# The grid search (scipy's Dijkstra over a graph built with numpy) needs about 700 bytes per
# cell at its peak: a million cells stay under 1 GB.
MAX_GRID_CELLS = 1_000_000


def grid_cells(bounds_xy_m: tuple[float, float, float, float], cell_m: float) -> float:
    """How many cells a grid of ``cell_m`` over ``bounds_xy_m`` has (a float: found before
    anything is allocated, it may be astronomically large).

    >>> grid_cells((0.0, 0.0, 100.0, 60.0), 0.5)
    24000.0
    """
    x0, y0, x1, y1 = bounds_xy_m
    cols = max(1.0, math.ceil((x1 - x0) / cell_m)) if math.isfinite(x1 - x0) else math.inf
    rows = max(1.0, math.ceil((y1 - y0) / cell_m)) if math.isfinite(y1 - y0) else math.inf
    return float(cols) * float(rows)


def check_grid_cells(
    bounds_xy_m: tuple[float, float, float, float],
    cell_m: float,
    max_cells: float,
    *,
    what: str = "planning grid",
) -> None:
    """Refuse (ValueError with the estimate and the limit) a grid larger than ``max_cells``."""
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m must be a finite size > 0, got {cell_m}")
    n = grid_cells(bounds_xy_m, cell_m)
    if not n <= max_cells:
        x0, y0, x1, y1 = bounds_xy_m
        raise ValueError(
            f"the {cell_m:g} m {what} would need about {n:.3g} cells over "
            f"{x1 - x0:.6g} x {y1 - y0:.6g} m, more than the limit of {max_cells:g}; accepted: "
            "a smaller world (bounds_m) or start and goal closer together"
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class GridPath:
    """A grid path: cells as (row, col) pairs and its octile cost in cells (inf if none)."""

    cells: tuple[tuple[int, int], ...]
    cost: float
    expanded: int

    def __bool__(self) -> bool:
        return bool(self.cells)


def astar_grid(
    free: NDArray[np.bool_], start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> GridPath:
    """A* on an 8-connected grid with octile costs (1, sqrt 2) and no corner cutting: a diagonal
    move needs both side cells free (the Moving AI benchmark convention).

    ``free`` is (rows, cols), True where passable. Returns an empty :class:`GridPath` with
    ``cost = inf`` when the goal is unreachable.

    >>> g = np.ones((3, 3), bool); g[1, 1] = False
    >>> round(astar_grid(g, (0, 0), (2, 2)).cost, 4)
    4.0
    """
    rows, cols = free.shape
    sr, sc = start_rc
    gr, gc = goal_rc
    for label, (r, c) in (("start", start_rc), ("goal", goal_rc)):
        if not (0 <= r < rows and 0 <= c < cols):
            raise ValueError(f"{label} cell {(r, c)} is outside the {rows}x{cols} grid")
    if not free[sr, sc] or not free[gr, gc]:
        return GridPath(cells=(), cost=math.inf, expanded=0)
    flat = free.ravel().tolist()
    start = sr * cols + sc
    goal = gr * cols + gc
    g_cost = {start: 0.0}
    parent = {start: -1}
    closed = bytearray(rows * cols)
    d2 = SQRT2 - 2.0

    def h(idx: int) -> float:
        dr = abs(idx // cols - gr)
        dc = abs(idx % cols - gc)
        return (dr + dc) + d2 * (dr if dr < dc else dc)

    heap: list[tuple[float, float, int]] = [(h(start), 0.0, start)]
    expanded = 0
    while heap:
        _, gcur, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = 1
        expanded += 1
        if cur == goal:
            break
        r, c = divmod(cur, cols)
        for dr, dc in _NEIGHBOURS:
            nr, nc = r + dr, c + dc
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            nxt = nr * cols + nc
            if not flat[nxt] or closed[nxt]:
                continue
            if dr and dc:
                if not (flat[r * cols + nc] and flat[nr * cols + c]):
                    continue
                ng = gcur + SQRT2
            else:
                ng = gcur + 1.0
            if ng < g_cost.get(nxt, math.inf) - 1e-12:
                g_cost[nxt] = ng
                parent[nxt] = cur
                heapq.heappush(heap, (ng + h(nxt), ng, nxt))
    if not closed[goal]:
        return GridPath(cells=(), cost=math.inf, expanded=expanded)
    cells = []
    node = goal
    while node != -1:
        cells.append(divmod(node, cols))
        node = parent[node]
    cells.reverse()
    return GridPath(
        cells=tuple((int(r), int(c)) for r, c in cells), cost=g_cost[goal], expanded=expanded
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class OccupancyGrid:
    """Free cells of a planar grid: cell (row, col) has its centre at
    (x0 + (col + 0.5) * cell_m, y0 + (row + 0.5) * cell_m)."""

    free: NDArray[np.bool_]
    x0_m: float
    y0_m: float
    cell_m: float

    def center(self, rc: tuple[int, int]) -> tuple[float, float]:
        return (self.x0_m + (rc[1] + 0.5) * self.cell_m, self.y0_m + (rc[0] + 0.5) * self.cell_m)

    def cell_of(self, xy: Sequence[float] | NDArray[np.float64]) -> tuple[int, int]:
        col = math.floor((xy[0] - self.x0_m) / self.cell_m)
        row = math.floor((xy[1] - self.y0_m) / self.cell_m)
        rows, cols = self.free.shape
        return (min(max(row, 0), rows - 1), min(max(col, 0), cols - 1))

    def segment_free(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """True if every cell the segment a-b (xy) passes through is free (sampled at a quarter
        cell)."""
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / (0.25 * self.cell_m)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        p = a + t * (b - a)
        cols = np.floor((p[:, 0] - self.x0_m) / self.cell_m).astype(int)
        rows = np.floor((p[:, 1] - self.y0_m) / self.cell_m).astype(int)
        r_max, c_max = self.free.shape
        if rows.min() < 0 or cols.min() < 0 or rows.max() >= r_max or cols.max() >= c_max:
            return False
        return bool(self.free[rows, cols].all())


def planar_distance_windows(
    comp: CompiledObstacles,
    xs: NDArray[np.floating[Any]],
    ys: NDArray[np.floating[Any]],
    cell_m: float,
    pad_m: float,
) -> Iterator[tuple[int, tuple[slice, slice], NDArray[np.float64]]]:
    """For each obstacle ``k`` (cylinders first, then polygons), the grid window of cell centres
    ``xs`` x ``ys`` within its bounding box grown by ``pad_m``, and the planar signed distance of
    those centres to that one obstacle, shape (rows, cols) of the window. Only the cells near an
    obstacle are ever evaluated, which keeps large sparse grids cheap."""
    x0 = float(xs[0]) - cell_m / 2
    y0 = float(ys[0]) - cell_m / 2
    cols, rows = len(xs), len(ys)
    ncyl = len(comp.cyl)
    for k, box in enumerate(comp.boxes):
        c0 = max(0, math.floor((box[0] - pad_m - x0) / cell_m))
        c1 = min(cols, math.ceil((box[2] + pad_m - x0) / cell_m) + 1)
        r0 = max(0, math.floor((box[1] - pad_m - y0) / cell_m))
        r1 = min(rows, math.ceil((box[3] + pad_m - y0) / cell_m) + 1)
        if c0 >= c1 or r0 >= r1:
            continue
        gx, gy = np.meshgrid(xs[c0:c1], ys[r0:r1])
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if k < ncyl:
            one = CompiledObstacles.with_edges(
                comp.cyl[k : k + 1], (), np.zeros(0), comp.boxes[k : k + 1]
            )
        else:
            j = k - ncyl
            one = CompiledObstacles.with_edges(
                np.zeros((0, 4)), (comp.polys[j],), comp.poly_top[j : j + 1], comp.boxes[k : k + 1]
            )
        d = one.signed_distance(pts, planar=True).reshape(r1 - r0, c1 - c0)
        yield k, (slice(r0, r1), slice(c0, c1)), d


def occupancy_grid(
    obstacles: Sequence[Obstacle],
    bounds_xy_m: tuple[float, float, float, float],
    cell_m: float,
    inflate_m: float,
    *,
    conservative: bool = True,
    max_cells: float = MAX_GRID_CELLS,
) -> OccupancyGrid:
    """Planar grid over ``bounds_xy_m``: a cell is free when its centre is more than
    ``inflate_m + cell_m * sqrt(2) / 2`` from every footprint, so every point of a free cell keeps
    ``inflate_m`` (heights ignored: pass only the obstacles that matter at the flight altitude).
    With ``conservative=False`` only the centre has to keep ``inflate_m``. A grid of more than
    ``max_cells`` is refused (ValueError) before anything is allocated."""
    check_grid_cells(bounds_xy_m, cell_m, max_cells)
    x0, y0, x1, y1 = bounds_xy_m
    cols = max(1, math.ceil((x1 - x0) / cell_m))
    rows = max(1, math.ceil((y1 - y0) / cell_m))
    xs = x0 + (np.arange(cols) + 0.5) * cell_m
    ys = y0 + (np.arange(rows) + 0.5) * cell_m
    free = np.ones((rows, cols), dtype=bool)
    pad = inflate_m + (cell_m * SQRT2 / 2 if conservative else 0.0)
    for _, window, d in planar_distance_windows(
        CompiledObstacles.of(obstacles), xs, ys, cell_m, pad
    ):
        free[window] &= d > pad
    return OccupancyGrid(free=free, x0_m=x0, y0_m=y0, cell_m=cell_m)


def grid_shortest_path(
    free: NDArray[np.bool_], start_rc: tuple[int, int], goal_rc: tuple[int, int]
) -> GridPath:
    """The same optimal 8-connected, no-corner-cutting octile path as :func:`astar_grid`, found
    with scipy's compiled Dijkstra on a graph built with numpy (fast for dense grids)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rows, cols = free.shape
    if not free[start_rc] or not free[goal_rc]:
        return GridPath(cells=(), cost=math.inf, expanded=0)
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, w = [], [], []
    for dr, dc in _NEIGHBOURS:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        ok = free[r0:r1, c0:c1] & free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        if dr and dc:
            ok &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
        src.append(idx[r0:r1, c0:c1][ok])
        dst.append(idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc][ok])
        w.append(np.full(int(ok.sum()), SQRT2 if dr and dc else 1.0))
    n = rows * cols
    graph = coo_matrix(
        (np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)
    ).tocsr()
    s = int(idx[start_rc])
    g = int(idx[goal_rc])
    dist, pred = dijkstra(graph, directed=True, indices=s, return_predecessors=True)
    if not math.isfinite(float(dist[g])):
        return GridPath(cells=(), cost=math.inf, expanded=int(np.isfinite(dist).sum()))
    cells = []
    node = g
    while node >= 0:
        cells.append((int(node // cols), int(node % cols)))
        node = int(pred[node])
    cells.reverse()
    return GridPath(cells=tuple(cells), cost=float(dist[g]), expanded=int(np.isfinite(dist).sum()))


def nearest_free_visible(
    grid: OccupancyGrid,
    comp: CompiledObstacles,
    xy: NDArray[np.float64],
    clearance_m: float,
    step_m: float,
) -> tuple[int, int] | None:
    """The free grid cell nearest to ``xy`` whose centre is reachable by a straight clear
    segment (searched in growing square rings)."""
    r0, c0 = grid.cell_of(xy)
    rows, cols = grid.free.shape
    if grid.free[r0, c0]:
        return (r0, c0)
    for ring in range(1, max(rows, cols)):
        cands = []
        for r in range(r0 - ring, r0 + ring + 1):
            for c in (
                (c0 - ring, c0 + ring) if abs(r - r0) != ring else range(c0 - ring, c0 + ring + 1)
            ):
                if 0 <= r < rows and 0 <= c < cols and grid.free[r, c]:
                    cands.append((float(np.hypot(*(np.array(grid.center((r, c))) - xy))), r, c))
        for _, r, c in sorted(cands):
            seg = np.array([xy, grid.center((r, c))])
            if segments_clear(comp, seg, clearance_m - 1e-6, step_m):
                return (r, c)
        if ring * grid.cell_m > 4 * clearance_m + 4 * grid.cell_m:
            return None
    return None

"""Any-angle path refinement against the true footprints: line-of-sight shortcuts, the shortest
path on the visibility graph of inflated obstacle corners, and taut pulling by bisection."""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import (
    CompiledObstacles,
    batch_segment_clearance_planar,
    segments_clear,
)

__all__ = ["refine_taut", "shortcut_path", "visibility_shortest_path"]


def shortcut_path(
    comp: CompiledObstacles, pts: NDArray[np.float64], clearance_m: float
) -> NDArray[np.float64]:
    """Greedy line-of-sight string pulling against the true footprints: keep a vertex only where
    the straight line from the last kept vertex would come closer than ``clearance_m``. Only the
    turning points of the input are candidates (grid paths are long straight runs)."""
    if len(pts) <= 2:
        return pts
    d = np.diff(pts, axis=0)
    turning = np.ones(len(pts), dtype=bool)
    turning[1:-1] = np.abs(d[1:, 0] * d[:-1, 1] - d[1:, 1] * d[:-1, 0]) > 1e-9
    pts = pts[turning]
    out = [pts[0]]
    anchor = 0
    i = 1
    while i < len(pts) - 1:
        if comp.segment_clearance_planar(pts[anchor], pts[i + 1]) < clearance_m:
            out.append(pts[i])
            anchor = i
        i += 1
    out.append(pts[-1])
    return np.array(out)


def _buffered_corners(
    comp: CompiledObstacles, index: int, inflate_m: float, quad_segs: int
) -> NDArray[np.float64]:
    """Convex corners of obstacle ``index`` (order of ``comp.boxes``) inflated by ``inflate_m``
    with a circumscribing polygon: its edges stay at least ``inflate_m`` from the footprint."""
    import shapely

    r = inflate_m / math.cos(math.pi / (4 * quad_segs)) + 1e-6
    ncyl = len(comp.cyl)
    if index < ncyl:
        cx, cy, rad, _ = comp.cyl[index]
        n = 4 * quad_segs
        ang = (np.arange(n) + 0.5) * 2 * math.pi / n
        rr = (rad + inflate_m) / math.cos(math.pi / n) + 1e-6
        return np.column_stack([cx + rr * np.cos(ang), cy + rr * np.sin(ang)])
    poly = shapely.Polygon(comp.polys[index - ncyl])
    if not poly.is_valid:
        poly = poly.buffer(0)
    buf = poly.buffer(r, quad_segs=quad_segs)
    ring = np.asarray(buf.exterior.coords)[:-1]
    if not buf.exterior.is_ccw:
        ring = ring[::-1]
    prev = np.roll(ring, 1, axis=0)
    nxt = np.roll(ring, -1, axis=0)
    cross = (ring[:, 0] - prev[:, 0]) * (nxt[:, 1] - ring[:, 1]) - (ring[:, 1] - prev[:, 1]) * (
        nxt[:, 0] - ring[:, 0]
    )
    return ring[cross > 1e-12]


def visibility_shortest_path(
    comp: CompiledObstacles,
    start_xy: NDArray[np.float64],
    goal_xy: NDArray[np.float64],
    inflate_m: float,
    *,
    obstacle_indices: Sequence[int] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    quad_segs: int = 4,
    extra_nodes: NDArray[np.float64] | None = None,
) -> NDArray[np.float64] | None:
    """Shortest planar path among the obstacles inflated by ``inflate_m`` (circumscribing
    polygons: at most 1/cos(pi / (4 quad_segs)) - 1 longer than the round-cornered optimum)
    by A* on the visibility graph of their convex corners. Corners come from
    ``obstacle_indices`` (all by default), plus ``extra_nodes`` (M, 2) if given (e.g. the
    vertices of a known clear path, so the graph always contains it); every edge is checked
    against all obstacles. Returns the points (N, 2) or None if the goal is not visible through
    the graph."""
    idx = range(len(comp.boxes)) if obstacle_indices is None else obstacle_indices
    corners = [_buffered_corners(comp, i, inflate_m, quad_segs) for i in idx]
    if extra_nodes is not None and len(extra_nodes):
        corners.append(np.asarray(extra_nodes, dtype=float).reshape(-1, 2))
    nodes = (
        np.vstack([start_xy[None], goal_xy[None], *corners])
        if corners
        else np.vstack([start_xy, goal_xy])
    )
    if bounds is not None:
        keep = (
            (nodes[:, 0] >= bounds[0])
            & (nodes[:, 0] <= bounds[2])
            & (nodes[:, 1] >= bounds[1])
            & (nodes[:, 1] <= bounds[3])
        )
        keep[:2] = True
        nodes = nodes[keep]
    # drop corners inside another inflated obstacle
    if len(nodes) > 2:
        d = comp.signed_distance(nodes[2:], planar=True)
        nodes = np.vstack([nodes[:2], nodes[2:][d >= inflate_m - 1e-9]])
    # A* over the visibility graph; the edges of a node are checked (one vectorised call) only
    # when it is expanded, so most of the n^2 segment tests are never made.
    n = len(nodes)
    h = np.linalg.norm(nodes - nodes[1], axis=1)
    g_cost = np.full(n, np.inf)
    g_cost[0] = 0.0
    parent = np.full(n, -1)
    closed = np.zeros(n, dtype=bool)
    heap = [(float(h[0]), 0)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == 1:
            break
        cand = np.flatnonzero(~closed)
        if len(cand) == 0:
            continue
        d = np.linalg.norm(nodes[cand] - nodes[u], axis=1)
        better = g_cost[u] + d < g_cost[cand] - 1e-12
        cand, d = cand[better], d[better]
        if len(cand) == 0:
            continue
        src = np.broadcast_to(nodes[u], (len(cand), 2))
        clear = (
            batch_segment_clearance_planar(
                comp, src, nodes[cand], within_m=inflate_m + 0.1, assume_outside=True
            )
            >= inflate_m - 1e-9
        )
        for v, dv in zip(cand[clear].tolist(), d[clear].tolist(), strict=True):
            ng = float(g_cost[u]) + dv
            if ng < g_cost[v]:
                g_cost[v] = ng
                parent[v] = u
                heapq.heappush(heap, (ng + float(h[v]), v))
    if not closed[1]:
        return None
    path = []
    node = 1
    while node >= 0:
        path.append(nodes[node])
        node = int(parent[node])
    return np.array(path[::-1])


def refine_taut(
    comp: CompiledObstacles,
    pts: NDArray[np.float64],
    clearance_m: float,
    *,
    step_m: float,
    iterations: int,
    bounds: tuple[float, float, float, float],
) -> NDArray[np.float64]:
    """Pull interior vertices toward the chord of their neighbours as far as the true geometry
    allows (bisection), drop vertices that become unnecessary. Length never increases."""
    p = pts.copy()

    def ok(poly: NDArray[np.float64]) -> bool:
        return segments_clear(comp, poly, clearance_m, step_m)

    for _ in range(iterations):
        moved = 0.0
        i = 1
        while i < len(p) - 1:
            a, v, b = p[i - 1], p[i], p[i + 1]
            if ok(np.array([a, b])):
                p = np.delete(p, i, axis=0)
                continue
            ab = b - a
            t = float(np.clip(np.dot(v - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
            q = a + t * ab
            lo, hi = 0.0, 1.0
            for _ in range(10):
                mid = 0.5 * (lo + hi)
                cand = v + mid * (q - v)
                if ok(np.array([a, cand, b])):
                    lo = mid
                else:
                    hi = mid
            if lo > 0:
                nv = v + lo * (q - v)
                nv[0] = min(max(nv[0], bounds[0]), bounds[2])
                nv[1] = min(max(nv[1], bounds[1]), bounds[3])
                moved += float(np.hypot(*(nv - v)))
                p[i] = nv
            i += 1
        if moved < 1e-3:
            break
    return p

"""Exact geometry against the true obstacles: compiled obstacle arrays, signed distances of
points, horizontal clearance of segments and a guaranteed lower bound on a polyline's 3D
clearance."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.planning.avoid.world import Cylinder, Obstacle, Prism, World

__all__ = [
    "CompiledObstacles",
    "batch_segment_clearance_planar",
    "clearance_at",
    "densify",
    "horizontal_clearance",
    "polyline_clearance",
    "segments_clear",
]


def _polygon_signed_distance(
    xy: NDArray[np.float64], poly: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Signed distance (negative inside) of points (N, 2) to a simple polygon (M, 2)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a  # (M, 2)
    ap = xy[:, None, :] - a[None, :, :]  # (N, M, 2)
    denom = np.maximum(np.einsum("md,md->m", ab, ab), 1e-300)
    t = np.clip(np.einsum("nmd,md->nm", ap, ab) / denom, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    dist = np.sqrt(((xy[:, None, :] - closest) ** 2).sum(-1)).min(axis=1)
    # even-odd rule
    y = xy[:, 1:2]
    x = xy[:, 0:1]
    ay, by = a[None, :, 1], b[None, :, 1]
    ax, bx = a[None, :, 0], b[None, :, 0]
    crosses = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_int = ax + (y - ay) * (bx - ax) / (by - ay)
    inside = (crosses & (x < x_int)).sum(axis=1) % 2 == 1
    return np.where(inside, -dist, dist)


@dataclass(frozen=True, slots=True)
class CompiledObstacles:
    """Obstacle arrays for vectorised distance queries."""

    cyl: NDArray[np.float64]  # (K, 4): cx, cy, r, top
    polys: tuple[NDArray[np.float64], ...]
    poly_top: NDArray[np.float64]
    boxes: NDArray[np.float64]  # (P+K, 4) bboxes in the order cylinders, polygons
    edge_a: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))  # (E, 2)
    edge_b: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    edge_poly: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @staticmethod
    def of(obstacles: Sequence[Obstacle]) -> CompiledObstacles:
        """Compiled arrays of ``obstacles`` (cached for tuples: worlds are immutable)."""
        if isinstance(obstacles, tuple):
            return _compile_cached(obstacles)
        return CompiledObstacles.build(obstacles)

    @staticmethod
    def build(obstacles: Sequence[Obstacle]) -> CompiledObstacles:
        cyls = [o for o in obstacles if isinstance(o, Cylinder)]
        prisms = [o for o in obstacles if isinstance(o, Prism)]
        cyl = np.array(
            [[c.center_xy_m[0], c.center_xy_m[1], c.radius_m, c.height_m] for c in cyls],
            dtype=float,
        ).reshape(-1, 4)
        polys = tuple(np.asarray(p.footprint_xy_m, dtype=float) for p in prisms)
        tops = np.array([p.height_m for p in prisms], dtype=float)
        ordered: list[Obstacle] = [*cyls, *prisms]
        boxes = np.asarray([o.bbox_xy for o in ordered], dtype=np.float64).reshape(-1, 4)
        return CompiledObstacles.with_edges(cyl, polys, tops, boxes)

    @staticmethod
    def with_edges(
        cyl: NDArray[np.float64],
        polys: tuple[NDArray[np.float64], ...],
        tops: NDArray[np.float64],
        boxes: NDArray[np.float64],
    ) -> CompiledObstacles:
        if polys:
            ea = np.concatenate(polys)
            eb = np.concatenate([np.roll(p, -1, axis=0) for p in polys])
            ep = np.concatenate([np.full(len(p), i) for i, p in enumerate(polys)]).astype(np.int64)
        else:
            ea = eb = np.zeros((0, 2))
            ep = np.zeros(0, dtype=np.int64)
        return CompiledObstacles(cyl, polys, tops, boxes, ea, eb, ep)

    def segment_clearance_planar(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        """Exact horizontal distance from segment a-b (xy) to the nearest footprint; 0 when it
        touches or enters one."""
        ab = b - a
        ncyl = len(self.cyl)
        ne = len(self.edge_a)
        if ncyl == 0 and ne == 0:
            return math.inf
        # distances of circle centres and edge end points to the segment a-b
        pts = np.concatenate([self.cyl[:, :2], self.edge_a]) if ne else self.cyl[:, :2]
        den = float(ab @ ab)
        t = np.clip(((pts - a) @ ab) / den, 0.0, 1.0) if den > 0 else np.zeros(len(pts))
        d = np.sqrt(((a + t[:, None] * ab - pts) ** 2).sum(1))
        best = float((d[:ncyl] - self.cyl[:, 2]).min()) if ncyl else math.inf
        if ne == 0 or best <= 0:
            return max(best, 0.0)
        best = min(best, float(d[ncyl:].min()))
        p, q = self.edge_a, self.edge_b
        pq = q - p
        # end points a and b against every edge
        den_e = np.maximum((pq * pq).sum(1), 1e-300)
        ends = np.stack([a, b])  # (2, 2)
        rel = ends[:, None, :] - p[None]  # (2, E, 2)
        te = np.clip((rel * pq[None]).sum(-1) / den_e, 0.0, 1.0)
        de = np.sqrt(((rel - te[..., None] * pq[None]) ** 2).sum(-1))
        best = min(best, float(de.min()))
        if best <= 0:
            return 0.0
        # crossing: orientation tests (touching is already distance 0 above)
        o1 = ab[0] * (p[:, 1] - a[1]) - ab[1] * (p[:, 0] - a[0])
        o2 = ab[0] * (q[:, 1] - a[1]) - ab[1] * (q[:, 0] - a[0])
        o3 = pq[:, 0] * (a[1] - p[:, 1]) - pq[:, 1] * (a[0] - p[:, 0])
        o4 = pq[:, 0] * (b[1] - p[:, 1]) - pq[:, 1] * (b[0] - p[:, 0])
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return 0.0
        # fully inside a polygon: even-odd rule for end point a
        crosses = (p[:, 1] > a[1]) != (q[:, 1] > a[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_int = p[:, 0] + (a[1] - p[:, 1]) * pq[:, 0] / pq[:, 1]
        hits = np.bincount(
            self.edge_poly,
            weights=(crosses & (a[0] < x_int)).astype(float),
            minlength=len(self.polys),
        )
        if np.any(hits % 2 == 1):
            return 0.0
        return best

    def subset_near(
        self, lo: NDArray[np.float64], hi: NDArray[np.float64], pad: float
    ) -> CompiledObstacles:
        """Obstacles whose bounding box comes within ``pad`` of the box [lo, hi] (xy)."""
        if len(self.boxes) == 0:
            return self
        keep = (
            (self.boxes[:, 0] <= hi[0] + pad)
            & (self.boxes[:, 2] >= lo[0] - pad)
            & (self.boxes[:, 1] <= hi[1] + pad)
            & (self.boxes[:, 3] >= lo[1] - pad)
        )
        k = len(self.cyl)
        kc = keep[:k]
        kp = keep[k:]
        polys = tuple(p for p, m in zip(self.polys, kp, strict=True) if m)
        return CompiledObstacles(
            self.cyl[kc],
            polys,
            self.poly_top[kp],
            np.concatenate([self.boxes[:k][kc], self.boxes[k:][kp]]),
        )

    def per_obstacle_planar(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Horizontal signed distance of points (N, 2) to each footprint, (N, K + P): cylinders
        first, then polygons, in the order of ``boxes``."""
        n = len(xy)
        parts = []
        if len(self.cyl):
            d = xy[:, None, :] - self.cyl[None, :, :2]
            parts.append(np.sqrt((d**2).sum(-1)) - self.cyl[None, :, 2])
        if len(self.edge_a):
            p, q = self.edge_a, self.edge_b
            pq = q - p
            den = np.maximum((pq * pq).sum(1), 1e-300)
            rel = xy[:, None, :] - p[None]
            t = np.clip((rel * pq[None]).sum(-1) / den, 0.0, 1.0)
            de = np.sqrt(((rel - t[..., None] * pq[None]) ** 2).sum(-1))  # (N, E)
            starts = np.flatnonzero(np.r_[True, np.diff(self.edge_poly) != 0])
            dmin = np.minimum.reduceat(de, starts, axis=1)
            crosses = (p[None, :, 1] > xy[:, None, 1]) != (q[None, :, 1] > xy[:, None, 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                x_int = (
                    p[None, :, 0]
                    + (xy[:, None, 1] - p[None, :, 1]) * pq[None, :, 0] / pq[None, :, 1]
                )
            hit = (crosses & (xy[:, None, 0] < x_int)).astype(np.int64)
            inside = np.add.reduceat(hit, starts, axis=1) % 2 == 1
            parts.append(np.where(inside, -dmin, dmin))
        if not parts:
            return np.zeros((n, 0))
        return np.concatenate(parts, axis=1)

    def signed_distance(self, pts: NDArray[np.float64], *, planar: bool) -> NDArray[np.float64]:
        """Distance of points (N, 3) (or (N, 2) with ``planar``) to the nearest obstacle surface;
        negative inside. ``planar`` ignores heights (footprints extended to infinity)."""
        n = len(pts)
        best = np.full(n, np.inf)
        xy = pts[:, :2]
        z = None if planar else pts[:, 2]
        if len(self.cyl):
            d = xy[:, None, :] - self.cyl[None, :, :2]
            dh = np.sqrt((d**2).sum(-1)) - self.cyl[None, :, 2]
            if z is None:
                best = np.minimum(best, dh.min(axis=1))
            else:
                dv = z[:, None] - self.cyl[None, :, 3]
                best = np.minimum(best, _combine(dh, dv).min(axis=1))
        for poly, top in zip(self.polys, self.poly_top, strict=True):
            dh1 = _polygon_signed_distance(xy, poly)
            if z is None:
                best = np.minimum(best, dh1)
            else:
                best = np.minimum(best, _combine(dh1, z - top))
        return best


_MAX_PAIRS = 1_000_000  # sample-obstacle pairs evaluated at once (each takes a few arrays)


@functools.lru_cache(maxsize=32)
def _compile_cached(obstacles: tuple[Obstacle, ...]) -> CompiledObstacles:
    return CompiledObstacles.build(obstacles)


def _combine(dh: NDArray[np.float64], dv: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed distance to an extruded shape from the horizontal signed distance ``dh`` and the
    height above its top ``dv``."""
    outside_both = (dh > 0) & (dv > 0)
    return np.where(
        outside_both,
        np.hypot(dh, dv),
        np.where(dh > 0, dh, np.where(dv > 0, dv, np.maximum(dh, dv))),
    )


def clearance_at(world: World, points_in_world: ArrayLike) -> NDArray[np.float64]:
    """Distance (m) from each point (N, 3), ENU, to the nearest obstacle surface; negative inside
    an obstacle, ``inf`` in an empty world.

    >>> w = World(obstacles=(Cylinder(center_xy_m=(0, 0), radius_m=1, height_m=10),))
    >>> clearance_at(w, [[3, 0, 5], [0, 0, 13], [4, 0, 14]]).round(3).tolist()
    [2.0, 3.0, 5.0]
    """
    pts = np.asarray(points_in_world, dtype=float).reshape(-1, 3)
    return CompiledObstacles.of(world.obstacles).signed_distance(pts, planar=False)


def horizontal_clearance(world: World, points_xy: ArrayLike) -> NDArray[np.float64]:
    """Distance (m) from points (N, 2) to the nearest obstacle footprint, heights ignored."""
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    return CompiledObstacles.of(world.obstacles).signed_distance(pts, planar=True)


def densify(points: NDArray[np.float64], step_m: float) -> NDArray[np.float64]:
    """Points along a polyline (N, D) at most ``step_m`` apart, vertices included."""
    if len(points) < 2:
        return points.copy()
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    counts = np.maximum(1, np.ceil(lengths / step_m).astype(int))
    parts = []
    for p, s, c in zip(points[:-1], seg, counts, strict=True):
        t = np.arange(c, dtype=float)[:, None] / c
        parts.append(p + t * s)
    parts.append(points[-1:])
    return np.concatenate(parts)


def polyline_clearance(
    comp: CompiledObstacles, points: NDArray[np.float64], step_m: float, near_m: float
) -> float:
    """A guaranteed lower bound on the 3D clearance of a polyline (N, 3): per segment, the exact
    horizontal clearance (a lower bound in 3D); where that is below ``near_m`` (the route may pass
    over or under an obstacle), the sampled 3D distance to the nearby obstacles minus half the
    sample step, capped at ``near_m`` for the far ones. Exact when the route passes beside the
    obstacles."""
    best = math.inf
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        planar = comp.segment_clearance_planar(a[:2], b[:2])
        seg = planar
        if planar < near_m:
            lo = np.minimum(a[:2], b[:2])
            hi = np.maximum(a[:2], b[:2])
            sub = comp.subset_near(lo, hi, pad=near_m)
            dense = densify(np.stack([a, b]), step_m)
            # in chunks: samples x obstacles arrays of a long segment through a crowded world
            # would take gigabytes at once
            chunk = max(1, _MAX_PAIRS // max(1, len(sub.boxes)))
            sampled = (
                min(
                    float(sub.signed_distance(dense[k : k + chunk], planar=False).min())
                    for k in range(0, len(dense), chunk)
                )
                - 0.5 * step_m
            )
            seg = max(planar, min(sampled, near_m))
        best = min(best, seg)
    if len(points) == 1:
        best = float(comp.signed_distance(points[:, :3], planar=False).min())
    return best


def segments_clear(
    comp: CompiledObstacles, pts: NDArray[np.float64], clearance_m: float, step_m: float = 0.0
) -> bool:
    """True if every segment of the polyline (N, 2) keeps ``clearance_m`` horizontally from
    every footprint (exact)."""
    for i in range(len(pts) - 1):
        if comp.segment_clearance_planar(pts[i, :2], pts[i + 1, :2]) < clearance_m:
            return False
    return True


def batch_segment_clearance_planar(
    comp: CompiledObstacles,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    within_m: float = math.inf,
    *,
    assume_outside: bool = False,
) -> NDArray[np.float64]:
    """Exact horizontal clearance of many segments a[i]-b[i] (S, 2) to the footprints; 0 where a
    segment touches, crosses or lies inside one. Vectorised over segments and obstacles. Polygon
    edges farther than ``within_m`` (by bounding box) are skipped, so values above ``within_m``
    are only lower-bounded by it (pass the threshold of a yes/no test). ``assume_outside`` skips
    the inside-a-footprint test when the caller knows the start points are outside."""
    n = len(a)
    best = np.full(n, np.inf)
    if n == 0:
        return best
    ab = b - a
    den = np.maximum((ab * ab).sum(1), 1e-300)  # (S,)
    if len(comp.cyl):
        c = comp.cyl[:, :2]
        rel = c[None] - a[:, None]  # (S, K, 2)
        t = np.clip((rel * ab[:, None]).sum(-1) / den[:, None], 0.0, 1.0)
        d = np.sqrt(((rel - t[..., None] * ab[:, None]) ** 2).sum(-1)) - comp.cyl[None, :, 2]
        best = np.minimum(best, d.min(axis=1))
    if len(comp.edge_a):
        p, q = comp.edge_a, comp.edge_b
        pq = q - p
        den_e = np.maximum((pq * pq).sum(1), 1e-300)  # (E,)

        def pt_seg(
            x: NDArray[np.float64],
            s0: NDArray[np.float64],
            sd: NDArray[np.float64],
            sden: NDArray[np.float64],
        ) -> NDArray[np.float64]:
            rel = x - s0
            tt = np.clip((rel * sd).sum(-1) / sden, 0.0, 1.0)
            return np.sqrt(((rel - tt[..., None] * sd) ** 2).sum(-1))

        A = a[:, None, :]
        # distances only for (segment, edge) pairs whose boxes come within ``within_m``; the
        # others are farther than that
        seg_lo = np.minimum(a, b) - within_m
        seg_hi = np.maximum(a, b) + within_m
        e_lo = np.minimum(p, q)
        e_hi = np.maximum(p, q)
        near = (
            (seg_lo[:, None, 0] <= e_hi[None, :, 0])
            & (seg_hi[:, None, 0] >= e_lo[None, :, 0])
            & (seg_lo[:, None, 1] <= e_hi[None, :, 1])
            & (seg_hi[:, None, 1] >= e_lo[None, :, 1])
        )
        si, ei = np.nonzero(near)
        d_flat = np.minimum.reduce(
            [
                pt_seg(a[si], p[ei], pq[ei], den_e[ei]),
                pt_seg(b[si], p[ei], pq[ei], den_e[ei]),
                pt_seg(p[ei], a[si], ab[si], den[si]),
                pt_seg(q[ei], a[si], ab[si], den[si]),
            ]
        )
        if len(si):
            np.minimum.at(best, si, d_flat)
            # proper crossings (only possible for pairs with overlapping boxes)
            aa, bb, pp, qq = a[si], b[si], p[ei], q[ei]
            abs_, pqs = ab[si], pq[ei]
            o1 = abs_[:, 0] * (pp[:, 1] - aa[:, 1]) - abs_[:, 1] * (pp[:, 0] - aa[:, 0])
            o2 = abs_[:, 0] * (qq[:, 1] - aa[:, 1]) - abs_[:, 1] * (qq[:, 0] - aa[:, 0])
            o3 = pqs[:, 0] * (aa[:, 1] - pp[:, 1]) - pqs[:, 1] * (aa[:, 0] - pp[:, 0])
            o4 = pqs[:, 0] * (bb[:, 1] - pp[:, 1]) - pqs[:, 1] * (bb[:, 0] - pp[:, 0])
            crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
            best[si[crossing]] = 0.0
        if assume_outside:
            return np.maximum(best, 0.0)
        # inside: even-odd rule for the start point of each segment
        cr = (p[None, :, 1] > A[..., 1]) != (q[None, :, 1] > A[..., 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_int = p[None, :, 0] + (A[..., 1] - p[None, :, 1]) * pq[None, :, 0] / pq[None, :, 1]
        hit = (cr & (A[..., 0] < x_int)).astype(np.int64)
        starts = np.flatnonzero(np.r_[True, np.diff(comp.edge_poly) != 0])
        inside = (np.add.reduceat(hit, starts, axis=1) % 2 == 1).any(axis=1)
        best[inside] = 0.0
    return np.maximum(best, 0.0)

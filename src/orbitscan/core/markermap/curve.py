"""The mapped ring as a smooth curve, and the camera's heading error and distance to it.

The confirmed balls, ordered by angle around a point inside the ring, carry a cubic spline with
the chord length as parameter: periodic (a closed ring) once no gap between neighbours is wider
than ``open_gap`` times the gaps beside it, else open through the arc mapped so far (at its
widest gap). The camera's
horizontal axis meets it at the trajectory point P_T; the heading error is the turn from the
axis onto the curve's inward normal there (counter-clockwise positive, the sign of the paper's
alpha), the distance is the horizontal distance to P_T, the curvature the curve's there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["RingCrossing", "RingCurve", "ring_curve", "widest_gap"]

_SAMPLES_PER_SEGMENT = 24


@dataclass(frozen=True, kw_only=True, slots=True)
class RingCrossing:
    """Where a horizontal camera axis meets the ring (map frame)."""

    point: tuple[float, float]  # P_T (m)
    distance_m: float  # from the camera, horizontal
    heading_error: float  # rad, counter-clockwise to the inward normal
    curvature_per_m: float  # > 0 bending away from the camera (around the object)
    arc_m: float  # P_T's arc length along the curve from its first ball (m)


@dataclass(frozen=True, kw_only=True, slots=True)
class RingCurve:
    """Dense samples of the mapped ring's spline with first and second derivatives."""

    points: NDArray[np.float64]  # (M, 2) m
    d1: NDArray[np.float64]  # (M, 2) d/ds
    d2: NDArray[np.float64]  # (M, 2)
    s: NDArray[np.float64]  # (M,) arc parameter (chord length, m)
    closed: bool
    balls: NDArray[np.float64]  # (J, 2) the ordered balls it passes through
    centre: NDArray[np.float64]  # (2,) the point inside the ring they are ordered around

    def crossing(self, camera_xy: ArrayLike, yaw: float) -> RingCrossing | None:
        """The nearest point ahead where the horizontal axis from ``camera_xy`` along ``yaw``
        (rad) enters the ring (the axis goes inwards there); None when it misses, or meets only
        the far side of an open arc."""
        c = np.asarray(camera_xy, dtype=float).reshape(2)
        d = np.array([math.cos(yaw), math.sin(yaw)])
        n_left = np.array([-d[1], d[0]])
        rel = self.points - c
        side = rel @ n_left
        along = rel @ d
        m = len(side)
        last = m if self.closed else m - 1
        idx = np.flatnonzero(np.sign(side[:last]) != np.sign(side[(np.arange(last) + 1) % m]))
        best: tuple[float, int, float] | None = None
        for k in idx:
            i, j = int(k), int((k + 1) % m)
            if side[i] == side[j]:
                continue
            t = side[i] / (side[i] - side[j])
            x = along[i] + t * (along[j] - along[i])
            if x > 0 and (best is None or x < best[0]) and self._entering(i, j, t, d):
                best = (float(x), i, float(t))
        if best is None:
            return None
        x, i, t = best
        j = (i + 1) % m
        d1 = (1 - t) * self.d1[i] + t * self.d1[j]
        d2 = (1 - t) * self.d2[i] + t * self.d2[j]
        point = (1 - t) * self.points[i] + t * self.points[j]
        tangent = d1 / (np.linalg.norm(d1) + 1e-12)
        normal = np.array([-tangent[1], tangent[0]])
        if normal @ d < 0:
            normal = -normal  # inward: away from the camera
        kappa = float(d1[0] * d2[1] - d1[1] * d2[0]) / (float(np.linalg.norm(d1)) ** 3 + 1e-12)
        left = np.array([-tangent[1], tangent[0]])
        kappa *= 1.0 if left @ normal > 0 else -1.0
        heading_error = math.atan2(float(d[0] * normal[1] - d[1] * normal[0]), float(d @ normal))
        s_here = float(self.s[i] + t * (self.s[1] - self.s[0]))  # uniform samples
        return RingCrossing(
            point=(float(point[0]), float(point[1])),
            distance_m=x,
            heading_error=heading_error,
            curvature_per_m=kappa,
            arc_m=s_here,
        )

    def nearest(self, xy: ArrayLike) -> tuple[float, tuple[int, int]] | None:
        """The horizontal distance (m) from ``xy`` to the curve's nearest point (the foot of
        the perpendicular: where an axis along the curve's normal meets it), and the two balls
        (rows of ``balls``) the foot lies between; None when that point is an end of an open
        arc (the curve may go on, unmapped, past it)."""
        p = np.asarray(xy, dtype=float).reshape(2)
        d2 = ((self.points - p) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        if not self.closed and (k == 0 or k == len(self.points) - 1):
            return None
        m = len(self.points)
        best = math.sqrt(float(d2[k]))
        # the foot lies on one of the two chords beside the nearest sample
        for j in ((k - 1) % m, (k + 1) % m) if self.closed else (k - 1, k + 1):
            a, b = self.points[k], self.points[j]
            ab = b - a
            t = min(1.0, max(0.0, float((p - a) @ ab) / (float(ab @ ab) + 1e-18)))
            best = min(best, float(np.linalg.norm(a + t * ab - p)))
        # the knots' arc parameters: the chord lengths between the balls (as ring_curve)
        pts = np.vstack([self.balls, self.balls[:1]]) if self.closed else self.balls
        knots = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        n = len(self.balls)
        i = min(int(np.searchsorted(knots, self.s[k], side="right")) - 1, len(knots) - 2)
        return best, (i % n, (i + 1) % n)

    def _entering(self, i: int, j: int, t: float, d: NDArray[np.float64]) -> bool:
        """Whether direction ``d`` goes into the ring where it crosses samples i..j."""
        point = (1 - t) * self.points[i] + t * self.points[j]
        tangent = (1 - t) * self.d1[i] + t * self.d1[j]
        normal = np.array([-tangent[1], tangent[0]])
        if normal @ (self.centre - point) < 0:
            normal = -normal  # towards the inside
        return bool(normal @ d > 0)


def widest_gap(balls_xy: ArrayLike, centre_xy: ArrayLike) -> tuple[float, NDArray[np.intp]]:
    """How open the ring of balls is: ordered by angle around ``centre_xy``, the largest
    ratio of a gap between neighbours (m) to the mean of the two gaps beside it (inf for fewer
    than 4 balls, or when an angle between neighbours exceeds pi), where that gap is, and the
    order. A ball not yet mapped makes a ratio of about 2; an ellipse's or a hand-laid ring's
    spacing changes more slowly."""
    b = np.asarray(balls_xy, dtype=float).reshape(-1, 2)
    c = np.asarray(centre_xy, dtype=float).reshape(2)
    ang = np.arctan2(b[:, 1] - c[1], b[:, 0] - c[0])
    order = np.argsort(ang)
    if len(b) < 4:
        return math.inf, order
    a = ang[order]
    if np.diff(np.r_[a, a[0] + 2 * math.pi]).max() >= math.pi:
        return math.inf, order
    p = b[order]
    gaps = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)  # gap k: ball k to k + 1
    beside = 0.5 * (np.roll(gaps, 1) + np.roll(gaps, -1))
    return float(np.max(gaps / np.maximum(beside, 1e-9))), order


def ring_curve(balls_xy: ArrayLike, centre_xy: ArrayLike, *, open_gap: float) -> RingCurve | None:
    """The spline through ``balls_xy`` (J, 2) ordered around ``centre_xy``; None below 3 balls.

    Examples
    --------
    >>> a = np.radians(np.arange(0, 360, 45))
    >>> ring = ring_curve(np.c_[2 * np.cos(a), 2 * np.sin(a)], (0, 0), open_gap=1.6)
    >>> x = ring.crossing((0.0, -4.0), math.pi / 2)
    >>> round(x.distance_m, 2), round(abs(x.heading_error), 4), ring.closed
    (2.0, 0.0, True)
    >>> round(x.curvature_per_m, 2)  # 1/R = 0.5: the spline through 8 knots bends a little more
    0.53
    """
    from scipy.interpolate import CubicSpline

    b = np.asarray(balls_xy, dtype=float).reshape(-1, 2)
    if len(b) < 3:
        return None
    gap, order = widest_gap(b, centre_xy)
    b = b[order]
    closed = bool(gap <= open_gap)
    if not closed:
        # open the ring at its widest gap (m)
        k = int(np.argmax(np.linalg.norm(np.roll(b, -1, axis=0) - b, axis=1)))
        b = np.roll(b, -(k + 1), axis=0)
    pts = np.vstack([b, b[:1]]) if closed else b
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(seg < 1e-6):
        return None
    s = np.r_[0.0, np.cumsum(seg)]
    spline = CubicSpline(s, pts, bc_type="periodic" if closed else "not-a-knot")
    n = _SAMPLES_PER_SEGMENT * (len(pts) - 1)
    t = np.linspace(0.0, s[-1], n, endpoint=not closed)
    return RingCurve(
        points=spline(t),
        d1=spline(t, 1),
        d2=spline(t, 2),
        s=t,
        closed=closed,
        balls=b,
        centre=np.asarray(centre_xy, dtype=float).reshape(2),
    )

"""Trajectory segmentation by turning angle (seed 003, §6.1, eq. 6-1).

At each point p(t) of a track the seed measures the change of direction between the forward
vector V_f(t) = p(t + k) - p(t) and the backward vector V_b(t) = p(t) - p(t - k):

    alpha(t) = acos(V_f(t) . V_b(t) / (|V_f(t)| |V_b(t)|))            (6-1)

(the seed prints only |V_f| in the denominator; the angle needs both norms). A straight segment
has alpha ~ 0 everywhere; points where alpha exceeds a threshold belong to a turn. Here the
neighbours are taken a fixed arc length away, not a fixed number of samples, so the measure does
not depend on the car's speed or the frame rate; the sign of the cross product says left or right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SegmentationParams",
    "TrackSegment",
    "latest_motion",
    "segment_track",
    "turning_angles",
]

Motion = Literal["straight", "turn"]


@dataclass(frozen=True, kw_only=True, slots=True)
class SegmentationParams:
    """How far the neighbours of eq. 6-1 are taken, and when a point is in a turn."""

    spacing_m: float = 3.0  # a car turning on an 8 m radius turns ~21 deg in 3 m
    turn_threshold: float = math.radians(6.0)  # well above the filter's heading noise on a straight
    min_segment_points: int = 2  # shorter runs of a kind are merged into their neighbours

    def __post_init__(self) -> None:
        if not self.spacing_m > 0:
            raise ValueError(f"spacing_m must be > 0, got {self.spacing_m}")
        if not 0 < self.turn_threshold < math.pi:
            raise ValueError(f"turn_threshold must be in (0, pi) rad, got {self.turn_threshold}")
        if self.min_segment_points < 1:
            raise ValueError(f"min_segment_points must be >= 1, got {self.min_segment_points}")


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackSegment:
    """Points ``start`` to ``end`` (inclusive) of a track, straight or turning; ``turn`` is the
    signed heading change over the segment (rad, positive left)."""

    kind: Motion
    start: int
    end: int
    turn: float


def _arc_lengths(points: NDArray[np.float64]) -> NDArray[np.float64]:
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def turning_angles(
    points_in_world: ArrayLike, params: SegmentationParams | None = None
) -> NDArray[np.float64]:
    """Signed eq. 6-1 angle (rad, positive left) at every point of an (N, 2) track.

    Points closer than ``spacing_m`` to either end of the track get NaN (no neighbour).

    >>> t = np.linspace(0, 20, 21)
    >>> a = turning_angles(np.column_stack([t, 0 * t]))
    >>> bool(np.nanmax(np.abs(a)) < 1e-9)
    True
    """
    p = np.asarray(points_in_world, float)[:, :2]
    params = params or SegmentationParams()
    n = len(p)
    out = np.full(n, np.nan)
    if n < 3:
        return out
    s = _arc_lengths(p)
    d = params.spacing_m
    ahead = np.searchsorted(s, s + d, side="left")
    behind = np.searchsorted(s, s - d, side="right") - 1
    ok = (ahead < n) & (behind >= 0)
    idx = np.nonzero(ok)[0]
    vf = p[ahead[idx]] - p[idx]
    vb = p[idx] - p[behind[idx]]
    nf = np.linalg.norm(vf, axis=1)
    nb = np.linalg.norm(vb, axis=1)
    good = (nf > 0) & (nb > 0)
    cos = np.sum(vf * vb, axis=1)[good] / (nf[good] * nb[good])
    cross = (vb[:, 0] * vf[:, 1] - vb[:, 1] * vf[:, 0])[good]
    out[idx[good]] = np.sign(cross) * np.arccos(np.clip(cos, -1.0, 1.0))
    return out


def segment_track(
    points_in_world: ArrayLike, params: SegmentationParams | None = None
) -> list[TrackSegment]:
    """Split an (N, 2) track into straight and turning segments by eq. 6-1.

    Ends without a neighbour take the kind of the nearest measured point; runs shorter than
    ``min_segment_points`` join the segment before them.

    >>> t = np.linspace(0, 30, 31)
    >>> [s.kind for s in segment_track(np.column_stack([t, 0 * t]))]
    ['straight']
    """
    params = params or SegmentationParams()
    p = np.asarray(points_in_world, float)[:, :2]
    a = turning_angles(p, params)
    n = len(p)
    if n == 0:
        return []
    known = np.isfinite(a)
    if not known.any():
        return [TrackSegment(kind="straight", start=0, end=n - 1, turn=0.0)]
    fill = np.interp(np.arange(n), np.nonzero(known)[0], np.abs(a[known]))
    turning = fill > params.turn_threshold
    runs: list[list[int]] = []  # [start, end, is_turn]
    for i, t in enumerate(turning):
        if runs and runs[-1][2] == int(t):
            runs[-1][1] = i
        else:
            runs.append([i, i, int(t)])
    merged: list[list[int]] = []
    for r in runs:
        if merged and (r[1] - r[0] + 1 < params.min_segment_points or merged[-1][2] == r[2]):
            merged[-1][1] = r[1]
        else:
            merged.append(r)
    return [
        TrackSegment(
            kind="turn" if t else "straight", start=i0, end=i1, turn=_heading_change(p, i0, i1)
        )
        for i0, i1, t in merged
    ]


def _heading_change(p: NDArray[np.float64], i0: int, i1: int) -> float:
    """Summed signed heading change (rad) along points i0..i1."""
    seg = p[max(i0 - 1, 0) : i1 + 2]
    d = np.diff(seg, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-6]
    if len(d) < 2:
        return 0.0
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return float(h[-1] - h[0])


def latest_motion(
    points_in_world: ArrayLike, params: SegmentationParams | None = None
) -> tuple[Motion, float]:
    """Online form: the kind of motion at the newest point of a track, and its eq. 6-1 angle.

    The newest point has no forward neighbour, so the angle is measured at the point
    ``spacing_m`` back, with the newest point as its forward neighbour: the answer lags the car
    by one spacing (about 0.3 s at 10 m/s). Too short a track is straight with angle 0.
    """
    params = params or SegmentationParams()
    p = np.asarray(points_in_world, float)[:, :2]
    if len(p) < 3:
        return "straight", 0.0
    s = _arc_lengths(p)
    d = params.spacing_m
    mid = int(np.searchsorted(s, s[-1] - d, side="right")) - 1
    back = int(np.searchsorted(s, s[mid] - d, side="right")) - 1
    if mid <= 0 or back < 0 or mid == len(p) - 1:
        return "straight", 0.0
    vf, vb = p[-1] - p[mid], p[mid] - p[back]
    nf, nb = float(np.linalg.norm(vf)), float(np.linalg.norm(vb))
    if nf == 0 or nb == 0:
        return "straight", 0.0
    ang = math.acos(max(-1.0, min(1.0, float(vf @ vb) / (nf * nb))))
    ang = math.copysign(ang, float(vb[0] * vf[1] - vb[1] * vf[0]))
    return ("turn" if abs(ang) > params.turn_threshold else "straight"), ang

"""Turn smoothing shared by every planner: spikes dropped, corners rounded by circular fillets,
and the speed per leg that the fillet radii allow."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.validate import heading_changes

__all__ = ["corner_speeds", "drop_spikes", "fillet_corners"]


def _fillet_points(
    a: NDArray[np.float64],
    v: NDArray[np.float64],
    b: NDArray[np.float64],
    radius_m: float,
    max_step_rad: float,
    tangent_cap_m: float,
) -> tuple[NDArray[np.float64], float]:
    """Points replacing corner ``v`` (between ``a`` and ``b``) by a circular arc of at most
    ``radius_m`` tangent to both legs, chords at most ``max_step_rad`` apart. Returns the points
    and the radius used (smaller than asked when the legs are too short)."""
    la, lb = float(np.linalg.norm(v - a)), float(np.linalg.norm(b - v))
    if la < 1e-9 or lb < 1e-9:
        return v[None, :], math.inf
    u1 = (v - a) / la
    u2 = (b - v) / lb
    cos_t = float(np.clip(np.dot(u1, u2), -1.0, 1.0))
    theta = math.acos(cos_t)
    if theta < 1e-6:
        return v[None, :], math.inf
    half = theta / 2
    tan_len = radius_m * math.tan(half)
    if tan_len > tangent_cap_m:
        tan_len = tangent_cap_m
        radius_m = tan_len / math.tan(half)
    p_in = v - u1 * tan_len
    p_out = v + u2 * tan_len
    n = max(1, math.ceil(theta / max_step_rad))
    bis = u2 - u1
    bis /= np.linalg.norm(bis)
    center = v + bis * (radius_m / math.cos(half))
    r1 = p_in - center
    r2 = p_out - center
    # slerp between r1 and r2 (angle theta around the centre)
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    sin_t = math.sin(theta)
    if sin_t < 1e-9:
        arc = p_in + s * (p_out - p_in)
    else:
        arc = center + (np.sin((1 - s) * theta) * r1 + np.sin(s * theta) * r2) / sin_t
    return arc, radius_m


def fillet_corners(
    pts: NDArray[np.float64],
    radius_m: float,
    *,
    max_step_rad: float,
    accept: Any = None,
    min_radius_m: float = 0.05,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Round every corner of a polyline (N, D) with a circular arc of ``radius_m`` (or less where
    the legs are short), discretised so that the heading changes by at most ``max_step_rad`` per
    vertex. ``accept(points) -> bool`` may reject an arc (e.g. too close to an obstacle); the
    radius is then halved until accepted or below ``min_radius_m``.

    Returns the new points and, per corner of the input, the radius used (inf for straight).
    """
    if len(pts) < 3:
        return pts.copy(), np.zeros(0)
    out = [pts[0]]
    radii = []
    legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    for i in range(1, len(pts) - 1):
        cap = 0.5 * min(legs[i - 1], legs[i])
        r = radius_m
        prev_end = out[-1]
        while True:
            arc, used = _fillet_points(pts[i - 1], pts[i], pts[i + 1], r, max_step_rad, cap)
            if accept is None or accept(np.vstack([prev_end[None, :], arc, pts[i + 1][None, :]])):
                break
            if r <= min_radius_m:
                break
            r = max(min_radius_m, min(r, used) / 2)
        out.extend(arc)
        radii.append(used)
    out.append(pts[-1])
    arr = np.array(out)
    # drop duplicates (consecutive points closer than 1 mm)
    keep = np.ones(len(arr), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(arr, axis=0), axis=1) > 1e-6
    keep[-1] = True
    return arr[keep], np.array(radii)


def drop_spikes(points: NDArray[np.float64], max_turn_rad: float) -> NDArray[np.float64]:
    """Remove duplicate points and vertices where the path doubles back (turn > ``max_turn_rad``),
    which no fillet can round; the resulting shortcut is validated like everything else."""

    def dedupe(p: NDArray[np.float64]) -> NDArray[np.float64]:
        out = [p[0]]
        for q in p[1:]:
            if float(np.linalg.norm(q - out[-1])) > 1e-9:
                out.append(q)
        if len(out) == 1:
            out.append(p[-1])
        out[-1] = p[-1]  # keep the exact end point
        return np.array(out)

    pts = dedupe(points)
    while len(pts) > 2:
        turns = heading_changes(pts)
        if len(turns) != len(pts) - 2 or turns.max() <= max_turn_rad:
            break
        pts = dedupe(np.delete(pts, int(np.argmax(turns)) + 1, axis=0))
    return pts


def corner_speeds(pts: NDArray[np.float64], params: AvoidParams) -> NDArray[np.float64]:
    """Speed per leg: cruise, lowered on arc chords to sqrt(a_lat * R) of the arc they belong to
    (R estimated from chord length and heading change), never below ``params.min_speed_m_s``."""
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    speeds = np.full(len(pts), params.cruise_speed_m_s)
    turns = heading_changes(pts)
    for i, th in enumerate(turns):  # vertex i + 1
        if th < 1e-3:
            continue
        chord = min(lengths[i], lengths[i + 1])
        radius = chord / (2 * math.sin(max(th, 1e-6) / 2))
        v = math.sqrt(params.max_lateral_accel_m_s2 * radius)
        speeds[i + 1] = min(speeds[i + 1], v)
        speeds[i] = min(speeds[i], v)
    return np.maximum(speeds, params.min_speed_m_s)

"""Least-squares circle through ground points, and the convex hull the local fit walks along."""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["convex_hull_order", "fit_circle"]

_EPS: Final = 1e-9


def fit_circle(points: ArrayLike) -> tuple[NDArray[np.float64], float, float]:
    """Least-squares circle through 2D points (N >= 3): (centre, radius, RMS residual).

    Algebraic (Kasa) fit refined by a few Gauss-Newton steps on the geometric distance.

    >>> t = np.linspace(0, 1, 5)
    >>> c, r, res = fit_circle(np.c_[2 + 3 * np.cos(t), -1 + 3 * np.sin(t)])
    >>> np.round(c, 6).tolist(), round(r, 6), res < 1e-9
    ([2.0, -1.0], 3.0, True)
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        raise ValueError(f"a circle needs at least 3 points, got {len(p)}")
    mean = p.mean(axis=0)
    q = p - mean
    a = np.c_[2 * q, np.ones(len(q))]
    b = (q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 0.0))
    for _ in range(5):
        d = q - c
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist < _EPS, _EPS, dist)
        res = dist - r
        jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c = c + step[:2]
        r = r + step[2]
    res = np.linalg.norm(q - c, axis=1) - r
    return c + mean, abs(float(r)), float(np.sqrt(np.mean(res**2)))


def convex_hull_order(p: NDArray[np.float64]) -> list[int]:
    """Indices of the convex hull of 2D points, counter-clockwise (monotone chain)."""
    idx = sorted(range(len(p)), key=lambda k: (p[k, 0], p[k, 1]))
    if len(idx) <= 2:
        return idx

    def cross(o: int, a: int, b: int) -> float:
        return float(
            (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])
        )

    lower: list[int] = []
    for k in idx:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], k) <= 0:
            lower.pop()
        lower.append(k)
    upper: list[int] = []
    for k in reversed(idx):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], k) <= 0:
            upper.pop()
        upper.append(k)
    return lower[:-1] + upper[:-1]

"""The robust circle fit of pixel points (marker edges): Kasa fits with outlier rejection, then
Gauss-Newton on the geometric distance (compiled; one fit per row of a batch)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.markers.kernels.fit import robust_fit
from orbitscan.core.markers.view import contiguous_bool, contiguous_f64


@dataclass(frozen=True, kw_only=True, slots=True)
class CircleFit:
    """Result of :func:`fit_circle_robust`; falsy when the fit failed (``reason`` says why)."""

    u: float
    v: float
    radius: float
    rms: float
    n_inliers: int
    reason: str = ""

    def __bool__(self) -> bool:
        return not self.reason

    @classmethod
    def failed(cls, reason: str) -> CircleFit:
        """A failed fit carrying ``reason``."""
        return cls(
            u=math.nan, v=math.nan, radius=math.nan, rms=math.nan, n_inliers=0, reason=reason
        )


def robust_fit_batch(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    valid: NDArray[np.bool_],
    iterations: int = 3,
    gn_steps: int = 2,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.float64],
]:
    """Kasa fits with residual-based outlier rejection, then Gauss-Newton geometric refinement.

    One fit per row of the (n, m) point sets (compiled loop). The first Kasa fit keeps its best
    75 % of the points, later ones a 3-MAD band; Gauss-Newton on the geometric distance removes
    the algebraic fit's bias on arcs. Returns centre x, y, radius, inlier mask (n, m) and rms
    geometric residual of the inliers.
    """
    return robust_fit(  # type: ignore[no-any-return]
        contiguous_f64(x),
        contiguous_f64(y),
        contiguous_bool(valid),
        int(iterations),
        int(gn_steps),
    )


def fit_circle_robust(points: ArrayLike, *, iterations: int = 6) -> CircleFit:
    """Robust least-squares circle through 2D points (N, 2), in pixels.

    An algebraic (Kasa) fit with residual-based outlier rejection, refined by Gauss-Newton on the
    geometric distance. Returns a falsy :class:`CircleFit` for fewer than 3 points or collinear
    points.

    >>> t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    >>> f = fit_circle_robust(np.c_[3 + 5 * np.cos(t), -2 + 5 * np.sin(t)])
    >>> bool(f), round(f.u, 6), round(f.v, 6), round(f.radius, 6)
    (True, 3.0, -2.0, 5.0)
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 3 or not np.all(np.isfinite(p)):
        return CircleFit.failed("need at least 3 finite points")
    spread = float(np.ptp(p, axis=0).max())
    centred = p - p.mean(axis=0)
    if spread <= 0 or np.linalg.svd(centred, compute_uv=False)[-1] < 1e-9 * max(
        spread, 1.0
    ) * math.sqrt(len(p)):
        return CircleFit.failed("points are collinear")
    cx, cy, r, inl, rms = robust_fit_batch(
        p[None, :, 0], p[None, :, 1], np.ones((1, len(p)), bool), iterations
    )
    if not (np.isfinite(cx[0]) and np.isfinite(r[0]) and r[0] > 0):
        return CircleFit.failed("fit did not converge")
    return CircleFit(
        u=float(cx[0]),
        v=float(cy[0]),
        radius=float(r[0]),
        rms=float(rms[0]),
        n_inliers=int(inl.sum()),
    )


# ------------------------------------------------------------------------------------------------

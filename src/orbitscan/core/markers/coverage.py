"""A candidate's coverage (marker chroma per unit brightness, scaled from the ground's to its
own) and its angular harmonics: shape tests of the default detector that a sphere's shading and
a cast shadow leave unchanged (:mod:`orbitscan.core.markers.refine`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.view import ImageView

F64 = NDArray[np.float64]


def coverage_harmonics(
    view: ImageView,
    cal: MarkerCalibration,
    t: DetectorTuning,
    fu: F64,
    fv: F64,
    fr: F64,
    orders: tuple[int, ...],
) -> F64:
    """The angular harmonics of the given orders m of each candidate's coverage (n, len(orders)):
    |sum c (z - z0)^m| / sum c |z - z0|^m about the coverage's centroid z0 (:func:`coverage`);
    0 for a disc, a square's 4th ~0.43, an elongated shape's 2nd large. 0 where the window is
    cut by the border."""
    out = np.zeros((fr.size, len(orders)))
    for i in range(fr.size):
        got = coverage(view, cal, t, float(fu[i]), float(fv[i]), float(fr[i]))
        if got is None:
            continue
        cover, xx, yy = got
        mass = cover.sum()
        z = (xx - (cover * xx).sum() / mass) + 1j * (yy - (cover * yy).sum() / mass)
        for j, m in enumerate(orders):
            zm = z**m
            out[i, j] = abs((cover * zm).sum()) / max(float((cover * np.abs(zm)).sum()), 1e-9)
    return out


def coverage(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, u: float, v: float, r: float
) -> tuple[F64, F64, F64] | None:
    """A candidate's coverage in [0, 1] inside ``corner_reach`` r, and the pixels' offsets x,
    y (px) from (u, v); None when its window is cut by the border or holds no coverage.

    Chroma is the pixel along the marker's chroma direction per unit of brightness (a sphere's
    shading and a shadow scale a pixel as a whole); the candidate's own is the median inside
    0.6 r, the ground's the median of the ring from ``corner_reach`` r out by
    ``corner_ground_rel``. Coverage is the chroma scaled from the ground's to the own.
    """
    if not math.isfinite(r):
        return None
    outer = t.corner_reach * (1.0 + t.corner_ground_rel)
    half = math.ceil(outer * r + 1.0)
    x0, y0 = round(u) - half, round(v) - half
    x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
    if x0 < 0 or y0 < 0 or x1 > view.width or y1 > view.height:
        return None
    px = view.rgb8(view.array[y0:y1, x0:x1]).astype(np.float64)
    chroma = (px @ cal.chroma_direction) / (px.sum(axis=-1) + t.corner_dark)
    yy, xx = np.mgrid[y0 - v : y1 - v, x0 - u : x1 - u]
    rho = np.hypot(xx, yy)
    own = float(np.median(chroma[rho <= 0.6 * r]))
    ground = float(np.median(chroma[(rho >= t.corner_reach * r) & (rho <= outer * r)]))
    cover = np.clip((chroma - ground) / max(own - ground, 1e-3), 0.0, 1.0)
    cover[rho > t.corner_reach * r] = 0.0
    if cover.sum() <= 0:
        return None
    return cover, xx, yy

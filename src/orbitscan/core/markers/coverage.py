"""A candidate's coverage (marker chroma per unit brightness, scaled from the ground's to its
own) and its angular harmonics: shape tests of the default detector that a sphere's shading and
a cast shadow leave unchanged (:mod:`orbitscan.core.markers.acceptance`,
:mod:`orbitscan.core.markers.shape_tests`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.kernels.cover import (
    coverage_figures,
    coverage_harmonics_of,
    coverage_window,
)
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.view import ImageView, contiguous_f64

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CoverageShape:
    """The shape figures of each candidate's coverage (n,), 0 where the border cuts its disc
    (partial balls are left to the edge tests).

    ``a4``: the 4th angular harmonic weighted by ``|z|^4`` (:func:`coverage_harmonics`);
    ``a4_near``: the same weighted by ``|z|^2`` (less weight on the ground ring's noise at
    1-1.4 r, where a square's corners lie within 1.2 r); ``a2_extra``: the 2nd harmonic beyond
    the stretch perspective can give a sphere's image there (the ellipse elongated away from
    the image centre, :func:`perspective_a2`); ``noise``: the ground's chroma scatter beyond ``corner_reach`` r
    (its median absolute deviation, as a standard deviation) over the candidate's contrast to
    its median; ``noise_local``: the same with each of ``faint_sectors`` sectors' deviations
    taken about that sector's own median where ``noise`` is over ``faint_max_noise`` and the
    sectors' brightness medians span ``faint_split_ratio`` or more (a ring across a shadow's
    edge holds two grounds, whose difference is no scatter), else ``noise``; ``fill``: the coverage's sum over the fitted disc's area (~1 for a ball, whose
    coverage is its disc; far less for a circle fitted around a smaller shape); ``notch``:
    the least of ``notch_sectors`` equal sectors' mean coverage in the ring ``notch_inner``
    to ``notch_outer`` r about the fitted centre over their median (:func:`sector_floor`; ~1
    for a ball, whose outline is convex; low for a notched or lobed blob, whose outline cuts
    into the circle, and for a ball whose coverage lost a side, to an object in front or to
    its own dark side);
    ``notch_depth``: where ``notch`` is under ``min_notch``, the deepest concavity of the
    coverage's outline in radii (:func:`concavity_depth`; 0 elsewhere): a lost side leaves the
    outline convex, a notch does not.
    """

    a4: F64
    a4_near: F64
    a2_extra: F64
    noise: F64
    noise_local: F64
    fill: F64
    notch: F64
    notch_depth: F64


def relative_chroma(rgb: NDArray[Any], calibration: MarkerCalibration, dark: float) -> F64:
    """Each RGB pixel's chroma along the marker's chroma direction per unit of brightness
    (R + G + B + ``dark``; ``dark`` keeps dark noise from blowing up): a sphere's shading and a
    sun shadow scale a pixel as a whole and leave it unchanged, where a ground of the marker's hue
    but less saturated reads lower than the ball however the two are lit."""
    px = np.asarray(rgb, np.float64)
    out: F64 = (px @ calibration.chroma_direction) / (px.sum(axis=-1) + dark)
    return out


def coverage_shape(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, fu: F64, fv: F64, fr: F64
) -> CoverageShape:
    """:class:`CoverageShape` of each candidate (centres ``fu, fv``, radii ``fr``; px)."""
    n = fr.size
    a4, a4_near, a2_extra, noise, noise_local, fill = (np.zeros(n) for _ in range(6))
    notch, notch_depth = np.ones(n), np.zeros(n)
    cx0, cy0 = 0.5 * (view.width - 1), 0.5 * (view.height - 1)
    f_min = t.f_min_diag * math.hypot(view.width, view.height)
    for i in range(n):
        u, v, r = float(fu[i]), float(fv[i]), float(fr[i])
        got = _coverage(view, cal, t, u, v, r)
        if got is None:
            continue
        cover, dx0, dy0, noise[i], noise_local[i], step = got
        ring = (t.notch_inner * r, t.notch_outer * r)
        mass, a4[i], a4_near[i], c2_re, c2_im, notch[i] = coverage_figures(
            cover, dx0, dy0, *ring, t.notch_sectors, step
        )
        fill[i] = mass / (math.pi * r**2)
        if notch[i] < t.min_notch:
            notch_depth[i] = concavity_depth(cover, r / step, t)
        psi = math.atan2(v - cy0, u - cx0)
        off_axis = math.atan(math.hypot(u - cx0, v - cy0) / f_min)
        c2 = complex(c2_re, c2_im)
        a2_extra[i] = _beyond(c2 * complex(math.cos(2 * psi), -math.sin(2 * psi)), off_axis, t)
    return CoverageShape(
        a4=a4,
        a4_near=a4_near,
        a2_extra=a2_extra,
        noise=noise,
        noise_local=noise_local,
        fill=fill,
        notch=notch,
        notch_depth=notch_depth,
    )


def concavity_depth(cover: F64, r: float, t: DetectorTuning) -> float:
    """The deepest concavity (convexity defect) of a coverage's outline, in radii ``r``: the
    outline is its ``notch_level`` level line, drawn at ``notch_upsample`` times the pixel
    resolution after a Gaussian blur of ``notch_blur_rel`` r (so that pixel steps and noise
    read no depth), the largest region's; 0 without one."""
    k = t.notch_upsample
    up = cv2.resize(cover.astype(np.float32), None, fx=k, fy=k, interpolation=cv2.INTER_LINEAR)
    up = cv2.GaussianBlur(up, (0, 0), t.notch_blur_rel * r * k)
    mask = (up >= t.notch_level).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return 0.0
    outline = max(contours, key=cv2.contourArea)
    if len(outline) < 4:
        return 0.0
    try:
        defects = cv2.convexityDefects(outline, cv2.convexHull(outline, returnPoints=False))
    except cv2.error:  # an outline that crosses itself
        return 0.0
    if defects is None or defects.size == 0:
        return 0.0
    return float(defects.reshape(-1, 4)[:, 3].max()) / 256.0 / (r * k)


def sector_floor(cover: F64, xx: F64, yy: F64, inner: float, outer: float, sectors: int) -> float:
    """The least of ``sectors`` equal sectors' mean coverage in the ring from ``inner`` to
    ``outer`` px about (0, 0) (pixel offsets ``xx, yy``, px), over the median sector's; sectors
    holding no pixel are left out (1 when none holds one, or the median is 0)."""
    d2 = xx * xx + yy * yy
    ring = (d2 >= inner * inner) & (d2 <= outer * outer)
    ang = np.arctan2(yy[ring], xx[ring])
    k = ((ang + math.pi) * (sectors / (2.0 * math.pi))).astype(np.intp)
    np.minimum(k, sectors - 1, out=k)
    count = np.bincount(k, minlength=sectors)
    held = count > 0
    if not held.any():
        return 1.0
    mean = np.bincount(k, weights=cover[ring], minlength=sectors)[held] / count[held]
    mid = _median(mean)
    return float(mean.min()) / mid if mid > 0 else 1.0


def perspective_a2(off_axis: float, elong_slack: float) -> float:
    """The largest coverage 2nd harmonic a sphere's image reads ``off_axis`` rad from the
    optical axis: an ellipse of axis ratio k = (1 + e) / (1 - e)-ish with the stretch
    e = (1 - cos) / (1 + cos) + slack (as the edge fit allows), whose harmonic is
    ((1 + e)^2 - 1) / ((1 + e)^2 + 1)."""
    c = math.cos(off_axis)
    k = (1.0 + (1.0 - c) / (1.0 + c) + elong_slack) ** 2
    return (k - 1.0) / (k + 1.0)


def _beyond(c2_radial: complex, off_axis: float, t: DetectorTuning) -> float:
    """The part of a 2nd harmonic (rotated so that the direction from the image centre is
    real) that perspective cannot give: its radial part beyond [0, perspective_a2] and all of
    its tangential part."""
    re = c2_radial.real
    re_left = re - min(max(re, 0.0), perspective_a2(off_axis, t.elong_slack))
    return math.hypot(re_left, c2_radial.imag)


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
    0 for a disc, a square's 4th ~0.43, an elongated shape's 2nd large. 0 where the border cuts
    the disc (:func:`coverage`)."""
    out = np.zeros((fr.size, len(orders)))
    m = np.asarray(orders, np.int64)
    for i in range(fr.size):
        got = _coverage(view, cal, t, float(fu[i]), float(fv[i]), float(fr[i]))
        if got is not None:
            out[i] = coverage_harmonics_of(got[0], got[1], got[2], m, got[5])
    return out


def coverage(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, u: float, v: float, r: float
) -> tuple[F64, F64, F64] | None:
    """A candidate's coverage in [0, 1] inside ``corner_reach`` r, and its pixels' offsets x,
    y (px) from (u, v); None when the border cuts its disc or the window holds no coverage
    (:func:`_coverage`, without the noise; its pixels are every s-th of the frame's)."""
    got = _coverage(view, cal, t, u, v, r)
    if got is None:
        return None
    cover, dx0, dy0, _, _, step = got
    h, w = cover.shape
    yy, xx = np.meshgrid(dy0 + step * np.arange(h), dx0 + step * np.arange(w), indexing="ij")
    return cover, xx, yy


def _coverage(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, u: float, v: float, r: float
) -> tuple[F64, float, float, float, float, int] | None:
    """A candidate's coverage in [0, 1] inside ``corner_reach`` r, its pixel (0, 0)'s offset
    x, y (px) from (u, v), the ground ring's chroma scatter over the contrast, pooled and by
    sector (the noise and noise_local of :class:`CoverageShape`), and its pixel pitch (px):
    every ``r // coverage_grid_px``-th pixel (or every one), so that a large ball's window
    costs what a ball of 10-20 px does (its figures are those of a disc of that many pixels
    either way). None when the border cuts its disc or ``corner_border_px`` beyond, or the
    window holds no coverage (a window cut farther out is used as far as it goes).

    Chroma is the pixel along the marker's chroma direction per unit of brightness (a sphere's
    shading and a shadow scale a pixel as a whole, :func:`relative_chroma`); the candidate's
    own is the median inside 0.6 r, the ground's the median of the ring from ``corner_reach``
    r out by ``corner_ground_rel``. Coverage is the chroma scaled from the ground's to the own
    (the compiled :func:`~orbitscan.core.markers.kernels.cover.coverage_window`).
    """
    if not math.isfinite(r):
        return None
    outer = t.corner_reach * (1.0 + t.corner_ground_rel)
    half = math.ceil(outer * r + 1.0)
    x0, y0 = round(u) - half, round(v) - half
    x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
    if x0 < 0 or y0 < 0 or x1 > view.width or y1 > view.height:
        # a whole ball near the border: the window is cut beyond its edge, where the coverage
        # is the ground's 0 (an orange ball in a shadow 5 px from the border, unseen seed 607)
        reach = r + t.corner_border_px
        if min(u - reach, v - reach, view.width - 1 - u - reach, view.height - 1 - v - reach) < 0:
            return None
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, view.width), min(y1, view.height)
    if view.array.dtype == np.uint8:
        arr, ch, bx, by = view.array, np.asarray(view.rgb_index, np.int64), x0, y0
    else:
        arr, ch, bx, by = view.rgb8(view.array[y0:y1, x0:x1]), np.arange(3), 0, 0
    direction = contiguous_f64(cal.chroma_direction)
    step = max(1, int(r // t.coverage_grid_px))
    cover, noise, noise_local = coverage_window(
        arr, ch, bx, by, -(-(y1 - y0) // step), -(-(x1 - x0) // step), x0 - u, y0 - v, r,
        direction, t.corner_dark, t.corner_reach, outer, t.faint_sectors, t.faint_split_ratio,
        t.faint_max_noise, step,
    )  # fmt: skip
    if cover.sum() <= 0:
        return None
    return cover, x0 - u, y0 - v, noise, noise_local, step


def _median(a: F64) -> float:
    """``np.median`` of a 1-d array (the same value; a partition, without its overheads, which
    cost more than the partition on these small windows); nan when empty."""
    n = a.size
    if n == 0:
        return math.nan
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    part = np.partition(a, (k - 1, k))
    return 0.5 * (float(part[k - 1]) + float(part[k]))

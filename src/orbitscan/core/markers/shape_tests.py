"""The fine stage's shape tests on the survivors: the marker colour going on past the circle
(a rounded end) and the coverage's corners, elongation and faintness."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration, marker_mask
from orbitscan.core.markers.coverage import coverage_shape, relative_chroma
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.passes import EdgeFit
from orbitscan.core.markers.view import ImageView

F64 = NDArray[np.float64]


def continuation(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, fu: F64, fv: F64, fr: F64
) -> F64:
    """The longest arc (fraction of the turn) over which the marker colour goes on past each
    fitted circle.

    On ``t.continuation_rays`` rays the pixels at ``continuation_near`` and ``continuation_far``
    times the radius (plus ``continuation_px``) count as marker where they pass the marker's
    hue/saturation test and their chroma along the marker's chroma direction is at least
    ``continuation_chroma`` times the candidate's own (the median at 0.6 r inside), and so is
    their chroma per unit brightness (:func:`relative_chroma`): a ground near the marker hue
    (yellow balls on dry grass) passes the hue test alone, and a sunlit one beside a shaded
    ball its plain chroma too (unseen seed 613 at 1920x1080, yellow). A ray counts where
    both pixels are marker. A ball alone reads ~0, a ball touching a neighbour its size ~0.1 per
    neighbour, the rounded end of a capsule (its body as wide as the end) >= ~0.2.
    """
    n = fr.size
    if n == 0:
        return np.zeros(0)
    k = t.continuation_rays
    theta = np.arange(k) * (2.0 * math.pi / k)
    rels = sorted({0.6, t.continuation_near, t.continuation_far})
    # every sample of every candidate in one gather and one colour test: (n, rings, rays)
    rho = np.stack([rel * fr + (0.0 if rel == 0.6 else t.continuation_px) for rel in rels], 1)
    x = np.rint(fu[:, None, None] + rho[:, :, None] * np.cos(theta)).astype(np.intp)
    y = np.rint(fv[:, None, None] + rho[:, :, None] * np.sin(theta)).astype(np.intp)
    inside = (x >= 0) & (y >= 0) & (x < view.width) & (y < view.height)
    px = view.rgb8(view.array[np.clip(y, 0, view.height - 1), np.clip(x, 0, view.width - 1)])
    chroma = px.astype(np.float64) @ cal.chroma_direction  # the grey part drops out
    rel_chroma = relative_chroma(px, cal, t.corner_dark)
    marker = inside & (marker_mask(px.reshape(n, -1, 3), cal).reshape(inside.shape) > 0)
    j0 = rels.index(0.6)
    floor = t.continuation_chroma * np.maximum(np.median(chroma[:, j0], axis=1), 1.0)[:, None]
    rel_floor = t.continuation_chroma * np.median(rel_chroma[:, j0], axis=1)[:, None]
    hits = np.ones((n, k), bool)
    for rel in {t.continuation_near, t.continuation_far}:
        j = rels.index(rel)
        hits &= marker[:, j] & (chroma[:, j] >= floor) & (rel_chroma[:, j] >= rel_floor)
    return longest_circular_run(hits) / k


def _has_neighbour(fu: F64, fv: F64, fr: F64) -> NDArray[np.bool_]:
    """Whether each candidate touches another one (centres 0.6-1.25 times the sum of the radii
    apart: nearer is the same shape found twice, which dedupe merges)."""
    d = np.hypot(fu[:, None] - fu[None, :], fv[:, None] - fv[None, :])
    rel = d / np.maximum(fr[:, None] + fr[None, :], 1e-9)
    near: NDArray[np.bool_] = np.asarray(((rel > 0.6) & (rel < 1.25)).any(axis=1))
    return near


def coverage_tests(
    view: ImageView,
    cal: MarkerCalibration,
    t: DetectorTuning,
    f: EdgeFit,
    todo: NDArray[np.intp],
    reach: F64,
) -> NDArray[np.bool_]:
    """Which of the candidates ``todo`` (their continuation ``reach``) pass the coverage's
    shape tests (:func:`orbitscan.core.markers.coverage.coverage_shape`): a whole area of
    evidence, where the edge tests have only the edge points.

    - corners: the 4th harmonic, 0 for a disc, ~0.43 a sharp square (``max_corner_a4``), and
      the same weighted nearer the centre (``corner_near_*``: a square's corners rounded by
      blur, allowed the ground's noise); skipped for touching balls, whose neighbour's disc in
      the window reads as corners;
    - a rounded end: the colour going on past the circle over ``end_continuation`` of the turn
      (``end_continuation_touching`` for a ball touching another) and the coverage elongated
      beyond perspective by ``end_min_a2`` (a capsule's end, a blob's lobe);
    - faint: a ground ring's scatter over ``faint_max_noise`` of the contrast (a speck far
      smaller than the circle fitted around it on a ground near its hue); skipped for touching
      balls;
    - thin: the coverage fills less than ``min_fill`` of the fitted disc (a circle fitted to a
      shadow patch's rim around a smaller shape of the marker colour, unseen seed 626).
    """
    fu, fv, fr = f.fu[todo], f.fv[todo], f.fr[todo]
    shape = coverage_shape(view, cal, t, fu, fv, fr)
    alone = ~_has_neighbour(fu, fv, fr)
    big = np.maximum(fr, 1.0)
    small = np.minimum(1.0, (t.corner_slack_radius_px / big) ** 6)
    corner_ok = shape.a4 <= t.max_corner_a4 + t.corner_a4_slack * small
    near_small = np.minimum(1.0, (t.corner_near_slack_radius_px / big) ** 6)
    near_ceiling = (
        t.corner_near_max + t.corner_near_slack * near_small + t.corner_near_noise * shape.noise
    )
    corner_ok &= shape.a4_near <= near_ceiling
    end_reach = np.where(alone, t.end_continuation, t.end_continuation_touching)
    end = (reach >= end_reach) & (shape.a2_extra >= t.end_min_a2)
    faint_small = np.minimum(1.0, (t.faint_slack_radius_px / big) ** 6)
    faint = shape.noise > t.faint_max_noise + t.faint_noise_slack * faint_small
    fill_small = np.minimum(1.0, (t.fill_slack_radius_px / big) ** 6)
    thin = (shape.fill > 0) & (shape.fill < t.min_fill - t.fill_slack * fill_small)
    return (corner_ok | ~alone) & ~end & ~(faint & alone) & ~thin  # type: ignore[no-any-return]


def longest_circular_run(hits: NDArray[np.bool_]) -> F64:
    """The longest circular run of True in each row of ``hits`` (n, k)."""
    k = hits.shape[1]
    # start each row just after one of its False entries, so no run wraps around
    start = np.argmin(hits, axis=1) + 1
    rolled = np.take_along_axis(hits, (start[:, None] + np.arange(k)) % k, axis=1)
    count = np.cumsum(rolled, axis=1)
    last_false = np.maximum.accumulate(np.where(rolled, 0, count), axis=1)
    longest: F64 = (count - last_false).max(axis=1).astype(float)
    return np.where(hits.all(axis=1), float(k), longest)  # type: ignore[no-any-return]

"""The fine stage's shape tests on the survivors: the marker colour going on past the circle
(a rounded end) and the coverage's corners, elongation and faintness."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration, hsv_test_tables
from orbitscan.core.markers.coverage import coverage_shape
from orbitscan.core.markers.kernels.rings import ring_samples
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.passes import EdgeFit
from orbitscan.core.markers.view import ImageView, contiguous_f64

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
    _, marker, chroma, rel_chroma = _ring_samples(
        view, cal, t, fu, fv, rho, np.tile(np.cos(theta), (len(rels), 1)),
        np.tile(np.sin(theta), (len(rels), 1)),
    )  # fmt: skip
    j0 = rels.index(0.6)
    floor = t.continuation_chroma * np.maximum(np.median(chroma[:, j0], axis=1), 1.0)[:, None]
    rel_floor = t.continuation_chroma * np.median(rel_chroma[:, j0], axis=1)[:, None]
    hits = np.ones((n, k), bool)
    for rel in {t.continuation_near, t.continuation_far}:
        j = rels.index(rel)
        hits &= marker[:, j] & (chroma[:, j] >= floor) & (rel_chroma[:, j] >= rel_floor)
    return longest_circular_run(hits) / k


def _has_neighbour(
    fu: F64, fv: F64, fr: F64, among: NDArray[np.bool_] | None = None
) -> NDArray[np.bool_]:
    """Whether each candidate touches another one (centres 0.6-1.25 times the sum of the radii
    apart: nearer is the same shape found twice, which dedupe merges); only the candidates
    ``among`` count as neighbours when given."""
    d = np.hypot(fu[:, None] - fu[None, :], fv[:, None] - fv[None, :])
    rel = d / np.maximum(fr[:, None] + fr[None, :], 1e-9)
    touch = (rel > 0.6) & (rel < 1.25)
    if among is not None:
        touch &= among[None, :]
    near: NDArray[np.bool_] = np.asarray(touch.any(axis=1))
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
      smaller than the circle fitted around it on a ground near its hue), the scatter taken in
      sectors (``noise_local``: a ball by a shadow's edge has two grounds in its ring);
      skipped for touching balls;
    - thin: the coverage fills less than ``min_fill`` of the fitted disc (a circle fitted to a
      shadow patch's rim around a smaller shape of the marker colour, unseen seed 626);
    - patchy: less than ``min_disc_colour`` of the disc inside ``disc_colour_rel`` r passes the
      marker's colour test (:func:`disc_colour_share`: a circle fitted over a blob and the
      ground beside it, unseen seed 910);
    - notched: the least sector's coverage in the ring ``notch_inner``-``notch_outer`` r under
      ``min_notch`` of the median sector's (less ``notch_slack`` faded as r^-6 above
      ``notch_slack_radius_px``) and the coverage's outline concave by over ``notch_min_depth``
      r (``notch`` and ``notch_depth`` of :class:`CoverageShape`): a ball's outline is convex
      and fills its ring, or loses a convex piece (behind an object, its dark side); a notched
      or lobed blob's cuts into the fitted circle (latest seed 1017, new 928, unseen 608);
    - flat shape: corners (the coverage's 4th harmonic over ``flat_cover_a4``) or an
      elongation beyond perspective's (its 2nd over ``flat_max_a2``), each within the noise of
      balls lit as they are, on a candidate lit flat (:func:`shading_range` under
      ``flat_shading``: a sphere is shaded, by the sun or towards its rim by the sky, a flat
      shape is not); skipped for touching balls. (The edge's corners are not asked for: the
      rays of a sunlit square beside its cast shadow stop at the shadow, which rounds them,
      heldout13b seed 1210, yellow; a flat blob's lobe reads as elongation, seed 1224, magenta.)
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
    elongated = shape.a2_extra >= t.end_min_a2
    end = (reach >= np.where(alone, t.end_continuation, t.end_continuation_touching)) & elongated
    if end.any() and not alone.all():
        # a rounded end beside a candidate is a capsule's body, not a ball it touches (the
        # end of a blue capsule whose other piece was an end, unseen seed 914 at 1920x1080)
        alone = ~_has_neighbour(fu, fv, fr, among=~end)
        end = (
            reach >= np.where(alone, t.end_continuation, t.end_continuation_touching)
        ) & elongated
    faint_small = np.minimum(1.0, (t.faint_slack_radius_px / big) ** 6)
    faint = shape.noise_local > t.faint_max_noise + t.faint_noise_slack * faint_small
    fill_small = np.minimum(1.0, (t.fill_slack_radius_px / big) ** 6)
    thin = (shape.fill > 0) & (shape.fill < t.min_fill - t.fill_slack * fill_small)
    colour_small = np.minimum(1.0, (t.disc_colour_slack_radius_px / big) ** 6)
    share = disc_colour_share(view, cal, t, fu, fv, fr)
    patchy = share < t.min_disc_colour - t.disc_colour_slack * colour_small
    notch_small = np.minimum(1.0, (t.notch_slack_radius_px / big) ** 6)
    notched = (shape.notch < t.min_notch - t.notch_slack * notch_small) & (
        shape.notch_depth > t.notch_min_depth
    )
    ok = (corner_ok | ~alone) & ~end & ~(faint & alone) & ~thin & ~patchy & ~notched
    uneven = alone & ((shape.a4 >= t.flat_cover_a4) | (shape.a2_extra >= t.flat_max_a2))
    i = np.nonzero(ok & uneven)[0]
    if i.size:
        ok[i] = shading_range(view, fu[i], fv[i], fr[i], t.shading_rel) >= t.flat_shading
    return ok  # type: ignore[no-any-return]


def disc_colour_share(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, fu: F64, fv: F64, fr: F64
) -> F64:
    """The share of each disc (centre ``fu, fv``, radius ``disc_colour_rel`` x ``fr``; px) that
    passes the marker's hue/saturation test, on ``disc_colour_rings`` rings of
    ``disc_colour_rays`` samples spread evenly over its area (those inside the image; 1 where
    none is)."""
    n = fr.size
    if n == 0:
        return np.ones(0)
    k = t.disc_colour_rays
    j = np.arange(t.disc_colour_rings)
    rel = t.disc_colour_rel * np.sqrt((j + 0.5) / j.size)  # rings of equal area
    theta = (np.arange(k)[None, :] + 0.5 * (j[:, None] % 2)) * (2.0 * math.pi / k)
    rho = rel[None, :] * fr[:, None]
    inside, marker, _, _ = _ring_samples(view, cal, t, fu, fv, rho, np.cos(theta), np.sin(theta))
    n_in = inside.reshape(n, -1).sum(axis=1)
    share: F64 = np.where(n_in > 0, marker.reshape(n, -1).sum(axis=1) / np.maximum(n_in, 1), 1.0)
    return share


def _ring_samples(
    view: ImageView,
    cal: MarkerCalibration,
    t: DetectorTuning,
    fu: F64,
    fv: F64,
    rho: F64,
    cos_t: F64,
    sin_t: F64,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], F64, F64]:
    """Each candidate's samples on its rings (radii ``rho`` (n, R) px about ``fu, fv``, at
    the directions ``cos_t, sin_t`` (R, K)): inside the image, passing the marker's colour
    test, their chroma and their chroma per unit brightness (:func:`relative_chroma`), each
    (n, R, K); the compiled :func:`~orbitscan.core.markers.kernels.rings.ring_samples`."""
    swap, min_diff, hdiv, hue_ok = hsv_test_tables(cal)
    return ring_samples(  # type: ignore[no-any-return]
        view.array, np.asarray(view.rgb_index, np.intp), float(view.scale),
        contiguous_f64(fu), contiguous_f64(fv), contiguous_f64(rho), contiguous_f64(cos_t),
        contiguous_f64(sin_t), contiguous_f64(cal.chroma_direction), float(t.corner_dark),
        swap, min_diff, hdiv, hue_ok,
    )  # fmt: skip


def shading_range(view: ImageView, fu: F64, fv: F64, fr: F64, rel: float) -> F64:
    """How much each candidate's brightness varies over its disc inside ``rel`` r, as a
    sphere's shading does: the range over the disc of ``a + b x + c y + d (x^2 + y^2)`` fitted
    to R + G + B over its mean (x, y in radii). A ball lit by the sun reads >= ~0.7, one in a
    shadow, lit by the sky, ~0.11-0.3 (darker towards its rim); a flat shape ~0.03-0.1 (its
    noise and the blur of its edge). ``inf`` where the disc holds under 8 pixels."""
    out = np.full(fr.size, np.inf)
    for i in range(fr.size):
        u, v, r = float(fu[i]), float(fv[i]), float(fr[i])
        rr = rel * r
        x0, y0 = max(0, math.floor(u - rr)), max(0, math.floor(v - rr))
        x1, y1 = min(view.width, math.ceil(u + rr) + 1), min(view.height, math.ceil(v + rr) + 1)
        if x1 <= x0 or y1 <= y0:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        x, y = (xx - u) / r, (yy - v) / r
        disc = np.hypot(x, y) <= rel
        if np.count_nonzero(disc) < 8:
            continue
        b = view.rgb8(view.array[y0:y1, x0:x1]).astype(np.float64).sum(axis=2)[disc]
        x, y = x[disc], y[disc]
        a = np.stack([np.ones_like(x), x, y, x * x + y * y], axis=1)
        coef = np.linalg.lstsq(a, b / max(float(b.mean()), 1e-9), rcond=None)[0]
        model = a @ coef
        out[i] = float(model.max() - model.min())
    return out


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

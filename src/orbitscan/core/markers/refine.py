"""The fine stage of the default detector: each candidate's edge, circle, tests and final centre.

Two passes of sub-pixel edge points along rays and a robust circle fit (a wide search from the
coarse estimate, then a narrow band around the first fit), strict roundness/residual tests
(including the 4th radius harmonic of squares) judged after removing the stretch perspective
gives a sphere's image, and for whole balls the first moment of the shading-unmixed coverage as
the centre, moved from the ellipse centre to the projected ball centre. All candidates of a
frame go through each step at once (compiled kernels, :mod:`orbitscan.core.markers.kernels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.circle import robust_fit_batch
from orbitscan.core.markers.colour import MarkerCalibration, marker_mask
from orbitscan.core.markers.coverage import coverage_harmonics, coverage_shape
from orbitscan.core.markers.kernels.edge import edge_circularity, edge_points
from orbitscan.core.markers.kernels.fit import roundness
from orbitscan.core.markers.kernels.moment import moment_refine
from orbitscan.core.markers.params import DetectionParams, DetectorTuning
from orbitscan.core.markers.results import Marker
from orbitscan.core.markers.view import ImageView, contiguous_bool, contiguous_f64

F64 = NDArray[np.float64]


@dataclass(slots=True)
class Candidates:
    """Coarse ball estimates: centres ``u, v`` and radii ``r`` (n,), in pixels."""

    u: F64 = field(default_factory=lambda: np.empty(0))
    v: F64 = field(default_factory=lambda: np.empty(0))
    r: F64 = field(default_factory=lambda: np.empty(0))


@dataclass(frozen=True, slots=True)
class _Start:
    """Where pass 2 starts, per candidate that survived pass 1: centre, radius, pass 1 fitted."""

    cu: F64
    cv: F64
    rr: F64
    ok1: NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class _Fit:
    """Pass 2's circle (fu, fv, fr) and its edge statistics, per candidate (n,)."""

    fu: F64
    fv: F64
    fr: F64
    rms: F64
    n_inl: NDArray[np.int64]
    n_valid: NDArray[np.int64]
    n_inside: NDArray[np.int64]
    circ: F64
    elong: F64
    a4: F64
    partial: NDArray[np.bool_]


def refine_candidates(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, c: Candidates
) -> list[Marker]:
    """Two passes of ray edges + robust circle fit for all candidates; strict acceptance tests."""
    if c.u.size == 0:
        return []
    start = _first_pass(view, cal, p, c)
    if start is None:
        return []
    fit = _second_pass(view, cal, p, start)
    accept, inlier_frac = _accepted(p, start, fit)
    accept |= _rescued(view, cal, p, start, fit)
    # The rounded end of an elongated region passes the roundness tests: the marker colour goes
    # on past its circle (tested on the survivors only; it is the costlier test).
    todo = np.nonzero(accept)[0]
    if todo.size:
        reach = _continuation(view, cal, p.tuning, fit.fu[todo], fit.fv[todo], fit.fr[todo])
        accept[todo] = reach <= p.tuning.max_continuation
        keep = accept[todo]
        todo, reach = todo[keep], reach[keep]
        accept[todo] = _coverage_tests(view, cal, p.tuning, fit, todo, reach)
    fu, fv, fr = _final_centres(view, p.tuning, fit, accept)
    score = (
        np.clip(inlier_frac, 0, 1)
        * np.clip((fit.circ - 0.7) / 0.3, 0, 1)
        * np.clip(1.0 - fit.rms / (1.0 + 0.05 * fr), 0, 1)
        * np.where(fit.partial, 0.7, 1.0)
    )
    markers = [
        Marker(
            u=float(fu[i]),
            v=float(fv[i]),
            radius_px=float(fr[i]),
            area_px=float(math.pi * fr[i] ** 2),
            circularity=float(fit.circ[i]),
            score=float(score[i]),
            partial=bool(fit.partial[i]),
        )
        for i in np.nonzero(accept & (score >= p.min_score))[0]
    ]
    return dedupe(markers, p.tuning.dedupe_rel)


def _first_pass(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, c: Candidates
) -> _Start | None:
    """Pass 1, a wide search from the coarse estimate, and a cheap loose rejection (squares,
    blobs and far-off sizes). None when no candidate survives."""
    t = p.tuning
    cu, cv, r0 = c.u.copy(), c.v.copy(), np.maximum(c.r, 1.0)
    s_lo = np.maximum(t.band_inner_min * r0, t.pass1_inner_min_px)
    s_hi = t.pass1_outer * r0 + t.pass1_outer_px
    ex, ey, valid, _inside, _ = _edge_points(
        view, cal, p, cu, cv, s_lo, s_hi, t.pass1_samples, n_rays=t.pass1_rays
    )
    fu, fv, fr, _inl, rms1 = robust_fit_batch(
        ex, ey, valid, iterations=t.pass1_fit_iterations, gn_steps=t.pass1_fit_gn_steps
    )
    ok1 = (
        (valid.sum(axis=1) >= t.pass1_min_edges)
        & np.isfinite(fu)
        & np.isfinite(fr)
        & (fr > t.pass1_min_radius_px)
    )
    circ1 = _edge_circularity(ex, ey, valid, fu, fv)
    alive = (
        ok1 & (circ1 >= t.pass1_min_circularity) & (rms1 <= t.pass1_rms_rel * fr + t.pass1_rms_px)
    )
    sized = (fr >= t.pass1_radius_lo * p.min_radius_px) & (
        fr <= t.pass1_radius_hi * p.max_radius_px + t.pass1_radius_hi_px
    )
    alive &= sized
    # a shaded ball's rays stopped at the shading's fall on its shadow side (see _rescued)
    near = (
        ok1
        & sized
        & ~alive
        & (circ1 >= t.rescue_circ_rel * t.pass1_min_circularity)
        & (rms1 <= t.pass1_rms_rel * fr + t.pass1_rms_px)
    )
    todo = np.nonzero(near)[0]
    if todo.size:
        h = coverage_harmonics(view, cal, t, fu[todo], fv[todo], fr[todo], (2, 3))
        alive[todo] = (h[:, 0] <= t.rescue_max_a2) & (h[:, 1] <= t.rescue_max_a3) & (h[:, 0] > 0)
    keep = np.nonzero(alive)[0]
    if keep.size == 0:
        return None
    ok1 = ok1[keep]
    # Pass 2 starts from the fitted centre and radius.
    return _Start(
        cu=np.where(ok1, fu[keep], cu[keep]),
        cv=np.where(ok1, fv[keep], cv[keep]),
        rr=np.where(ok1, fr[keep], r0[keep]),
        ok1=ok1,
    )


def _second_pass(view: ImageView, cal: MarkerCalibration, p: DetectionParams, s: _Start) -> _Fit:
    """Pass 2: rays from the fitted centre in a narrow band around the fitted radius, the fit
    and its roundness."""
    t = p.tuning
    band = np.maximum(t.pass2_band_px, t.pass2_band_rel * s.rr)
    s_lo = np.maximum(s.rr - band, t.band_inner_min * s.rr)
    s_hi = s.rr + band
    ex, ey, valid, inside, _contrast = _edge_points(
        view, cal, p, s.cu, s.cv, s_lo, s_hi, t.pass2_samples, adaptive=True
    )
    fu, fv, fr, inl, rms = robust_fit_batch(
        ex, ey, valid, iterations=t.fit2_iterations, gn_steps=t.fit2_gn_steps
    )
    n_inl = inl.sum(axis=1)
    h_img, w_img = view.height, view.width
    partial = (fu - fr < 0.5) | (fv - fr < 0.5) | (fu + fr > w_img - 1.5) | (fv + fr > h_img - 1.5)
    # A sphere off the optical axis images as an ellipse elongated towards the image centre
    # (axis ratio 1/cos of the off-axis angle: ~1.1 at the edge of a 640x480 Phantom 4 frame,
    # ~1.25 in its corners). Judge roundness and fit quality after removing that second harmonic
    # of the edge radius; squares (4th harmonic) and elongated blobs (large 2nd) still fail.
    rms_h, n_inl_h, circ, elong, a4 = _roundness(ex, ey, valid, fu, fv, fr, w_img, h_img, t)
    return _Fit(
        fu=fu,
        fv=fv,
        fr=fr,
        rms=np.minimum(rms, rms_h),
        n_inl=np.maximum(n_inl, n_inl_h),
        n_valid=valid.sum(axis=1),
        n_inside=inside.sum(axis=1),
        circ=circ,
        elong=elong,
        a4=a4,
        partial=partial,
    )


def _accepted(p: DetectionParams, s: _Start, f: _Fit) -> tuple[NDArray[np.bool_], F64]:
    """Which fits pass the strict tests, and their inlier fractions."""
    others, circ_rel, rms_rel, inlier_frac = _strict_tests(p, s, f)
    return others & (circ_rel >= 1.0) & (rms_rel <= 1.0), inlier_frac


def _strict_tests(
    p: DetectionParams, s: _Start, f: _Fit
) -> tuple[NDArray[np.bool_], F64, F64, F64]:
    """The strict tests but the edge roundness ones; the edge circularity over its floor, the
    fit's rms over its ceiling; the inlier fractions."""
    t = p.tuning
    fr = f.fr
    small = np.minimum(1.0, (t.slack_radius_px / np.maximum(fr, 1.0)) ** 6)  # 1 below 6 px
    rms_ceiling = p.max_fit_rms_px + t.rms_rel * fr + t.rms_slack_px * small
    circ_floor = _circularity_floor(p, f, small, rms_ceiling)
    visible = f.n_inside / p.n_rays
    inlier_frac = f.n_inl / np.maximum(f.n_valid, 1)
    valid_frac = f.n_valid / np.maximum(f.n_inside, 1)
    others = (
        s.ok1
        & np.isfinite(f.fu)
        & (f.n_inl >= t.min_inliers)
        & (visible >= p.min_visible_fraction)
        & (valid_frac >= t.min_valid_fraction)
        & (inlier_frac >= p.min_inlier_fraction)
        & (f.a4 <= t.square_a4_rel * fr + t.square_a4_px * small)
        & radius_ok(p, f.fv, fr)
        & (
            np.hypot(f.fu - s.cu, f.fv - s.cv)
            <= t.max_centre_move_rel * s.rr + t.max_centre_move_px
        )
    )
    if not p.include_partial:
        others &= ~f.partial
    circ_rel = f.circ / np.maximum(circ_floor, 1e-9)
    rms_rel = f.rms / np.maximum(rms_ceiling, 1e-9)
    return others, circ_rel, rms_rel, inlier_frac


def _rescued(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, s: _Start, f: _Fit
) -> NDArray[np.bool_]:
    """Fits that fail only the edge roundness tests, and by a little, but whose coverage is a
    disc: a shaded ball's dark rim against its own cast shadow stops the edge rays on that side
    at the shading's fall, 1-2 px inside (circularity 0.76-0.84 against floors 0.82-0.85 at
    1920x1080), while its coverage (chroma per unit brightness) keeps the whole disc. Its 2nd
    and 3rd harmonics (elongation, a flat or bulging side) and 4th (corners) must be small."""
    t = p.tuning
    others, circ_rel, rms_rel, _inl = _strict_tests(p, s, f)
    near = (
        others
        & ~f.partial
        & (circ_rel >= t.rescue_circ_rel)
        & (rms_rel <= t.rescue_rms_rel)
        & ((circ_rel < 1.0) | (rms_rel > 1.0))
    )
    todo = np.nonzero(near)[0]
    if todo.size:
        h = coverage_harmonics(view, cal, t, f.fu[todo], f.fv[todo], f.fr[todo], (2, 3, 4))
        disc = (h[:, 0] <= t.rescue_max_a2) & (h[:, 1] <= t.rescue_max_a3)
        near[todo] = disc & (h[:, 2] <= t.rescue_max_a4) & (h[:, 2] > 0)
    return near


def _circularity_floor(p: DetectionParams, f: _Fit, small: F64, rms_ceiling: F64) -> F64:
    """The least p10/p90 edge-radius ratio accepted, lowered for small balls and for
    candidates the size the geometry predicts."""
    t = p.tuning
    circ_floor = p.min_circularity - t.circ_slack * small
    if p.radius_limits is not None:
        # The p10/p90 edge-radius ratio of a true circle whose edge points scatter by the fit's
        # rms is ~(r - 1.28 rms) / (r + 1.28 rms): a noisy video frame's 8 px ball (rms ~0.7 px)
        # reads ~0.8 however round it is, and was dropped (orange balls on dry grass, 640x480:
        # recall 0.88). A candidate the size the geometry predicts for its row is allowed that
        # scatter (same-coloured blobs of any size are not: they read 0.78-0.83 too); squares
        # still fail the rms ceiling and the 4th harmonic.
        fr = f.fr
        noise = 1.28 * np.minimum(f.rms, rms_ceiling)
        noisy = p.min_circularity * (fr - noise) / np.maximum(fr + noise, 1e-9)
        # never below the floor of the smallest balls (far blobs of 3-4 px read ~0.62)
        noisy = np.maximum(noisy, p.min_circularity - t.circ_slack)
        sized = p.radius_limits.sized_as_ball(f.fv, fr)
        circ_floor = np.where(sized, np.minimum(circ_floor, noisy), circ_floor)
    return circ_floor  # type: ignore[no-any-return]


def _final_centres(
    view: ImageView, t: DetectorTuning, f: _Fit, accept: NDArray[np.bool_]
) -> tuple[F64, F64, F64]:
    """Centre and radius of each fit: of whole balls from the first moment of an unmixed
    coverage map, then moved from the ellipse centre to the projected ball centre."""
    fu, fv, fr = f.fu.copy(), f.fv.copy(), f.fr.copy()
    todo = np.nonzero(accept & ~f.partial)[0]
    if todo.size:
        mu, mv, mr, ok = _moment_refine(view, t, fu[todo], fv[todo], fr[todo])
        fu[todo] = np.where(ok, mu, fu[todo])
        fv[todo] = np.where(ok, mv, fv[todo])
        fr[todo] = np.where(ok, mr, fr[todo])
    # The image of a sphere is an ellipse whose centre lies farther from the principal point
    # (taken as the image centre) than the projected ball centre, by ~(a^2 - b^2) / rho for
    # semi-axes a, b at distance rho: 4 r a2 / rho with the radial 2nd harmonic a2 = elong * r.
    cx0, cy0 = 0.5 * (view.width - 1), 0.5 * (view.height - 1)
    rho = np.hypot(fu - cx0, fv - cy0)
    shift = np.where(rho > 1.0, 4.0 * fr * fr * f.elong / np.maximum(rho, 1.0), 0.0)
    shift = np.minimum(shift, t.max_ellipse_shift_rel * fr)
    fu = fu - shift * (fu - cx0) / np.maximum(rho, 1.0)
    fv = fv - shift * (fv - cy0) / np.maximum(rho, 1.0)
    return fu, fv, fr


def _continuation(
    view: ImageView, cal: MarkerCalibration, t: DetectorTuning, fu: F64, fv: F64, fr: F64
) -> F64:
    """The longest arc (fraction of the turn) over which the marker colour goes on past each
    fitted circle.

    On ``t.continuation_rays`` rays the pixels at ``continuation_near`` and ``continuation_far``
    times the radius (plus ``continuation_px``) count as marker where they pass the marker's
    hue/saturation test and their chroma along the marker's chroma direction is at least
    ``continuation_chroma`` times the candidate's own (the median at 0.6 r inside): a ground
    near the marker hue (yellow balls on dry grass) passes the hue test alone. A ray counts where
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
    marker = inside & (marker_mask(px.reshape(n, -1, 3), cal).reshape(inside.shape) > 0)
    own = np.median(chroma[:, rels.index(0.6)], axis=1)
    floor = t.continuation_chroma * np.maximum(own, 1.0)[:, None]
    hits = np.ones((n, k), bool)
    for rel in {t.continuation_near, t.continuation_far}:
        j = rels.index(rel)
        hits &= marker[:, j] & (chroma[:, j] >= floor)
    return _longest_circular_run(hits) / k


def _has_neighbour(fu: F64, fv: F64, fr: F64) -> NDArray[np.bool_]:
    """Whether each candidate touches another one (centres 0.6-1.25 times the sum of the radii
    apart: nearer is the same shape found twice, which dedupe merges)."""
    d = np.hypot(fu[:, None] - fu[None, :], fv[:, None] - fv[None, :])
    rel = d / np.maximum(fr[:, None] + fr[None, :], 1e-9)
    near: NDArray[np.bool_] = np.asarray(((rel > 0.6) & (rel < 1.25)).any(axis=1))
    return near


def _coverage_tests(
    view: ImageView,
    cal: MarkerCalibration,
    t: DetectorTuning,
    f: _Fit,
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
      and the coverage elongated beyond perspective by ``end_min_a2`` (a capsule's end, a blob's
      lobe);
    - faint: a ground ring's scatter over ``faint_max_noise`` of the contrast (a speck far
      smaller than the circle fitted around it on a ground near its hue); skipped for touching
      balls.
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
    end = (reach >= t.end_continuation) & (shape.a2_extra >= t.end_min_a2)
    faint_small = np.minimum(1.0, (t.faint_slack_radius_px / big) ** 6)
    faint = shape.noise > t.faint_max_noise + t.faint_noise_slack * faint_small
    return (corner_ok | ~alone) & ~end & ~(faint & alone)  # type: ignore[no-any-return]


def _longest_circular_run(hits: NDArray[np.bool_]) -> F64:
    """The longest circular run of True in each row of ``hits`` (n, k)."""
    k = hits.shape[1]
    # start each row just after one of its False entries, so no run wraps around
    start = np.argmin(hits, axis=1) + 1
    rolled = np.take_along_axis(hits, (start[:, None] + np.arange(k)) % k, axis=1)
    count = np.cumsum(rolled, axis=1)
    last_false = np.maximum.accumulate(np.where(rolled, 0, count), axis=1)
    longest: F64 = (count - last_false).max(axis=1).astype(float)
    return np.where(hits.all(axis=1), float(k), longest)  # type: ignore[no-any-return]


def _edge_points(
    view: ImageView,
    cal: MarkerCalibration,
    p: DetectionParams,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    s_lo: NDArray[np.float64],
    s_hi: NDArray[np.float64],
    n_samples: int,
    adaptive: bool = False,
    n_rays: int | None = None,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    NDArray[np.float64],
]:
    """Sub-pixel edge radius along n_rays rays of every candidate (all candidates at once).

    The ball edge is found on the marker-chroma profile (the outermost strong falling step, so
    a specular highlight inside the ball is skipped); with ``adaptive`` it is then located on a
    per-ray projection that favours luma. The position is the centroid of the falling gradient
    around the step. Returns edge x, y (n, R), valid (n, R), in-image (n, R), contrast (n, R).
    """
    t = p.tuning
    n_rays = p.n_rays if n_rays is None else n_rays
    theta = np.arange(n_rays) * (2.0 * math.pi / n_rays)
    return edge_points(  # type: ignore[no-any-return]
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        contiguous_f64(cu),
        contiguous_f64(cv),
        contiguous_f64(s_lo),
        contiguous_f64(s_hi),
        np.linspace(0.0, 1.0, n_samples),
        np.cos(theta),
        np.sin(theta),
        cal.chroma_direction.astype(np.float32),
        bool(adaptive),
        float(p.min_edge_contrast),
        float(t.chroma_weight**2),
        float(t.centroid_half_px),
        float(t.centroid_floor),
    )


def _moment_refine(
    view: ImageView,
    t: DetectorTuning,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    r: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Centre and radius from the first moment of the ball's coverage, all balls at once.

    In each of 8 sectors around the ball the local ground colour G (just outside the edge) and
    ball colour B (just inside) are measured; a pixel p of the edge ring is written as
    ``a * s * B + c * G`` and counts ``alpha = a / (a + c)``, which a shadow or penumbra dimming the
    pixel as a whole leaves unchanged. Pixels well inside count 1. Coverage mass survives blur
    and JPEG chroma subsampling, which move edges but conserve mass, so the first moment is a
    better centre than an edge fit (which shading and the ball's own cast shadow bias towards
    the lit side). A sphere darkens towards its rim, most on the side away from the light, so B
    is dimmed for the edge pixels by the band's own radial brightness trend carried on (at most
    to 70 %). A moment far from the edge fit (a biased edge) is recomputed in the window it
    places and the second one taken when both agree. Balls with a marker-coloured neighbour in the
    ground ring (touching balls) or cut by the border are left to the edge fit (``ok`` False).
    """
    mu, mv, mr, ok = _moment_once(view, t, cu, cv, r)
    tol = t.moment_far * np.maximum(1.0, 0.1 * r)
    shift = np.hypot(mu - cu, mv - cv)
    near = (
        ok
        & (shift < t.moment_max_shift_px)
        & (np.abs(mr - r) < t.moment_max_shift_px + t.moment_radius_extra_px)
    )
    usable = ok & (shift < tol) & (np.abs(mr - r) < tol)
    far = np.nonzero(usable & ~near)[0]
    if far.size:
        # Recentred on the first moment; where both agree the second (better-placed) one.
        u2, v2, r2, ok2 = _moment_once(view, t, mu[far], mv[far], mr[far])
        agree = (
            ok2
            & (np.hypot(u2 - mu[far], v2 - mv[far]) < t.moment_agree_px)
            & (np.abs(r2 - mr[far]) < t.moment_agree_px)
        )
        mu[far] = np.where(agree, u2, mu[far])
        mv[far] = np.where(agree, v2, mv[far])
        mr[far] = np.where(agree, r2, mr[far])
    return mu, mv, mr, usable


def _moment_once(
    view: ImageView,
    t: DetectorTuning,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    r: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    return moment_refine(  # type: ignore[no-any-return]
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        contiguous_f64(cu),
        contiguous_f64(cv),
        contiguous_f64(r),
        *t.moment_ring(),
    )


def _edge_circularity(
    ex: NDArray[np.float64],
    ey: NDArray[np.float64],
    valid: NDArray[np.bool_],
    fu: NDArray[np.float64],
    fv: NDArray[np.float64],
) -> NDArray[np.float64]:
    """10th / 90th percentile of the valid edge radii about (fu, fv): 1 circle, 0.71 square."""
    return edge_circularity(  # type: ignore[no-any-return]
        contiguous_f64(ex),
        contiguous_f64(ey),
        contiguous_bool(valid),
        contiguous_f64(fu),
        contiguous_f64(fv),
    )


# Edge noise of small balls (JPEG 4:2:0 chroma, ground texture: ~0.4 px rms at r = 5 in the


def _roundness(
    ex: NDArray[np.float64],
    ey: NDArray[np.float64],
    valid: NDArray[np.bool_],
    fu: NDArray[np.float64],
    fv: NDArray[np.float64],
    fr: NDArray[np.float64],
    width: int,
    height: int,
    t: DetectorTuning,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.int64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]:
    """Roundness of each edge with the stretch perspective gives a sphere's image removed.

    The edge radius about (fu, fv) is fitted robustly (two 3-MAD passes) by
    ``r0 + a cos 2(t - psi)``: ``psi`` is the direction from the image centre (perspective
    stretches a sphere's image along it) and ``0 <= a <= r0 * e_max`` with ``e_max`` the stretch
    a lens of up to ~96 deg diagonal field of view gives there. Returns per candidate the rms
    of the inlier residuals, the inlier count, the circularity (max of the p10/p90 radius ratio
    of the raw edge and of ``fr + residual``), the fitted ``a / r0`` and the amplitude (px) of
    the edge radius' 4th harmonic (a square's corners; fitted with the 2nd and 3rd).
    """
    return roundness(  # type: ignore[no-any-return]
        contiguous_f64(ex),
        contiguous_f64(ey),
        contiguous_bool(valid),
        contiguous_f64(fu),
        contiguous_f64(fv),
        contiguous_f64(fr),
        int(width),
        int(height),
        t.f_min_diag,
        t.elong_slack,
    )


def radius_ok(p: DetectionParams, v: F64, r: F64) -> NDArray[np.bool_]:
    """Whether radius ``r`` at row ``v`` is within the size limits (and the per-row bounds)."""
    ok = (r >= p.min_radius_px) & (r <= p.max_radius_px)
    if p.radius_limits is not None:
        lo, hi = p.radius_limits.bounds(v)
        ok &= (r >= lo) & (r <= hi)
    return ok  # type: ignore[no-any-return]


def dedupe(markers: list[Marker], rel: float) -> list[Marker]:
    """The best-scored of markers nearer than ``rel`` times the larger radius to each other."""
    markers = sorted(markers, key=lambda m: -m.score)
    out: list[Marker] = []
    for m in markers:
        if all(math.hypot(m.u - o.u, m.v - o.v) > rel * max(m.radius_px, o.radius_px) for o in out):
            out.append(m)
    return out

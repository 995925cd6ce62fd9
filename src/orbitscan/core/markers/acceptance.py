"""The fine stage's strict tests of each pass-2 fit (edge roundness, residual, inliers, corners,
size, centre move) and the rescue of shaded balls whose coverage is a disc."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.coverage import coverage_harmonics
from orbitscan.core.markers.params import DetectionParams
from orbitscan.core.markers.passes import EdgeFit, FitStart
from orbitscan.core.markers.view import ImageView

F64 = NDArray[np.float64]


def accepted_fits(p: DetectionParams, s: FitStart, f: EdgeFit) -> tuple[NDArray[np.bool_], F64]:
    """Which fits pass the strict tests, and their inlier fractions."""
    others, circ_rel, rms_rel, inlier_frac = strict_tests(p, s, f)
    return others & (circ_rel >= 1.0) & (rms_rel <= 1.0), inlier_frac


def strict_tests(
    p: DetectionParams,
    s: FitStart,
    f: EdgeFit,
    min_valid_fraction: float | None = None,
    a4_rel: float = 1.0,
) -> tuple[NDArray[np.bool_], F64, F64, F64]:
    """The strict tests but the edge roundness ones; the edge circularity over its floor, the
    fit's rms over its ceiling; the inlier fractions. ``min_valid_fraction`` replaces the
    tuning's floor of the rays with a valid edge, ``a4_rel`` scales the ceiling of the edge's
    4th harmonic."""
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
        & (
            valid_frac
            >= (t.min_valid_fraction if min_valid_fraction is None else min_valid_fraction)
        )
        & (inlier_frac >= p.min_inlier_fraction)
        & (f.a4 <= a4_rel * (t.square_a4_rel * fr + t.square_a4_px * small))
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


def rescued_fits(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, s: FitStart, f: EdgeFit
) -> NDArray[np.bool_]:
    """Fits that fail only the edge roundness tests or the share of rays with an edge, and by a
    little, but whose coverage is a disc: a shaded ball's dark rim against its own cast shadow
    stops the edge rays on that side at the shading's fall, 1-2 px inside (circularity
    0.76-0.84 against floors 0.82-0.85 at 1920x1080), and a ball in a shadow on shaded grass
    has too little contrast on some rays for an edge (yellow, fresh seed 317: 26 of 48), while
    its coverage (chroma per unit brightness) keeps the whole disc. Its 2nd and 3rd harmonics
    (elongation, a flat or bulging side) and 4th (corners) must be small; the edge's 4th
    harmonic may be over its ceiling by ``rescue_edge_a4_rel`` too (the coverage's 4th holds
    the corners): the rays of a shaded ball beside its cast shadow stop on the shadow's edge,
    1-2 px outside on that side (unseen seed 613, yellow, 1920x1080: 1.14-1.16 times it)."""
    t = p.tuning
    others, circ_rel, rms_rel, _inl = strict_tests(
        p, s, f, t.rescue_min_valid_fraction, t.rescue_edge_a4_rel
    )
    valid_frac = f.n_valid / np.maximum(f.n_inside, 1)
    near = (
        others
        & ~f.partial
        & (circ_rel >= t.rescue_circ_rel)
        & (rms_rel <= t.rescue_rms_rel)
        & ((circ_rel < 1.0) | (rms_rel > 1.0) | (valid_frac < t.min_valid_fraction))
    )
    todo = np.nonzero(near)[0]
    if todo.size:
        h = coverage_harmonics(view, cal, t, f.fu[todo], f.fv[todo], f.fr[todo], (2, 3, 4))
        disc = (h[:, 0] <= t.rescue_max_a2) & (h[:, 1] <= t.rescue_max_a3)
        near[todo] = disc & (h[:, 2] <= t.rescue_max_a4) & (h[:, 2] > 0)
    return near


def _circularity_floor(p: DetectionParams, f: EdgeFit, small: F64, rms_ceiling: F64) -> F64:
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


def radius_ok(p: DetectionParams, v: F64, r: F64) -> NDArray[np.bool_]:
    """Whether radius ``r`` at row ``v`` is within the size limits (and the per-row bounds)."""
    ok = (r >= p.min_radius_px) & (r <= p.max_radius_px)
    if p.radius_limits is not None:
        lo, hi = p.radius_limits.bounds(v)
        ok &= (r >= lo) & (r <= hi)
    return ok  # type: ignore[no-any-return]

"""The fine stage's two passes of ray edges and robust circle fits: a wide search from each
coarse estimate with a loose rejection, then a narrow band around the first fit and its roundness."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.circle import robust_fit_batch
from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.coverage import coverage_harmonics
from orbitscan.core.markers.params import DetectionParams
from orbitscan.core.markers.rays import circularity_of_edges, ray_edge_points, roundness_of_edges
from orbitscan.core.markers.view import ImageView

F64 = NDArray[np.float64]


@dataclass(slots=True)
class Candidates:
    """Coarse ball estimates: centres ``u, v`` and radii ``r`` (n,), in pixels."""

    u: F64 = field(default_factory=lambda: np.empty(0))
    v: F64 = field(default_factory=lambda: np.empty(0))
    r: F64 = field(default_factory=lambda: np.empty(0))


@dataclass(frozen=True, slots=True)
class FitStart:
    """Where pass 2 starts, per candidate that survived pass 1: centre, radius, pass 1 fitted,
    the candidate's index in the :class:`Candidates` pass 1 had."""

    cu: F64
    cv: F64
    rr: F64
    ok1: NDArray[np.bool_]
    index: NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class EdgeFit:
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


def first_pass(
    view: ImageView,
    cal: MarkerCalibration,
    p: DetectionParams,
    c: Candidates,
    relative: bool = False,
) -> FitStart | None:
    """Pass 1, a wide search from the coarse estimate, and a cheap loose rejection (squares,
    blobs and far-off sizes). None when no candidate survives. ``relative``: edges on the
    chroma per unit brightness (:func:`~orbitscan.core.markers.rays.ray_edge_points`), and
    no rescue of a shaded ball by its coverage."""
    t = p.tuning
    cu, cv, r0 = c.u.copy(), c.v.copy(), np.maximum(c.r, 1.0)
    s_lo = np.maximum(t.band_inner_min * r0, t.pass1_inner_min_px)
    s_hi = t.pass1_outer * r0 + t.pass1_outer_px
    ex, ey, valid, _inside, _ = ray_edge_points(
        view, cal, p, cu, cv, s_lo, s_hi, t.pass1_samples, n_rays=t.pass1_rays, relative=relative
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
    circ1 = circularity_of_edges(ex, ey, valid, fu, fv)
    alive = (
        ok1 & (circ1 >= t.pass1_min_circularity) & (rms1 <= t.pass1_rms_rel * fr + t.pass1_rms_px)
    )
    sized = (fr >= t.pass1_radius_lo * p.min_radius_px) & (
        fr <= t.pass1_radius_hi * p.max_radius_px + t.pass1_radius_hi_px
    )
    alive &= sized
    # a shaded ball's rays stopped at the shading's fall on its shadow side (see rescued_fits)
    near = (
        ok1
        & sized
        & ~alive
        & (circ1 >= t.pass1_rescue_circ_rel * t.pass1_min_circularity)
        & (rms1 <= t.pass1_rms_rel * fr + t.pass1_rms_px)
    )
    todo = np.nonzero(near)[0] if not relative else np.empty(0, np.intp)
    if todo.size:
        h = coverage_harmonics(view, cal, t, fu[todo], fv[todo], fr[todo], (2, 3))
        alive[todo] = (h[:, 0] <= t.rescue_max_a2) & (h[:, 1] <= t.rescue_max_a3) & (h[:, 0] > 0)
    keep = np.nonzero(alive)[0]
    if keep.size == 0:
        return None
    ok1 = ok1[keep]
    # Pass 2 starts from the fitted centre and radius.
    return FitStart(
        cu=np.where(ok1, fu[keep], cu[keep]),
        cv=np.where(ok1, fv[keep], cv[keep]),
        rr=np.where(ok1, fr[keep], r0[keep]),
        ok1=ok1,
        index=keep,
    )


def second_pass(
    view: ImageView,
    cal: MarkerCalibration,
    p: DetectionParams,
    s: FitStart,
    relative: bool = False,
) -> EdgeFit:
    """Pass 2: rays from the fitted centre in a narrow band around the fitted radius, the fit
    and its roundness (``relative`` as in :func:`first_pass`)."""
    t = p.tuning
    band = np.maximum(t.pass2_band_px, t.pass2_band_rel * s.rr)
    s_lo = np.maximum(s.rr - band, t.band_inner_min * s.rr)
    s_hi = s.rr + band
    ex, ey, valid, inside, _contrast = ray_edge_points(
        view, cal, p, s.cu, s.cv, s_lo, s_hi, t.pass2_samples, adaptive=True, relative=relative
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
    rms_h, n_inl_h, circ, elong, a4 = roundness_of_edges(ex, ey, valid, fu, fv, fr, w_img, h_img, t)
    return EdgeFit(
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


def restart_from(fit: EdgeFit, rows: NDArray[np.intp], s: FitStart) -> FitStart:
    """A pass 2 start at the circles pass 2 found (from the start ``s``) for ``rows``."""
    return FitStart(
        cu=fit.fu[rows], cv=fit.fv[rows], rr=fit.fr[rows], ok1=s.ok1[rows], index=s.index[rows]
    )


def with_rows(
    old: EdgeFit, rows: NDArray[np.intp], new: EdgeFit, pick: NDArray[np.intp]
) -> EdgeFit:
    """``old`` with its ``rows`` replaced by the rows ``pick`` of ``new``."""
    values = {}
    for name in EdgeFit.__slots__:  # type: ignore[attr-defined]
        a = getattr(old, name).copy()
        a[rows] = getattr(new, name)[pick]
        values[name] = a
    return EdgeFit(**values)

"""The fine stage of the default detector: each candidate's edge, circle, tests and final centre.

Two passes of sub-pixel edge points along rays and a robust circle fit (a wide search from the
coarse estimate, then a narrow band around the first fit), strict roundness/residual tests
(including the 4th radius harmonic of squares) judged after removing the stretch perspective
gives a sphere's image, and for whole balls the first moment of the shading-unmixed coverage as
the centre, moved from the ellipse centre to the projected ball centre. All candidates of a
frame go through each step at once: :mod:`.passes` (the two fits, on :mod:`.rays`),
:mod:`.acceptance`, :mod:`.shape_tests` and :mod:`.centres`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.acceptance import accepted_fits, rescued_fits
from orbitscan.core.markers.centres import final_centres
from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.kernels.cover import darker_than_ground
from orbitscan.core.markers.params import DetectionParams, DetectorTuning
from orbitscan.core.markers.passes import (
    Candidates,
    EdgeFit,
    FitStart,
    first_pass,
    restart_from,
    second_pass,
    with_rows,
)
from orbitscan.core.markers.results import Marker
from orbitscan.core.markers.shape_tests import continuation, coverage_tests
from orbitscan.core.markers.view import ImageView, contiguous_f64

__all__ = ["dedupe", "refine_candidates"]

# 16 directions on rings at 0.3 and 0.6 r (inside a ball), then 1.5 and 2 r (its ground), in r
_RING_T = np.arange(16) * (2.0 * math.pi / 16)
_RING_RHO = np.repeat([0.3, 0.6, 1.5, 2.0], 16)
_RING_X = _RING_RHO * np.tile(np.cos(_RING_T), 4)
_RING_Y = _RING_RHO * np.tile(np.sin(_RING_T), 4)


def _second_pass_judged(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, start: FitStart, relative: bool
) -> tuple[EdgeFit, NDArray[np.bool_], NDArray[np.float64]]:
    """Pass 2 from ``start``, and which of its fits pass the strict tests or are rescued
    (shaded balls; not in the ``relative`` look), with their inlier fractions."""
    fit = second_pass(view, cal, p, start, relative)
    accept, inlier_frac = accepted_fits(p, start, fit)
    if not relative:
        accept |= rescued_fits(view, cal, p, start, fit)
    return fit, accept, inlier_frac


def refine_candidates(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, c: Candidates
) -> list[Marker]:
    """Two passes of ray edges + robust circle fit for all candidates; strict acceptance tests.

    A candidate whose fit failed the edge tests has a second look with the edges on the
    chroma per unit brightness (:func:`~orbitscan.core.markers.rays.ray_edge_points`): a
    ball in a shadow on
    or beside sunlit ground has about the ground's plain chroma (it is darker by as much as
    it is more saturated), so its plain chroma falls along its shading and on past its rim
    to a shadow's edge, with no step at the rim, and pass 1 fits a circle off it or pass 2
    finds no edge in its band (heldout13 seeds 1114, yellow and orange, and 1126, yellow, at
    1920x1080); per unit brightness it steps at the rim as a sunlit ball does, and its fit
    passes the strict tests at once. Only candidates darker than their ground have that
    look (:func:`_darker_than_ground`), and it takes only such fits: no retry from its
    own circle and no rescue, which are the first look's for edges the plain profile cuts
    or a shading stops; a second draw at them passed a speck and a blob (unseen seeds 620,
    orange, and 617, yellow; and a blob of the blue 1219 lit as its ground, 0.78 of it).
    """
    markers, rest = _refine(view, cal, p, c, relative=False)
    if c.u.size:
        if markers:
            # (n, markers) at once: far from every marker
            at = np.array([(m.u, m.v, m.radius_px) for m in markers])
            d = np.hypot(c.u[:, None] - at[:, 0], c.v[:, None] - at[:, 1])
            rest &= (d > np.maximum(c.r[:, None], at[:, 2])).all(axis=1)
        if rest.any():
            rest[rest] = _darker_than_ground(view, c.u[rest], c.v[rest], c.r[rest], p.tuning)
        if rest.any():
            again = Candidates(u=c.u[rest], v=c.v[rest], r=c.r[rest])
            markers += _refine(view, cal, p, again, relative=True)[0]
    return dedupe(markers, p.tuning.dedupe_rel)


def _darker_than_ground(
    view: ImageView,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    r: NDArray[np.float64],
    t: DetectorTuning,
) -> NDArray[np.bool_]:
    """Whether each candidate (coarse centre ``u, v``, radius ``r``; px) is darker than its
    ground: the median R + G + B on rings at 0.3 and 0.6 r (16 samples each; the upper of
    the two middle ones) at most ``second_look_dark_rel`` times that on rings at 1.5 and 2 r.
    Only then can its plain chroma have fallen to its ground's (a ball in a shadow beside
    sunlit ground: 0.43-0.60)."""
    dark: NDArray[np.bool_] = darker_than_ground(
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        contiguous_f64(u),
        contiguous_f64(v),
        contiguous_f64(r),
        _RING_X,
        _RING_Y,
        float(t.second_look_dark_rel),
    )
    return dark


def _refine(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, c: Candidates, relative: bool
) -> tuple[list[Marker], NDArray[np.bool_]]:
    """One look of :func:`refine_candidates` at all candidates (``relative``: edges on the
    chroma per unit brightness): its markers, and which candidates' fits failed the edge
    tests (those that passed them have had the shape tests, which another look's circle
    would meet again)."""
    failed = np.ones(c.u.size, bool)
    if c.u.size == 0:
        return [], failed
    start = first_pass(view, cal, p, c, relative)
    if start is None:
        return [], failed
    fit, accept, inlier_frac = _second_pass_judged(view, cal, p, start, relative)
    # A failed pass 2 whose circle left the one its band was placed on (by centre and radius
    # together) may have cut the edge with that band: again from its own circle.
    # (Not in the relative look.)
    again = np.empty(0, np.intp)
    if not relative:
        off = np.hypot(fit.fu - start.cu, fit.fv - start.cv) + np.abs(fit.fr - start.rr)
        moved = off > p.tuning.retry_move_rel * start.rr
        again = np.nonzero(~accept & moved & np.isfinite(fit.fu) & np.isfinite(fit.fr))[0]
    if again.size:
        start2 = restart_from(fit, again, start)
        fit2, accept2, inlier2 = _second_pass_judged(view, cal, p, start2, relative)
        pick = np.nonzero(accept2)[0]
        if pick.size:
            fit = with_rows(fit, again[pick], fit2, pick)
            accept[again[pick]] = True
            inlier_frac[again[pick]] = inlier2[pick]
    # The rounded end of an elongated region passes the roundness tests: the marker colour goes
    # on past its circle (tested on the survivors only; it is the costlier test).
    failed[start.index[accept]] = False
    todo = np.nonzero(accept)[0]
    if todo.size:
        reach = continuation(view, cal, p.tuning, fit.fu[todo], fit.fv[todo], fit.fr[todo])
        accept[todo] = reach <= p.tuning.max_continuation
        keep = accept[todo]
        todo, reach = todo[keep], reach[keep]
        accept[todo] = coverage_tests(view, cal, p.tuning, fit, todo, reach)
    fu, fv, fr = final_centres(view, p.tuning, fit, accept)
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
    return markers, failed


def dedupe(markers: list[Marker], rel: float) -> list[Marker]:
    """The best-scored of markers nearer than ``rel`` times the larger radius to each other."""
    markers = sorted(markers, key=lambda m: -m.score)
    out: list[Marker] = []
    for m in markers:
        if all(math.hypot(m.u - o.u, m.v - o.v) > rel * max(m.radius_px, o.radius_px) for o in out):
            out.append(m)
    return out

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
from orbitscan.core.markers.params import DetectionParams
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
from orbitscan.core.markers.view import ImageView

__all__ = ["dedupe", "refine_candidates"]


def _second_pass_judged(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, start: FitStart
) -> tuple[EdgeFit, NDArray[np.bool_], NDArray[np.float64]]:
    """Pass 2 from ``start``, and which of its fits pass the strict tests or are rescued
    (shaded balls), with their inlier fractions."""
    fit = second_pass(view, cal, p, start)
    accept, inlier_frac = accepted_fits(p, start, fit)
    accept |= rescued_fits(view, cal, p, start, fit)
    return fit, accept, inlier_frac


def refine_candidates(
    view: ImageView, cal: MarkerCalibration, p: DetectionParams, c: Candidates
) -> list[Marker]:
    """Two passes of ray edges + robust circle fit for all candidates; strict acceptance tests."""
    if c.u.size == 0:
        return []
    start = first_pass(view, cal, p, c)
    if start is None:
        return []
    fit, accept, inlier_frac = _second_pass_judged(view, cal, p, start)
    # A failed pass 2 whose circle left the one its band was placed on (by centre and radius
    # together) may have cut the edge with that band: again from its own circle.
    off = np.hypot(fit.fu - start.cu, fit.fv - start.cv) + np.abs(fit.fr - start.rr)
    moved = off > p.tuning.retry_move_rel * start.rr
    again = np.nonzero(~accept & moved & np.isfinite(fit.fu) & np.isfinite(fit.fr))[0]
    if again.size:
        start2 = restart_from(fit, again, start.ok1)
        fit2, accept2, inlier2 = _second_pass_judged(view, cal, p, start2)
        pick = np.nonzero(accept2)[0]
        if pick.size:
            fit = with_rows(fit, again[pick], fit2, pick)
            accept[again[pick]] = True
            inlier_frac[again[pick]] = inlier2[pick]
    # The rounded end of an elongated region passes the roundness tests: the marker colour goes
    # on past its circle (tested on the survivors only; it is the costlier test).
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
    return dedupe(markers, p.tuning.dedupe_rel)


def dedupe(markers: list[Marker], rel: float) -> list[Marker]:
    """The best-scored of markers nearer than ``rel`` times the larger radius to each other."""
    markers = sorted(markers, key=lambda m: -m.score)
    out: list[Marker] = []
    for m in markers:
        if all(math.hypot(m.u - o.u, m.v - o.v) > rel * max(m.radius_px, o.radius_px) for o in out):
            out.append(m)
    return out

"""The fine stage's final centres: the first moment of a whole ball's shading-unmixed coverage,
moved from the ellipse centre to the projected ball centre."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.kernels.moment import moment_refine
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.passes import EdgeFit
from orbitscan.core.markers.view import ImageView, contiguous_f64

F64 = NDArray[np.float64]


def final_centres(
    view: ImageView, t: DetectorTuning, f: EdgeFit, accept: NDArray[np.bool_]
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

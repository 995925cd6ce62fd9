"""The fine stage's edge evidence, all candidates at once (compiled kernels): sub-pixel edge
points along rays, their circularity, and their roundness with perspective's stretch removed."""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.kernels.edge import edge_circularity, edge_points
from orbitscan.core.markers.kernels.fit import roundness
from orbitscan.core.markers.params import DetectionParams, DetectorTuning
from orbitscan.core.markers.view import ImageView, contiguous_bool, contiguous_f64


def ray_edge_points(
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
    relative: bool = False,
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
    around the step. With ``relative`` the chroma profile is per unit brightness (that of
    :func:`~orbitscan.core.markers.coverage.relative_chroma`, scaled by ``relative_edge_ref``):
    a ball in a shadow beside sunlit ground keeps its step there, where its plain chroma has
    fallen to the ground's. Returns edge x, y (n, R), valid (n, R), in-image (n, R), contrast
    (n, R).
    """
    t = p.tuning
    ct, st = _ray_directions(p.n_rays if n_rays is None else n_rays)
    return edge_points(  # type: ignore[no-any-return]
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        contiguous_f64(cu),
        contiguous_f64(cv),
        contiguous_f64(s_lo),
        contiguous_f64(s_hi),
        _fractions(n_samples),
        ct,
        st,
        _chroma_direction32(cal),
        bool(adaptive),
        float(p.min_edge_contrast),
        float(t.chroma_weight**2),
        float(t.centroid_half_px),
        float(t.centroid_floor),
        float(t.corner_dark) if relative else -1.0,
        float(t.relative_edge_ref),
    )


@functools.lru_cache(maxsize=16)
def _ray_directions(n_rays: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cosines and sines of ``n_rays`` equally spaced ray directions (cached, shared: the
    kernel takes them at every call and does not write them; kept writeable, as numba types
    a read-only array apart and would compile the kernel again)."""
    theta = np.arange(n_rays) * (2.0 * math.pi / n_rays)
    return np.cos(theta), np.sin(theta)


@functools.lru_cache(maxsize=16)
def _fractions(n_samples: int) -> NDArray[np.float64]:
    """``n_samples`` sample fractions of a ray's band, 0 to 1 (cached, shared, as above)."""
    return np.linspace(0.0, 1.0, n_samples)


@functools.lru_cache(maxsize=16)
def _chroma_direction32(cal: MarkerCalibration) -> NDArray[np.float32]:
    """The calibration's chroma direction in float32 (cached per calibration, shared)."""
    return cal.chroma_direction.astype(np.float32)


def circularity_of_edges(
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


def roundness_of_edges(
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

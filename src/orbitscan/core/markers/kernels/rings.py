"""Compiled ring samples of the default marker detector's shape tests
(:mod:`orbitscan.core.markers.shape_tests`): the pixels nearest points on rings about each
candidate, their marker colour test and their chroma, in one pass per candidate."""

from __future__ import annotations

import numpy as np

from orbitscan.core.markers.kernels.common import pixel_rgb8
from orbitscan.core.markers.kernels.jit import cached_njit
from orbitscan.core.markers.kernels.mask import hsv_passes


@cached_njit
def ring_samples(
    arr: np.ndarray,
    ch: np.ndarray,
    scale: float,
    fu: np.ndarray,
    fv: np.ndarray,
    rho: np.ndarray,
    cos_t: np.ndarray,
    sin_t: np.ndarray,
    direction: np.ndarray,
    dark: float,
    swap: bool,
    min_diff: np.ndarray,
    hdiv: np.ndarray,
    hue_ok: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples of every candidate (centres ``fu, fv`` (n,), px) on its rings (radii ``rho``
    (n, R), px) at the directions ``cos_t, sin_t`` (R, K): each the pixel nearest
    ``(fu + rho cos, fv + rho sin)`` (rounded half to even, clamped into the image).

    Returns, each (n, R, K): whether the point is inside the image; whether the pixel passes
    the marker's colour test (OpenCV's HSV_FULL + inRange, :func:`hsv_passes`, R and B
    swapped with ``swap``) and lies inside; its chroma ``px . direction``; and its chroma per
    unit brightness, that over R + G + B + ``dark``.
    """
    h, w = arr.shape[0], arr.shape[1]
    n, n_rings = rho.shape
    k_n = cos_t.shape[1]
    inside = np.zeros((n, n_rings, k_n), np.bool_)
    marker = np.zeros((n, n_rings, k_n), np.bool_)
    chroma = np.empty((n, n_rings, k_n))
    rel = np.empty((n, n_rings, k_n))
    d0, d1, d2 = direction[0], direction[1], direction[2]
    for i in range(n):
        for q in range(n_rings):
            for k in range(k_n):
                xf = np.rint(fu[i] + rho[i, q] * cos_t[q, k])
                yf = np.rint(fv[i] + rho[i, q] * sin_t[q, k])
                ok = xf >= 0 and yf >= 0 and xf < w and yf < h
                if not (np.isfinite(xf) and np.isfinite(yf)):
                    xf = yf = 0.0
                x = int(min(max(xf, 0.0), w - 1.0))
                y = int(min(max(yf, 0.0), h - 1.0))
                r, g, b = pixel_rgb8(arr, ch, scale, x, y)
                fr, fg, fb = float(r), float(g), float(b)
                c = fr * d0 + fg * d1 + fb * d2
                chroma[i, q, k] = c
                rel[i, q, k] = c / (fr + fg + fb + dark)
                inside[i, q, k] = ok
                if ok:
                    if swap:
                        marker[i, q, k] = hsv_passes(b, g, r, min_diff, hdiv, hue_ok)
                    else:
                        marker[i, q, k] = hsv_passes(r, g, b, min_diff, hdiv, hue_ok)
    return inside, marker, chroma, rel

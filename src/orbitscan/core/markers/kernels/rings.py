"""Compiled ring samples of the default marker detector's shape tests
(:mod:`orbitscan.core.markers.shape_tests`): the pixels nearest points on rings about each
candidate, their marker colour test and their chroma, in one pass per candidate."""

from __future__ import annotations

import numpy as np

from orbitscan.core.markers.kernels.jit import cached_njit
from orbitscan.core.markers.kernels.mask import hsv_passes


@cached_njit(inline=True)
def pixel_rgb8(
    arr: np.ndarray, ch: np.ndarray, scale: float, x: int, y: int
) -> tuple[np.int64, np.int64, np.int64]:
    """The 8-bit R, G, B of pixel (x, y), as ``ImageView.rgb8`` gives it (a 16-bit frame
    scaled in float32 and rounded)."""
    if scale == 1.0:
        return np.int64(arr[y, x, ch[0]]), np.int64(arr[y, x, ch[1]]), np.int64(arr[y, x, ch[2]])
    sc = np.float32(scale)
    out = [np.int64(0)] * 3
    for c in range(3):
        out[c] = np.int64(min(max(np.rint(np.float32(arr[y, x, ch[c]]) * sc), 0.0), 255.0))
    return out[0], out[1], out[2]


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

"""Compiled strong-chroma part of a split window (:func:`orbitscan.core.markers.default`'s
``_strong_part``): the chroma per unit brightness of the window's masked pixels, its high
percentile and the pixels near it, in one pass."""

from __future__ import annotations

import numpy as np

from orbitscan.core.markers.kernels.common import pixel_rgb8, rank_value
from orbitscan.core.markers.kernels.jit import cached_njit


@cached_njit
def strong_part(
    arr: np.ndarray,
    ch: np.ndarray,
    scale: float,
    x0: int,
    y0: int,
    m: np.ndarray,
    direction: np.ndarray,
    dark: float,
    rel: float,
    share: float,
) -> tuple[bool, np.ndarray]:
    """The set pixels of the window mask ``m`` (its pixel (0, 0) the frame's (x0, y0)) whose
    chroma per unit brightness, ``(px . direction) / (R + G + B + dark)`` of the 8-bit pixel,
    is at least ``rel`` times the 99th percentile of theirs (the k-th smallest, k the lesser
    of n - 1 and floor(0.99 n)), as 0/255; and whether they are at most ``share`` of the set
    pixels (False, and an empty mask, when they are more or none is set)."""
    h, w = m.shape
    n = 0
    for i in range(h):
        for j in range(w):
            if m[i, j] > 0:
                n += 1
    out = np.zeros((h, w), np.uint8)
    if n == 0:
        return False, out
    chroma = np.empty(n)
    d0, d1, d2 = direction[0], direction[1], direction[2]
    q = 0
    for i in range(h):
        for j in range(w):
            if m[i, j] > 0:
                r, g, b = pixel_rgb8(arr, ch, scale, x0 + j, y0 + i)
                fr, fg, fb = float(r), float(g), float(b)
                chroma[q] = (fr * d0 + fg * d1 + fb * d2) / (fr + fg + fb + dark)
                q += 1
    k = min(n - 1, int(0.99 * n))
    high = rank_value(chroma.copy(), n, k)  # np.partition's k-th, cheaper on repeated values
    floor = rel * high
    n_strong = 0
    for q in range(n):
        if chroma[q] >= floor:
            n_strong += 1
    if n_strong > share * n:
        return False, out
    q = 0
    for i in range(h):
        for j in range(w):
            if m[i, j] > 0:
                if chroma[q] >= floor:
                    out[i, j] = 255
                q += 1
    return True, out

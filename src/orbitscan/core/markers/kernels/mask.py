"""Compiled colour mask of the default marker detector: OpenCV's 8-bit HSV_FULL + inRange test
of every step-th pixel of a box, read in place."""

from __future__ import annotations

import numpy as np

from orbitscan.core.markers.kernels.jit import cached_njit


@cached_njit
def marker_mask(
    arr: np.ndarray,
    ch: np.ndarray,
    y0: int,
    y1: int,
    x0: int,
    x1: int,
    step: int,
    swap: bool,
    min_diff: np.ndarray,
    hdiv: np.ndarray,
    hue_ok: np.ndarray,
    skip_lone: bool = False,
) -> np.ndarray:
    """255 where 8-bit pixel (y0 + i * step, x0 + j * step) passes the marker's HSV test, else 0.

    The test is OpenCV's ``COLOR_RGB2HSV_FULL`` for 8-bit input (the same integer arithmetic
    and tables; R and B swapped with ``swap``, i.e. ``COLOR_BGR2HSV_FULL``) followed by
    ``cv2.inRange``, so the mask equals that of the subsampled crop: ``min_diff[v]`` (256,) is
    the smallest max - min channel difference whose saturation passes at value v (256: v
    fails), ``hue_ok`` (256,) the accepted hues. The frame is read in place: only the sampled
    pixels are touched.

    With ``skip_lone`` the even rows are read whole and an odd row only about the set pixels
    of its two neighbours, each run found there followed to its ends: every 8-connected region
    is then whole except the runs of an odd row that touch no set pixel above or below, which
    are left out (regions one row tall; the caller must not need them).
    """
    rows = (y1 - y0 + step - 1) // step
    cols = (x1 - x0 + step - 1) // step
    out = np.zeros((rows, cols), np.uint8)
    c0, c1, c2 = ch[0], ch[1], ch[2]
    if swap:
        c0, c2 = c2, c0
    # Each row flat, read at unsigned offsets: numba then adds no negative-index wrap to every
    # read (~0.83x the time of arr[y, x, c] on the 4000x3000 frames' coarse pass).
    nc = arr.shape[2]
    u0, u1, u2 = np.uint64(c0), np.uint64(c1), np.uint64(c2)
    u_step = np.uint64(step * nc)
    u_x0 = np.uint64(x0 * nc)
    row_set = np.zeros(rows, np.bool_)
    for i in range(0, rows, 2 if skip_lone else 1):
        row = arr[y0 + i * step].ravel()
        o = out[i]
        at = u_x0
        for j in range(cols):
            if hsv_passes(row[at + u0], row[at + u1], row[at + u2], min_diff, hdiv, hue_ok):
                o[j] = 255
                row_set[i] = True
            at += u_step
    if not skip_lone:
        return out
    seen = np.zeros(cols, np.int64)  # the odd row that last read each column, plus one
    for i in range(1, rows, 2):
        up = row_set[i - 1]
        down = i + 1 < rows and row_set[i + 1]
        if not (up or down):
            continue
        row = arr[y0 + i * step].ravel()
        o = out[i]
        above = out[i - 1]
        below = out[i + 1] if down else above
        stamp = i + 1
        for c in range(cols):
            if not ((up and above[c]) or (down and below[c])):
                continue
            for j in range(max(c - 1, 0), min(c + 2, cols)):
                if seen[j] == stamp:
                    continue
                seen[j] = stamp
                at = u_x0 + np.uint64(j) * u_step
                if not hsv_passes(row[at + u0], row[at + u1], row[at + u2], min_diff, hdiv, hue_ok):
                    continue
                o[j] = 255
                # the run through j, both ways (pixels read before are known already)
                for dk in (-1, 1):
                    k = j + dk
                    while 0 <= k < cols and seen[k] != stamp:
                        seen[k] = stamp
                        at = u_x0 + np.uint64(k) * u_step
                        if not hsv_passes(
                            row[at + u0], row[at + u1], row[at + u2], min_diff, hdiv, hue_ok
                        ):
                            break
                        o[k] = 255
                        k += dk
    return out


@cached_njit(inline=True)
def hsv_passes(
    r: int, g: int, b: int, min_diff: np.ndarray, hdiv: np.ndarray, hue_ok: np.ndarray
) -> bool:
    """Whether one 8-bit pixel (R, G, B; swapped by the caller for reds) passes the marker's
    HSV_FULL + inRange test (:func:`marker_mask`'s tables)."""
    v = max(b, g, r)
    diff = np.int64(v - min(b, g, r))
    if diff < min_diff[v]:  # value or saturation fails
        return False
    ri = np.int64(r)
    gi = np.int64(g)
    bi = np.int64(b)
    if v == r:
        h = gi - bi
    elif v == g:
        h = bi - ri + 2 * diff
    else:
        h = ri - gi + 4 * diff
    h = (h * hdiv[diff] + 2048) >> 12
    if h < 0:
        h += 256
    return bool(hue_ok[min(h, 255)])

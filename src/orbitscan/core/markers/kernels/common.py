"""Small compiled helpers the marker kernels share: a pixel's 8-bit colour, masked sorts and
medians, percentile ratios and small linear solves."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.markers.kernels.jit import cached_njit


@cached_njit(inline=True)
def _to_8bit(value: float, scale: float) -> np.int64:
    """One channel scaled to 8 bit as ``ImageView.rgb8`` does: in float32, rounded, clipped."""
    return np.int64(min(max(np.rint(np.float32(value) * np.float32(scale)), 0.0), 255.0))


@cached_njit(inline=True)
def pixel_rgb8(
    arr: np.ndarray, ch: np.ndarray, scale: float, x: int, y: int
) -> tuple[np.int64, np.int64, np.int64]:
    """The 8-bit R, G, B of pixel (x, y) (channels ``ch``), as ``ImageView.rgb8`` gives it."""
    r, g, b = arr[y, x, ch[0]], arr[y, x, ch[1]], arr[y, x, ch[2]]
    if scale == 1.0:
        return np.int64(r), np.int64(g), np.int64(b)
    return _to_8bit(r, scale), _to_8bit(g, scale), _to_8bit(b, scale)


@cached_njit
def masked_sorted(a: np.ndarray, mask: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """The masked entries of a 1-D array, sorted (gathered through ``buf``, as long as ``a``)."""
    cnt = 0
    for j in range(a.shape[0]):
        if mask[j]:
            buf[cnt] = a[j]
            cnt += 1
    return np.sort(buf[:cnt])


@cached_njit
def masked_median_row(a: np.ndarray, mask: np.ndarray, buf: np.ndarray) -> float:
    """Median of the masked entries of a 1-D array (0 when none): mean of the two middle ones."""
    srt = masked_sorted(a, mask, buf)
    cnt = srt.shape[0]
    if cnt == 0:
        return 0.0
    lo = (cnt - 1) // 2
    hi = min(cnt // 2, a.shape[0] - 1)
    return 0.5 * (srt[lo] + srt[hi])


@cached_njit
def median_of(buf: np.ndarray, n: int) -> float:
    """The median of ``buf[:n]`` as ``np.median`` gives it (nan for n = 0), ``buf`` untouched.

    Exact, and cheaper than numpy's selection on the thousands of values of a coverage window,
    which repeat (chroma of 8-bit pixels) and make its partitions lopsided: the middle rank is
    found by :func:`rank_value`; for an even count the next one is that value again or the
    least greater one. Values with a nan go to ``np.median``.
    """
    if n == 0:
        return math.nan
    for k in range(n):
        if buf[k] != buf[k]:
            return float(np.median(buf[:n]))
    work = buf[:n].copy()
    r1 = (n - 1) // 2
    a = rank_value(work, n, r1)
    if n % 2 == 1:
        return float(a)
    at_most = 0
    above = math.inf
    for k in range(n):
        v = buf[k]
        if v <= a:
            at_most += 1
        elif v < above:
            above = v
    b = a if at_most > r1 + 1 else above
    return float((a + b) / 2)


@cached_njit
def rank_value(work: np.ndarray, m: int, r: int) -> float:
    """The ``r``-th smallest (from 0) of ``work[:m]`` (no nan; ``work`` is reordered): the
    values are counted into bins of equal width between their least and greatest (a monotone
    map, so the rank falls in a known bin), that bin's values kept, and again, until they are
    few (sorted) or all equal."""
    while True:
        if m <= 32:
            srt = np.sort(work[:m])
            return float(srt[r])
        lo = work[0]
        hi = work[0]
        for k in range(m):
            v = work[k]
            if v < lo:
                lo = v
            elif v > hi:
                hi = v
        if lo == hi:
            return float(lo)
        nb = max(16, m // 4)
        scale = nb / (hi - lo)
        # infinite values, or values too close or too far apart to bin: sorted
        if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(scale) and scale > 0):
            srt = np.sort(work[:m])
            return float(srt[r])
        count = np.zeros(nb, np.int64)
        for k in range(m):
            count[min(int((work[k] - lo) * scale), nb - 1)] += 1
        below = 0
        b = 0
        while below + count[b] <= r:
            below += count[b]
            b += 1
        j = 0
        for k in range(m):
            v = work[k]
            if min(int((v - lo) * scale), nb - 1) == b:
                work[j] = v
                j += 1
        m = j
        r -= below


@cached_njit
def solve3(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """3x3 solve by Cramer's rule (a determinant below 1e-300 taken as 1e-300)."""
    a00, a01, a02 = a[0, 0], a[0, 1], a[0, 2]
    a10, a11, a12 = a[1, 0], a[1, 1], a[1, 2]
    a20, a21, a22 = a[2, 0], a[2, 1], a[2, 2]
    c00 = a11 * a22 - a12 * a21
    c01 = a02 * a21 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c10 = a12 * a20 - a10 * a22
    c11 = a00 * a22 - a02 * a20
    c12 = a02 * a10 - a00 * a12
    c20 = a10 * a21 - a11 * a20
    c21 = a01 * a20 - a00 * a21
    c22 = a00 * a11 - a01 * a10
    det = a00 * c00 + a01 * c10 + a02 * c20
    if not abs(det) > 1e-300:
        det = 1e-300
    b0, b1, b2 = b[0], b[1], b[2]
    return (
        (c00 * b0 + c01 * b1 + c02 * b2) / det,
        (c10 * b0 + c11 * b1 + c12 * b2) / det,
        (c20 * b0 + c21 * b1 + c22 * b2) / det,
    )


@cached_njit
def p10_p90_ratio(d: np.ndarray, valid: np.ndarray, buf: np.ndarray) -> float:
    """10th / 90th percentile of the valid entries of d (0 for fewer than 3 or a zero p90)."""
    m = d.shape[0]
    srt = masked_sorted(d, valid, buf)
    cnt = srt.shape[0]
    if cnt < 3:
        return 0.0
    q10 = srt[min(max(int(0.1 * (cnt - 1)), 0), m - 1)]
    q90 = srt[min(max(int(0.9 * (cnt - 1)), 0), m - 1)]
    if not (np.isfinite(q90) and q90 > 0):
        return 0.0
    return q10 / q90


@cached_njit
def solve_small(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b (k x k, k small) by Gaussian elimination with partial pivoting.

    NaN everywhere for a singular (or non-finite) system, so no test on the result can pass.
    """
    k = b.shape[0]
    m = a.copy()
    x = b.copy()
    for c in range(k):
        p = c
        for q in range(c + 1, k):
            if abs(m[q, c]) > abs(m[p, c]):
                p = q
        if not abs(m[p, c]) >= 1e-12:
            return np.full(k, np.nan)
        if p != c:
            for t in range(k):
                m[c, t], m[p, t] = m[p, t], m[c, t]
            x[c], x[p] = x[p], x[c]
        for q in range(c + 1, k):
            f = m[q, c] / m[c, c]
            for t in range(c, k):
                m[q, t] -= f * m[c, t]
            x[q] -= f * x[c]
    for c in range(k - 1, -1, -1):
        acc = x[c]
        for t in range(c + 1, k):
            acc -= m[c, t] * x[t]
        x[c] = acc / m[c, c]
    return x

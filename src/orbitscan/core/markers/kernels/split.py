"""Compiled split of a detector window into ball pieces: the closing, hole filling and
distance-transform peaks of the default detector, equal to the OpenCV/numpy calls they replace.

Each kernel reproduces, bit for bit, what the detector computed before with OpenCV and numpy
(that code is kept as the reference in tests/core/markers/test_split_kernel.py):

- ``close_fill``: ``cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((k, k)))`` (a k x k dilation
  then erosion with OpenCV's anchor k // 2, i.e. offsets -(k // 2) .. k - 1 - k // 2 also for
  even k, and its default border: pixels outside the window take no part), then the holes
  filled: the zero pixels that no 4-connected path of zero pixels joins to the window's border
  (what a ``cv2.floodFill`` from outside a zero-padded copy leaves unreached) set.
- ``dt_peaks``: on ``cv2.distanceTransform(mask, cv2.DIST_L2, 5)``, the pixels at least
  ``thr`` from the background that are within ``tol`` of the maximum of their odd k2 x k2
  neighbourhood (float32 arithmetic, as numpy's ``dt >= cv2.dilate(dt, ones) - 1e-3``),
  grouped into 8-connected components in the order ``cv2.connectedComponentsWithStats``
  numbers them (its block-based scan: by the first 2 x 2 block of the window holding one of
  their pixels, blocks in raster order), with their centroids (float64 means of x and y) and
  the distance at each centroid's nearest pixel (halves to even, as Python's ``round``).

The distance transform itself stays OpenCV's: the wheels run it through IPP
(``ippiDistanceTransform_5x5_8u32f``, float32, dispatched per CPU), whose last bits at distances
past ~30 px a plain float32 two-pass chamfer does not reproduce (OpenCV's own fixed-point
version differs from it too).

A window is small (hundreds to a few thousand pixels), so the OpenCV/numpy calls were mostly
per-call overhead; these kernels do the steps before and after the distance transform in one
call each.
"""

from __future__ import annotations

import numpy as np

from orbitscan.core.markers.kernels.jit import cached_njit

# The kernels index 2-D arrays directly: a row view or a call passing arrays costs numba a
# reference count (tens of ns), more than a row of a small window.

_ONES = np.uint64(0xFFFFFFFFFFFFFFFF)
_ONE = np.uint64(1)


@cached_njit
def _pack(m: np.ndarray, words: int) -> np.ndarray:
    """The rows of a mask as bits: pixel x of a row is bit x % 64 of word x // 64."""
    h, w = m.shape
    bits = np.zeros((h, words), np.uint64)
    for y in range(h):
        for i in range(words):
            acc = np.uint64(0)
            for x in range(64 * i, min(w, 64 * i + 64)):
                acc |= np.uint64(m[y, x] != 0) << np.uint64(x - 64 * i)
            bits[y, i] = acc
    return bits


@cached_njit
def _box(bits: np.ndarray, w: int, k: int, erode: bool) -> np.ndarray:
    """OpenCV's dilation (or erosion) of a bit-packed mask of width w by a k x k square: the
    OR (AND) of the pixels at offsets -(k // 2) .. k - 1 - k // 2 (OpenCV's anchor, also for an
    even k) in x and y, the pixels outside the mask taking no part (read as 0 by the OR, as 1
    by the AND); along the rows, then along the columns (a square is separable)."""
    h, words = bits.shape
    lo = k // 2
    hi = k - 1 - lo
    edge = _ONES if erode else np.uint64(0)
    tail = np.uint64(w & 63)
    last = _ONES if tail == 0 else (_ONE << tail) - _ONE  # the used bits of the last word
    pad = ~last if erode else np.uint64(0)  # unused bits, read as outside the mask
    rows = np.empty((h, words), np.uint64)
    for y in range(h):
        for i in range(words):
            acc = edge
            for d in range(-lo, hi + 1):
                base = 64 * i + d  # bit x of this word reads bit x + d
                j = base >> 6
                r = np.uint64(base & 63)
                lo_w = edge
                if 0 <= j < words:
                    lo_w = bits[y, j] | (pad if j == words - 1 else np.uint64(0))
                v = lo_w
                if r != 0:
                    hi_w = edge
                    if 0 <= j + 1 < words:
                        hi_w = bits[y, j + 1] | (pad if j + 1 == words - 1 else np.uint64(0))
                    v = (lo_w >> r) | (hi_w << (np.uint64(64) - r))
                acc = (acc & v) if erode else (acc | v)
            rows[y, i] = acc
    out = np.empty((h, words), np.uint64)
    for y in range(h):
        for i in range(words):
            acc = edge
            for yy in range(max(0, y - lo), min(h, y + hi + 1)):
                acc = (acc & rows[yy, i]) if erode else (acc | rows[yy, i])
            out[y, i] = acc & last if i == words - 1 else acc
    return out


@cached_njit(inline=True)
def _fill_up(gen: np.uint64, pro: np.uint64) -> np.uint64:
    """``gen`` grown toward higher bits through the set bits of ``pro`` (occluded fill)."""
    gen |= pro & (gen << np.uint64(1))
    pro &= pro << np.uint64(1)
    gen |= pro & (gen << np.uint64(2))
    pro &= pro << np.uint64(2)
    gen |= pro & (gen << np.uint64(4))
    pro &= pro << np.uint64(4)
    gen |= pro & (gen << np.uint64(8))
    pro &= pro << np.uint64(8)
    gen |= pro & (gen << np.uint64(16))
    pro &= pro << np.uint64(16)
    return gen | (pro & (gen << np.uint64(32)))


@cached_njit(inline=True)
def _fill_down(gen: np.uint64, pro: np.uint64) -> np.uint64:
    """``gen`` grown toward lower bits through the set bits of ``pro`` (occluded fill)."""
    gen |= pro & (gen >> np.uint64(1))
    pro &= pro >> np.uint64(1)
    gen |= pro & (gen >> np.uint64(2))
    pro &= pro >> np.uint64(2)
    gen |= pro & (gen >> np.uint64(4))
    pro &= pro >> np.uint64(4)
    gen |= pro & (gen >> np.uint64(8))
    pro &= pro >> np.uint64(8)
    gen |= pro & (gen >> np.uint64(16))
    pro &= pro >> np.uint64(16)
    return gen | (pro & (gen >> np.uint64(32)))


@cached_njit(inline=True)
def _spread_row(reach: np.ndarray, free: np.ndarray, y: int) -> None:
    """Grow row y of ``reach`` along the runs of ``free`` it touches (both ways, across words)."""
    words = reach.shape[1]
    top = np.uint64(63)
    carry = np.uint64(0)
    for i in range(words):
        g = _fill_up(reach[y, i] | (carry & free[y, i]), free[y, i])
        reach[y, i] = g
        carry = (g >> top) & _ONE
    carry = np.uint64(0)
    for i in range(words - 1, -1, -1):
        g = _fill_down(reach[y, i] | ((carry << top) & free[y, i]), free[y, i])
        reach[y, i] = g
        carry = g & _ONE


@cached_njit
def _fill_holes(bits: np.ndarray, w: int) -> None:
    """Set the enclosed holes of a bit-packed mask of width w in place: the zero pixels that no
    4-connected path of zero pixels joins to the mask's border. Each row's zero pixels left of
    its first and right of its last set pixel (all of them in the first and last rows) are
    reached; the others grow from them, row by row down and up, until nothing changes."""
    h, words = bits.shape
    tail = np.uint64(w & 63)
    last = _ONES if tail == 0 else (_ONE << tail) - _ONE
    free = np.empty((h, words), np.uint64)
    reach = np.zeros((h, words), np.uint64)
    inner = False  # a zero pixel not reached yet
    for y in range(h):
        for i in range(words):
            free[y, i] = ~bits[y, i] & (last if i == words - 1 else _ONES)
        if y == 0 or y == h - 1:
            for i in range(words):
                reach[y, i] = free[y, i]
            continue
        for i in range(words):  # from the left border up to the first set pixel
            reach[y, i] = free[y, i]
            if bits[y, i] != 0:
                low = bits[y, i] & (~bits[y, i] + _ONE)
                reach[y, i] = low - _ONE
                break
        for i in range(words - 1, -1, -1):  # from the last set pixel to the right border
            if bits[y, i] == 0:
                reach[y, i] |= free[y, i]
                continue
            smear = _fill_down(bits[y, i], _ONES)  # the bits up to the highest set one
            reach[y, i] |= free[y, i] & ~smear
            break
        for i in range(words):
            inner |= free[y, i] & ~reach[y, i] != 0
    if not inner:
        return
    changed = True
    while changed:
        changed = False
        for step in (1, -1):
            for y in range(1, h) if step == 1 else range(h - 2, -1, -1):
                grow = False
                for i in range(words):
                    new = free[y, i] & ~reach[y, i] & reach[y - step, i]
                    if new != 0:
                        reach[y, i] |= new
                        grow = True
                if grow:
                    _spread_row(reach, free, y)
                    changed = True
    for y in range(h):
        for i in range(words):
            bits[y, i] |= free[y, i] & ~reach[y, i]


@cached_njit
def close_fill(m: np.ndarray, k: int) -> np.ndarray:
    """A window's 0/255 mask closed by a k x k square (``cv2.morphologyEx(m, cv2.MORPH_CLOSE,
    np.ones((k, k), np.uint8))``), its holes then set; on the rows packed into 64-bit words."""
    h, w = m.shape
    words = max(1, (w + 63) >> 6)
    bits = _box(_box(_pack(m, words), w, k, False), w, k, True)
    _fill_holes(bits, w)
    out = np.empty((h, w), np.uint8)
    for y in range(h):
        for i in range(words):
            b = bits[y, i]
            for x in range(64 * i, min(w, 64 * i + 64)):
                out[y, x] = np.uint8(((b >> np.uint64(x - 64 * i)) & _ONE) * np.uint64(255))
    return out


@cached_njit(inline=True)
def _is_peak(dt: np.ndarray, y: int, x: int, a: int, tol: np.float32) -> bool:
    """Whether no pixel of the (2 a + 1)-square around (y, x) inside the window is more than
    ``tol`` (float32) above it: ``dt >= dilate(dt) - tol`` at one pixel, exactly (rounding is
    monotonic, so max(dt) - tol rounds as the largest of dt - tol does)."""
    h, w = dt.shape
    v = dt[y, x]
    for yy in range(max(0, y - a), min(h, y + a + 1)):
        for xx in range(max(0, x - a), min(w, x + a + 1)):
            if dt[yy, xx] - tol > v:
                return False
    return True


@cached_njit
def _near_max(dt: np.ndarray, a: int) -> np.ndarray:
    """Each pixel's maximum over its (2 a + 1)-square inside the window (``cv2.dilate``),
    rows then columns."""
    h, w = dt.shape
    rows = np.empty((h, w), np.float32)
    for y in range(h):
        for x in range(w):
            v = dt[y, x]
            for xx in range(max(0, x - a), min(w, x + a + 1)):
                v = max(v, dt[y, xx])
            rows[y, x] = v
    out = np.empty((h, w), np.float32)
    for y in range(h):
        for x in range(w):
            v = rows[y, x]
            for yy in range(max(0, y - a), min(h, y + a + 1)):
                v = max(v, rows[yy, x])
            out[y, x] = v
    return out


@cached_njit
def peak_mask(
    dt: np.ndarray, floor: float, thr: float, tol: np.float32, k2: int, how: int
) -> tuple[np.ndarray, np.ndarray]:
    """The peak pixels of a distance transform, as a mask and as raster indices (none when no
    pixel is ``floor`` far from the background): ``dt >= thr`` and ``dt >= dilate(dt, k2 x k2)
    - tol`` (float32; k2 odd). The pixels that pass the 3 x 3 test are tested on their own
    square (``how`` 1) or against the dilation of the whole window (2); 0: the cheaper."""
    h, w = dt.shape
    a = k2 // 2
    peak = np.zeros((h, w), np.bool_)
    idx = np.empty(h * w, np.int64)
    n = 0
    far = False
    for y in range(h):
        for x in range(w):
            v = dt[y, x]
            far |= v >= floor
            if v >= thr and _is_peak(dt, y, x, 1, tol):
                peak[y, x] = True
                idx[n] = y * w + x
                n += 1
    if not far:
        return np.zeros((h, w), np.bool_), idx[:0]
    if n == 0 or a <= 1:
        return peak, idx[:n]
    whole = how == 2 or (how == 0 and n * k2 > 2 * h * w)  # a plateau: two passes of k2
    near = _near_max(dt, a) if whole else dt
    kept = 0
    for c in range(n):
        y = idx[c] // w
        x = idx[c] - y * w
        ok = dt[y, x] >= near[y, x] - tol if whole else _is_peak(dt, y, x, a, tol)
        peak[y, x] = ok
        if ok:
            idx[kept] = idx[c]
            kept += 1
    return peak, idx[:kept]


@cached_njit
def dt_peaks(
    dt: np.ndarray, floor: float, thr: float, tol: np.float32, k2: int
) -> tuple[np.ndarray, np.ndarray]:
    """The peak components of a window's distance transform (see the module docstring):
    centroid x, y (n, 2; float64) and ``dt`` at the centroid's nearest pixel (n,; float32), in
    OpenCV's label order; none when no pixel is ``floor`` far from the background.

    A peak pixel has ``dt >= thr`` and ``dt >= dilate(dt, k2 x k2) - tol`` (float32; k2 odd).
    """
    peak, idx = peak_mask(dt, floor, thr, tol, k2, 0)
    return _components(dt, peak, idx)


@cached_njit
def _components(dt: np.ndarray, peak: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8-connected components of ``peak`` (its pixels ``idx`` in raster order; cleared on
    the way), numbered as OpenCV's block-based labelling numbers them (by the first 2 x 2 block
    holding one of their pixels, blocks in raster order): each one's centroid x, y and ``dt``
    at its nearest pixel."""
    h, w = peak.shape
    stack = np.empty(idx.shape[0], np.int64)
    sx = np.zeros(idx.shape[0], np.int64)
    sy = np.zeros(idx.shape[0], np.int64)
    area = np.zeros(idx.shape[0], np.int64)
    block = np.empty(idx.shape[0], np.int64)
    n = 0
    for start in idx:
        y0 = start // w
        x0 = start - y0 * w
        if not peak[y0, x0]:
            continue
        peak[y0, x0] = False
        stack[0] = start
        top = 1
        first = (y0 >> 1) * w + (x0 >> 1)
        while top > 0:
            top -= 1
            y = stack[top] // w
            x = stack[top] - y * w
            sx[n] += x
            sy[n] += y
            area[n] += 1
            first = min(first, (y >> 1) * w + (x >> 1))
            for yy in range(max(0, y - 1), min(h, y + 2)):
                for xx in range(max(0, x - 1), min(w, x + 2)):
                    if peak[yy, xx]:
                        peak[yy, xx] = False
                        stack[top] = yy * w + xx
                        top += 1
        block[n] = first
        n += 1
    order = np.argsort(block[:n])
    centre = np.empty((n, 2))
    at = np.empty(n, np.float32)
    for c in range(n):
        j = order[c]
        centre[c, 0] = sx[j] / area[j]
        centre[c, 1] = sy[j] / area[j]
        at[c] = dt[int(np.rint(centre[c, 1])), int(np.rint(centre[c, 0]))]
    return centre, at

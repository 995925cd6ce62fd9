"""Compiled coverage of a candidate's window (:mod:`orbitscan.core.markers.coverage`): the
relative chroma, its medians, the coverage and its shape figures in one pass each."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.markers.kernels.common import median_of, pixel_rgb8
from orbitscan.core.markers.kernels.jit import cached_njit


@cached_njit
def coverage_window(
    arr: np.ndarray,
    ch: np.ndarray,
    x0: int,
    y0: int,
    h: int,
    w: int,
    dx0: float,
    dy0: float,
    r: float,
    direction: np.ndarray,
    dark: float,
    reach_rel: float,
    outer_rel: float,
    sectors: int = 8,
    split_ratio: float = 1.5,
    split_floor: float = 0.0,
    step: int = 1,
) -> tuple[np.ndarray, float, float]:
    """The coverage of the 8-bit window ``arr[y0:y0 + h * step:step, x0:x0 + w * step:step]``
    (channels R, G, B at ``ch``; its pixel (0, 0) at offset (dx0, dy0) px from the candidate's
    centre, its pixels ``step`` px apart) of radius r (px), and the ground's scatter over the
    contrast.

    The chroma is (px . direction) / (R + G + B + dark); the own chroma the median inside
    0.6 r, the ground's the median from ``reach_rel`` r to ``outer_rel`` r; the coverage the
    chroma scaled from the ground's to the own, clipped to [0, 1], 0 beyond ``reach_rel`` r.
    The noise is 1.4826 the median absolute deviation of the chroma beyond ``reach_rel`` r
    over the own chroma's contrast to its median; the faint test's noise the same with each of
    ``sectors`` equal sectors' deviations taken about that sector's own median where their
    brightness medians (R + G + B) span ``split_ratio`` or more (a ring across a shadow's
    edge holds two grounds) and the noise is over ``split_floor``, else the noise.
    """
    chroma = np.empty((h, w))
    in_reach = np.empty((h, w), np.bool_)
    own = np.empty(h * w)
    ground = np.empty(h * w)
    far = np.empty(h * w)
    n_own = n_ground = n_far = 0
    d0, d1, d2 = direction[0], direction[1], direction[2]
    c0, c1, c2 = ch[0], ch[1], ch[2]
    # squared distances (a hypot per pixel cost a fifth of the kernel)
    own2, reach2, outer2 = (0.6 * r) ** 2, (reach_rel * r) ** 2, (outer_rel * r) ** 2
    for i in range(h):
        dy2 = (dy0 + i * step) ** 2
        row = arr[y0 + i * step]
        for j in range(w):
            x = x0 + j * step
            p0 = float(row[x, c0])
            p1 = float(row[x, c1])
            p2 = float(row[x, c2])
            c = (p0 * d0 + p1 * d1 + p2 * d2) / (p0 + p1 + p2 + dark)
            q = (dx0 + j * step) ** 2 + dy2
            chroma[i, j] = c
            in_reach[i, j] = q <= reach2
            if q <= own2:
                own[n_own] = c
                n_own += 1
            if q >= reach2:
                far[n_far] = c
                n_far += 1
                if q <= outer2:
                    ground[n_ground] = c
                    n_ground += 1
    own_c = median_of(own, n_own)
    ground_c = median_of(ground, n_ground)
    contrast = own_c - ground_c
    if contrast < 1e-3:
        contrast = 1e-3
    cover = np.zeros((h, w))
    for i in range(h):
        for j in range(w):
            if not in_reach[i, j]:
                continue
            c = (chroma[i, j] - ground_c) / contrast
            if c < 0.0:
                c = 0.0
            elif c > 1.0:
                c = 1.0
            cover[i, j] = c
    far_c = median_of(far, n_far)
    scale = own_c - far_c
    if scale < 1e-3:
        scale = 1e-3
    for k in range(n_far):
        far[k] = abs(far[k] - far_c)
    noise = 1.4826 * median_of(far, n_far) / scale
    faint_noise = noise
    if n_far > 0 and noise > split_floor:
        faint_noise = _split_noise(
            arr, ch, x0, y0, h, w, dx0, dy0, chroma, reach2, sectors, split_ratio, step
        )
        faint_noise = noise if math.isnan(faint_noise) else faint_noise / scale
    return cover, noise, faint_noise


@cached_njit
def _split_noise(
    arr: np.ndarray,
    ch: np.ndarray,
    x0: int,
    y0: int,
    h: int,
    w: int,
    dx0: float,
    dy0: float,
    chroma: np.ndarray,
    reach2: float,
    sectors: int,
    split_ratio: float,
    step: int,
) -> float:
    """1.4826 the median absolute deviation of the chroma at ``reach2`` px^2 (squared distance)
    and beyond, each pixel's taken about its sector's median, where the sectors' brightness
    medians span ``split_ratio`` or more (a ring across a shadow's edge); nan where they do
    not."""
    n = h * w
    far = np.empty(n)
    far_b = np.empty(n)
    far_k = np.empty(n, np.int64)
    per = sectors / (2.0 * math.pi)
    m = 0
    for i in range(h):
        dy = dy0 + i * step
        y = y0 + i * step
        for j in range(w):
            dx = dx0 + j * step
            if dx * dx + dy * dy >= reach2:
                x = x0 + j * step
                far[m] = chroma[i, j]
                far_b[m] = (
                    float(arr[y, x, ch[0]]) + float(arr[y, x, ch[1]]) + float(arr[y, x, ch[2]])
                )
                far_k[m] = min(int((math.atan2(dy, dx) + math.pi) * per), sectors - 1)
                m += 1
    bright = _sector_medians(far_b, far_k, m, sectors)
    if not np.nanmax(bright) >= split_ratio * max(np.nanmin(bright), 1.0):
        return math.nan
    mid = _sector_medians(far, far_k, m, sectors)
    for k in range(m):
        far[k] = abs(far[k] - mid[far_k[k]])
    return 1.4826 * median_of(far, m)


@cached_njit
def _sector_medians(vals: np.ndarray, keys: np.ndarray, n: int, sectors: int) -> np.ndarray:
    """The median of ``vals[:n]`` in each sector ``keys`` (nan for an empty one)."""
    out = np.full(sectors, np.nan)
    buf = np.empty(n)
    for s in range(sectors):
        m = 0
        for k in range(n):
            if keys[k] == s:
                buf[m] = vals[k]
                m += 1
        if m > 0:
            out[s] = float(np.median(buf[:m]))
    return out


@cached_njit
def coverage_figures(
    cover: np.ndarray,
    dx0: float,
    dy0: float,
    inner: float,
    outer: float,
    sectors: int,
    step: int = 1,
) -> np.ndarray:
    """Shape figures of a coverage (h, w) whose pixel (0, 0) lies at offset (dx0, dy0) px from
    the candidate's centre, its pixels ``step`` px apart: [mass (px^2), a4, a4_near, c2 real,
    c2 imaginary, notch] as
    :func:`orbitscan.core.markers.coverage.coverage_shape` defines them (``notch``: the least
    of ``sectors`` sectors' mean coverage in the ring ``inner`` to ``outer`` px over their
    median's, :func:`orbitscan.core.markers.coverage.sector_floor`)."""
    h, w = cover.shape
    mass = sx = sy = 0.0
    count = np.zeros(sectors, np.int64)
    weight = np.zeros(sectors)
    in2, out2 = inner * inner, outer * outer
    per = sectors / (2.0 * math.pi)
    for i in range(h):
        y = dy0 + i * step
        for j in range(w):
            x = dx0 + j * step
            c = cover[i, j]
            mass += c
            sx += c * x
            sy += c * y
            d2 = x * x + y * y
            if d2 >= in2 and d2 <= out2:
                k = int((math.atan2(y, x) + math.pi) * per)
                if k > sectors - 1:
                    k = sectors - 1
                count[k] += 1
                weight[k] += c
    cx, cy = sx / mass, sy / mass
    s4 = s2 = 0.0
    sz4 = sz2 = snear = 0j
    for i in range(h):
        y = dy0 + i * step - cy
        for j in range(w):
            c = cover[i, j]
            if c == 0.0:  # adds nothing (most of the window: beyond the reach, the ground)
                continue
            z = complex(dx0 + j * step - cx, y)
            z2 = z * z
            az2 = abs(z2)
            z4 = z2 * z2
            s4 += c * az2 * az2
            s2 += c * az2
            sz4 += c * z4
            sz2 += c * z2
            snear += c * z4 / max(az2, 1e-12)
    out = np.empty(6)
    out[0] = mass * step * step
    out[1] = abs(sz4) / max(s4, 1e-9)
    out[2] = abs(snear) / max(s2, 1e-9)
    c2 = sz2 / max(s2, 1e-9)
    out[3] = c2.real
    out[4] = c2.imag
    out[5] = _floor_of(count, weight)
    return out


@cached_njit
def _floor_of(count: np.ndarray, weight: np.ndarray) -> float:
    """The least held sector's mean over the median held sector's (1 when none is held or the
    median is 0)."""
    held = count > 0
    n = int(held.sum())
    if n == 0:
        return 1.0
    mean = weight[held] / count[held]
    mid = float(np.median(mean))
    return float(mean.min()) / mid if mid > 0 else 1.0


@cached_njit
def coverage_harmonics_of(
    cover: np.ndarray, dx0: float, dy0: float, orders: np.ndarray, step: int = 1
) -> np.ndarray:
    """|sum c (z - z0)^m| / sum c |z - z0|^m about the coverage's centroid z0 for each order m
    (coverage (h, w), pixel (0, 0) at offset (dx0, dy0) px, its pixels ``step`` px apart)."""
    h, w = cover.shape
    mass = sx = sy = 0.0
    for i in range(h):
        for j in range(w):
            c = cover[i, j]
            mass += c
            sx += c * (dx0 + j * step)
            sy += c * (dy0 + i * step)
    cx, cy = sx / mass, sy / mass
    m = orders.size
    num = np.zeros(m, np.complex128)
    den = np.zeros(m)
    for i in range(h):
        y = dy0 + i * step - cy
        for j in range(w):
            c = cover[i, j]
            if c == 0.0:  # adds nothing
                continue
            z = complex(dx0 + j * step - cx, y)
            for k in range(m):
                zm = _power(z, orders[k])
                num[k] += c * zm
                den[k] += c * abs(zm)
    out = np.empty(m)
    for k in range(m):
        out[k] = abs(num[k]) / max(den[k], 1e-9)
    return out


@cached_njit(inline=True)
def _power(z: complex, n: int) -> complex:
    """z^n for n >= 1, by numpy's order of products (z (z z) for 3, (z z)(z z) for 4)."""
    if n == 1:
        return z
    if n == 2:
        return z * z
    if n == 3:
        return z * (z * z)
    out = 1.0 + 0j
    p = z
    while n > 0:
        if n & 1:
            out = out * p
        n >>= 1
        p = p * p
    return out


@cached_njit
def darker_than_ground(
    arr: np.ndarray,
    ch: np.ndarray,
    scale: float,
    u: np.ndarray,
    v: np.ndarray,
    r: np.ndarray,
    ring_x: np.ndarray,
    ring_y: np.ndarray,
    rel: float,
) -> np.ndarray:
    """Whether each candidate (centre ``u, v``, radius ``r``; px) is darker than its ground:
    the median R + G + B (8 bit; the upper of the two middle ones) of the pixels nearest the
    first half of the sample offsets ``ring_x, ring_y`` (in r; clamped into the image) at
    most ``rel`` times that of the second half."""
    h, w = arr.shape[0], arr.shape[1]
    m = ring_x.shape[0]
    half = m // 2
    bright = np.empty(m, np.int64)
    out = np.zeros(u.shape[0], np.bool_)
    for i in range(u.shape[0]):
        for k in range(m):
            x = min(max(int(np.rint(u[i] + r[i] * ring_x[k])), 0), w - 1)
            y = min(max(int(np.rint(v[i] + r[i] * ring_y[k])), 0), h - 1)
            r8, g8, b8 = pixel_rgb8(arr, ch, scale, x, y)
            bright[k] = r8 + g8 + b8
        _sort_range(bright, 0, half)
        _sort_range(bright, half, m)
        out[i] = bright[half // 2] <= rel * bright[half + (m - half) // 2]
    return out


@cached_njit
def _sort_range(a: np.ndarray, lo: int, hi: int) -> None:
    """Sort ``a[lo:hi]`` in place (insertion sort: a few tens of values)."""
    for k in range(lo + 1, hi):
        x = a[k]
        j = k - 1
        while j >= lo and a[j] > x:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = x

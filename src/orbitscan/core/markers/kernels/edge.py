"""Compiled (numba) loops of the default marker detector (:mod:`orbitscan.core.markers`).

- ``marker_mask``: the colour mask of every step-th pixel of a box, read in place (OpenCV's
  8-bit ``COLOR_RGB2HSV_FULL`` + ``cv2.inRange``, equal to them on every colour).
- ``edge_points``: sub-pixel edge points along rays from each candidate centre.
- ``robust_fit``: Kasa circle fits with outlier rejection, then Gauss-Newton, per candidate.
- ``edge_circularity`` and ``roundness``: p10/p90 radius ratios, the perspective-stretch fit
  and the 4th radius harmonic (the square test).
- ``moment_refine``: the centre from the first moment of the shading-unmixed ball coverage.

The per-candidate work is small (tens of candidates, a few thousand samples each), so as numpy
code it was mostly per-call overhead; each kernel does it in one pass per candidate, in float32
where the samples are. The kernels index without bounds checks: their callers pass
C-contiguous, writeable arrays (one compiled signature per dtype) and the kernels check or clamp
every computed index and skip candidates whose centre or radius is not finite. Compiled once per
machine and kept in numba's on-disk cache (``_jit``: without a writable cache directory they
are compiled in each process, with one logged warning); a first run compiles for ~20-30 s.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit  # type: ignore[import-untyped]
from numba.core.caching import FunctionCache  # type: ignore[import-untyped]

log = logging.getLogger(__name__)

_F32 = np.float32
_MIN_MIX = 0.05  # moment_refine: ring pixels below 5 % of their B/G mix are not unmixed
_cache_warned = False


def _warn_no_cache(reason: object) -> None:
    global _cache_warned
    if not _cache_warned:
        _cache_warned = True
        log.warning(
            "numba cannot cache the marker kernels (%s): they are compiled in this process "
            "on first use (tens of seconds); set NUMBA_CACHE_DIR to a writable directory",
            reason,
        )


class _TolerantCache(FunctionCache):  # type: ignore[misc]
    """numba's on-disk cache, with a failed read or write a warning instead of an error."""

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            return super().load_overload(sig, target_context)
        except OSError as e:
            _warn_no_cache(e)
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            super().save_overload(sig, data)
        except OSError as e:
            _warn_no_cache(e)


def _jit(fn: Callable[..., Any]) -> Any:
    """``njit(cache=True, nogil=True)``, without the cache where numba cannot keep one.

    numba raises at decoration when no cache directory is writable (a read-only install and
    no writable home: RuntimeError "no locator available"), and a cache directory that fails
    later raises OSError at the first call's save; both fall back to compiling in-process,
    with one logged warning.
    """
    try:
        disp: Any = njit(cache=True, nogil=True)(fn)
    except RuntimeError as e:
        _warn_no_cache(e)
        return njit(nogil=True)(fn)
    if isinstance(getattr(disp, "_cache", None), FunctionCache):
        disp._cache = _TolerantCache(fn)  # what Dispatcher.enable_caching does, tolerant
    return disp


@_jit
def _masked_sorted(a: np.ndarray, mask: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """The masked entries of a 1-D array, sorted (gathered through ``buf``, as long as ``a``)."""
    cnt = 0
    for j in range(a.shape[0]):
        if mask[j]:
            buf[cnt] = a[j]
            cnt += 1
    return np.sort(buf[:cnt])


@_jit
def _masked_median_row(a: np.ndarray, mask: np.ndarray, buf: np.ndarray) -> float:
    """Median of the masked entries of a 1-D array (0 when none): mean of the two middle ones."""
    srt = _masked_sorted(a, mask, buf)
    cnt = srt.shape[0]
    if cnt == 0:
        return 0.0
    lo = (cnt - 1) // 2
    hi = min(cnt // 2, a.shape[0] - 1)
    return 0.5 * (srt[lo] + srt[hi])


@_jit
def edge_points(
    arr: np.ndarray,
    ch: np.ndarray,
    scale: float,
    cu: np.ndarray,
    cv: np.ndarray,
    s_lo: np.ndarray,
    s_hi: np.ndarray,
    frac: np.ndarray,
    ct: np.ndarray,
    st: np.ndarray,
    wdir: np.ndarray,
    adaptive: bool,
    min_edge_contrast: float,
    chroma_weight_sq: float,
    centroid_half_px: float,
    centroid_floor: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sub-pixel edge points along rays of every candidate; see markers._edge_points.

    arr (H, W, C) uint8/uint16 image, ch the R, G, B channel indices, scale to 8 bit; cu, cv,
    s_lo, s_hi (n,) float64; frac (K,) sample fractions of the band; ct, st (R,) ray directions;
    wdir (3,) float32 marker chroma direction. Returns ex, ey (n, R) float64, valid, inside
    (n, R) bool and contrast (n, R) float64.
    """
    h_img, w_img = arr.shape[0], arr.shape[1]
    n = cu.shape[0]
    n_rays = ct.shape[0]
    k_n = frac.shape[0]
    c0, c1, c2 = ch[0], ch[1], ch[2]
    sc = _F32(scale)
    do_scale = scale != 1.0
    xmax = _F32(w_img - 1.001)
    ymax = _F32(h_img - 1.001)
    w0, w1, w2 = wdir[0], wdir[1], wdir[2]
    wc = _F32(chroma_weight_sq)
    ct32 = ct.astype(np.float32)
    st32 = st.astype(np.float32)
    ex = np.empty((n, n_rays))
    ey = np.empty((n, n_rays))
    valid = np.zeros((n, n_rays), np.bool_)
    inside = np.zeros((n, n_rays), np.bool_)
    contrast = np.empty((n, n_rays))
    ok_ray = np.zeros((n, n_rays), np.bool_)
    # Gradient-centroid half width in samples; the window is as wide as the widest candidate's.
    ds = np.empty(n)
    gs = np.empty(n, np.int64)
    # A candidate whose centre or band is not finite (e.g. a radius from a distance transform
    # with no background pixel) has no edge: its rays stay invalid and outside.
    usable = np.zeros(n, np.bool_)
    gmax = 2
    for i in range(n):
        ds[i] = (s_hi[i] - s_lo[i]) / (k_n - 1)
        usable[i] = (
            math.isfinite(cu[i])
            and math.isfinite(cv[i])
            and math.isfinite(s_lo[i])
            and math.isfinite(ds[i])
        )
        if not usable[i]:
            continue
        gs[i] = max(2, math.ceil(centroid_half_px / max(ds[i], 1e-6)))
        gmax = max(gmax, gs[i])
    f = np.empty(k_n, np.float32)
    d = np.zeros(k_n, np.float32)
    yl = np.empty(k_n, np.float32)
    cb = np.empty(k_n, np.float32)
    cr = np.empty(k_n, np.float32)
    d_loc = np.zeros(k_n, np.float32)
    wg = np.empty(2 * gmax + 1, np.float32)
    rad32 = np.empty(k_n, np.float32)
    buf = np.empty(n_rays)
    for i in range(n):
        if not usable[i]:
            for j in range(n_rays):
                ex[i, j] = np.nan
                ey[i, j] = np.nan
                contrast[i, j] = 0.0
            continue
        for k in range(k_n):
            rad32[k] = _F32(s_lo[i] + (s_hi[i] - s_lo[i]) * frac[k])
        cu32 = _F32(cu[i])
        cv32 = _F32(cv[i])
        a = max(1, math.ceil(2.5 / max(ds[i], 1e-6)))
        g = gs[i]
        for j in range(n_rays):
            all_in = True
            for k in range(k_n):
                x = cu32 + rad32[k] * ct32[j]
                y = cv32 + rad32[k] * st32[j]
                if not (x >= 0 and x <= w_img - 1 and y >= 0 and y <= h_img - 1):
                    all_in = False
                    if not (math.isfinite(x) and math.isfinite(y)):  # overflowed in float32
                        x = _F32(0.0)
                        y = _F32(0.0)
                xc = min(max(x, _F32(0.0)), xmax)
                yc = min(max(y, _F32(0.0)), ymax)
                # Clamped as integers too: float32(w - 1.001) rounds to w - 1 from w = 32769.
                x0 = min(max(int(xc), 0), w_img - 2)
                y0 = min(max(int(yc), 0), h_img - 2)
                fx = _F32(xc - x0)
                fy = _F32(yc - y0)
                r00 = _F32(arr[y0, x0, c0])
                r01 = _F32(arr[y0, x0 + 1, c0])
                r10 = _F32(arr[y0 + 1, x0, c0])
                r11 = _F32(arr[y0 + 1, x0 + 1, c0])
                g00 = _F32(arr[y0, x0, c1])
                g01 = _F32(arr[y0, x0 + 1, c1])
                g10 = _F32(arr[y0 + 1, x0, c1])
                g11 = _F32(arr[y0 + 1, x0 + 1, c1])
                b00 = _F32(arr[y0, x0, c2])
                b01 = _F32(arr[y0, x0 + 1, c2])
                b10 = _F32(arr[y0 + 1, x0, c2])
                b11 = _F32(arr[y0 + 1, x0 + 1, c2])
                rt = r00 + (r01 - r00) * fx
                rb = r10 + (r11 - r10) * fx
                rv = rt + (rb - rt) * fy
                gt = g00 + (g01 - g00) * fx
                gb = g10 + (g11 - g10) * fx
                gv = gt + (gb - gt) * fy
                bt = b00 + (b01 - b00) * fx
                bb = b10 + (b11 - b10) * fx
                bv = bt + (bb - bt) * fy
                if do_scale:
                    rv *= sc
                    gv *= sc
                    bv *= sc
                f[k] = rv * w0 + gv * w1 + bv * w2
                if adaptive:
                    yy = _F32(0.299) * rv + _F32(0.587) * gv + _F32(0.114) * bv
                    yl[k] = yy
                    cb[k] = bv - yy
                    cr[k] = rv - yy
            inside[i, j] = all_in
            dmin = _F32(0.0)
            for k in range(1, k_n - 1):
                d[k] = f[k + 1] - f[k - 1]
                dmin = min(dmin, d[k])
            k_last = -1
            thr = _F32(0.5) * dmin
            for k in range(k_n):
                if d[k] <= thr:
                    k_last = k
            # Steepest sample among the few just inside k_last.
            k_star = -1
            best = _F32(np.inf)
            for t in range(-3, 1):
                kk = min(max(k_last + t, 1), k_n - 2)
                if d[kk] < best or k_star < 0:
                    best = d[kk]
                    k_star = kk
            k_in = min(max(k_star - a, 0), k_n - 1)
            k_out = min(max(k_star + a, 0), k_n - 1)
            f_in = _F32(0.5) * (f[k_in] + f[max(k_in - 1, 0)])
            f_out = _F32(0.5) * (f[k_out] + f[min(k_out + 1, k_n - 1)])
            con = f_in - f_out
            if adaptive:
                three = _F32(3.0)
                dy = (yl[0] + yl[1] + yl[2]) / three - (
                    yl[k_n - 3] + yl[k_n - 2] + yl[k_n - 1]
                ) / three
                dcb = (cb[0] + cb[1] + cb[2]) / three - (
                    cb[k_n - 3] + cb[k_n - 2] + cb[k_n - 1]
                ) / three
                dcr = (cr[0] + cr[1] + cr[2]) / three - (
                    cr[k_n - 3] + cr[k_n - 2] + cr[k_n - 1]
                ) / three
                norm = _F32(np.sqrt(dy * dy + wc * (dcb * dcb + dcr * dcr))) + _F32(1e-6)
                for k in range(k_n):
                    yl[k] = (yl[k] * dy + wc * (cb[k] * dcb + cr[k] * dcr)) / norm
                for k in range(1, k_n - 1):
                    d_loc[k] = yl[k + 1] - yl[k - 1]
                dl = d_loc
            else:
                dl = d
            # Gradient centroid over +-g samples around the step, above a floor.
            wmax = _F32(0.0)
            for t in range(-gmax, gmax + 1):
                kg = min(max(k_star + t, 0), k_n - 1)
                v = max(-dl[kg], _F32(0.0)) if abs(t) <= g else _F32(0.0)
                wg[t + gmax] = v
                wmax = max(wmax, v)
            floor = _F32(centroid_floor) * wmax
            wsum = _F32(0.0)
            wk = 0.0
            for t in range(-gmax, gmax + 1):
                kg = min(max(k_star + t, 0), k_n - 1)
                v = max(wg[t + gmax] - floor, _F32(0.0))
                wsum += v
                wk += float(v) * kg
            r_idx = wk / max(wsum, _F32(1e-9))
            r_edge = s_lo[i] + r_idx * ds[i]
            ex[i, j] = cu[i] + r_edge * ct[j]
            ey[i, j] = cv[i] + r_edge * st[j]
            if adaptive:
                three = _F32(3.0)
                f_end = (f[k_n - 3] + f[k_n - 2] + f[k_n - 1]) / three
                # Marker colour rising again at the outer end: a touching neighbour's gap.
                if f_end > f_out + _F32(0.5) * (f_in - f_out):
                    con = _F32(0.0)
            contrast[i, j] = float(con)
            ok_ray[i, j] = wsum > 0 and k_last >= 1 and k_star > 0 and k_star < k_n - 1
        med = _masked_median_row(contrast[i], inside[i], buf)
        thr_c = max(min_edge_contrast, 0.4 * med)
        for j in range(n_rays):
            valid[i, j] = ok_ray[i, j] and inside[i, j] and contrast[i, j] >= thr_c
    return ex, ey, valid, inside, contrast


@_jit
def _solve3(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """3x3 solve by Cramer's rule, the same expressions as markers._solve3."""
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


@_jit
def robust_fit(
    x: np.ndarray, y: np.ndarray, valid: np.ndarray, iterations: int, gn_steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kasa fits with outlier rejection then Gauss-Newton, per row; see markers._robust_fit_batch."""
    n, m = x.shape
    out_x = np.empty(n)
    out_y = np.empty(n)
    out_r = np.empty(n)
    out_rms = np.empty(n)
    inl_all = np.zeros((n, m), np.bool_)
    xs = np.empty(m)
    ys = np.empty(m)
    res = np.empty(m)
    buf = np.empty(m)
    a = np.empty((3, 3))
    b = np.empty(3)
    for i in range(n):
        cnt = 0
        sx0 = 0.0
        sy0 = 0.0
        for j in range(m):
            if valid[i, j]:
                sx0 += x[i, j]
                sy0 += y[i, j]
                cnt += 1
        ox = sx0 / max(cnt, 1)
        oy = sy0 / max(cnt, 1)
        inl = inl_all[i]
        for j in range(m):
            inl[j] = valid[i, j]
            xs[j] = x[i, j] - ox if valid[i, j] else 0.0
            ys[j] = y[i, j] - oy if valid[i, j] else 0.0
        cx = 0.0
        cy = 0.0
        r = 0.0
        for it in range(iterations):
            sw = sx = sy = sxx = syy = sxy = sxz = syz = sz = 0.0
            for j in range(m):
                if inl[j]:
                    xj, yj = xs[j], ys[j]
                    z = xj * xj + yj * yj
                    sw += 1.0
                    sx += xj
                    sy += yj
                    sxx += xj * xj
                    syy += yj * yj
                    sxy += xj * yj
                    sxz += xj * z
                    syz += yj * z
                    sz += z
            a[0, 0], a[0, 1], a[0, 2] = sxx, sxy, sx
            a[1, 0], a[1, 1], a[1, 2] = sxy, syy, sy
            a[2, 0], a[2, 1], a[2, 2] = sx, sy, sw
            b[0], b[1], b[2] = sxz, syz, sz
            amax = 0.0
            for p in range(3):
                for q in range(3):
                    amax = max(amax, abs(a[p, q]))
            reg = 1e-9 * (1.0 + amax)
            for p in range(3):
                a[p, p] += reg
            p0, p1, p2 = _solve3(a, b)
            cx = p0 / 2.0
            cy = p1 / 2.0
            r = math.sqrt(max(p2 + cx * cx + cy * cy, 0.0))
            for j in range(m):
                res[j] = abs(math.hypot(xs[j] - cx, ys[j] - cy) - r)
            if it == 0:
                # The first fit is pulled by outliers: keep its best 75 % before the MAD rule.
                nv = 0
                for j in range(m):
                    if valid[i, j]:
                        buf[nv] = res[j]
                        nv += 1
                k = min(max(int(0.75 * cnt) - 1, 0), m - 1)
                if k < nv:
                    thresh = np.sort(buf[:nv])[k]
                else:
                    thresh = np.inf
            else:
                mad = _masked_median_row(res, inl, buf)
                thresh = max(0.5, 3.0 * 1.4826 * mad)
            for j in range(m):
                inl[j] = valid[i, j] and res[j] <= thresh
        # Gauss-Newton on the geometric distance (the algebraic fit is slightly biased on arcs).
        for _ in range(gn_steps):
            s00 = s01 = s02 = s11 = s12 = s22 = 0.0
            r0 = r1 = r2 = 0.0
            n_in = 0
            for j in range(m):
                if inl[j]:
                    dx = xs[j] - cx
                    dy = ys[j] - cy
                    dd = max(math.hypot(dx, dy), 1e-9)
                    rj = dd - r
                    jx = -dx / dd
                    jy = -dy / dd
                    s00 += jx * jx
                    s01 += jx * jy
                    s02 += jx
                    s11 += jy * jy
                    s12 += jy
                    s22 += 1.0
                    r0 += jx * rj
                    r1 += jy * rj
                    r2 += rj
                    n_in += 1
            if n_in >= 3:
                a[0, 0], a[0, 1], a[0, 2] = s00 + 1e-9, s01, -s02
                a[1, 0], a[1, 1], a[1, 2] = s01, s11 + 1e-9, -s12
                a[2, 0], a[2, 1], a[2, 2] = -s02, -s12, s22 + 1e-9
                b[0], b[1], b[2] = -r0, -r1, r2
                d0, d1, d2 = _solve3(a, b)
                cx += d0
                cy += d1
                r += d2
        ss = 0.0
        n_in = 0
        for j in range(m):
            if inl[j]:
                rj = math.hypot(xs[j] - cx, ys[j] - cy) - r
                ss += rj * rj
                n_in += 1
        out_rms[i] = math.sqrt(ss / max(n_in, 1))
        out_x[i] = cx + ox
        out_y[i] = cy + oy
        out_r[i] = r
    return out_x, out_y, out_r, inl_all, out_rms


@_jit
def moment_refine(
    arr: np.ndarray,
    ch: np.ndarray,
    scale: float,
    cu: np.ndarray,
    cv: np.ndarray,
    r: np.ndarray,
    inner: float,
    outer: float,
    b_band: float,
    g_band: float,
    n_sectors: int,
    rim_extrapolation: float,
    rim_shade_min: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First moment of each ball's unmixed coverage; see markers._moment_refine.

    Returns centre u, v, radius (n,) and ok (n,): False when the window leaves the image, a
    sector lacks ball or ground pixels or has marker-coloured ground, or the mass is not
    positive.
    """
    h_img, w_img = arr.shape[0], arr.shape[1]
    n = cu.shape[0]
    ch_r, ch_g, ch_b = ch[0], ch[1], ch[2]
    sc = _F32(scale)
    do_scale = scale != 1.0
    rmax = 0.0
    for i in range(n):
        if math.isfinite(r[i]):
            rmax = max(rmax, r[i])
    big = math.ceil(rmax + outer + g_band + 1.0)
    side = 2 * big + 1
    mu = np.full(n, np.nan)
    mv = np.full(n, np.nan)
    mr = np.full(n, np.nan)
    ok = np.zeros(n, np.bool_)
    cnt_b = np.empty(n_sectors)
    cnt_g = np.empty(n_sectors)
    lum_in = np.empty((n_sectors, 2))  # brightness sums of the inner / outer half of the B band
    cnt_in = np.empty((n_sectors, 2))
    shade = np.empty(n_sectors)
    sum_b = np.empty((n_sectors, 3))
    sum_g = np.empty((n_sectors, 3))
    # Ring pixels of one ball: position, sector, class (0 ball side, 1 edge ring, 2 ground), rgb.
    # At most the pixels of the widest ring (lattice points of an annulus lie within its area
    # grown by half a pixel diagonal), not the whole window: that is O(r^2) memory.
    ring_hi = rmax + outer + g_band + 1.0
    ring_lo = max(rmax - inner - b_band - 1.0, 0.0)
    cap = min(side * side, math.ceil(math.pi * (ring_hi * ring_hi - ring_lo * ring_lo)) + 1)
    rpx = np.empty(cap)
    rpy = np.empty(cap)
    rsec = np.empty(cap, np.intp)
    rcls = np.empty(cap, np.intp)
    rrgb = np.empty((cap, 3), np.float32)
    two_pi = 2.0 * math.pi
    for i in range(n):
        if not (math.isfinite(cu[i]) and math.isfinite(cv[i]) and math.isfinite(r[i])):
            continue  # ok stays False
        bx = np.rint(cu[i])
        by = np.rint(cv[i])
        ri = r[i]
        core_r2 = (ri - inner) ** 2
        ring_lo2 = (ri - inner - b_band) ** 2
        ring_hi2 = (ri + outer + g_band) ** 2
        c0 = 0.0
        cxs = 0.0
        cys = 0.0
        n_ring = 0
        inside_img = True
        for iy in range(side):
            offy = float(iy - big)
            ddy = (by - cv[i]) + offy
            for ix in range(side):
                offx = float(ix - big)
                ddx = (bx - cu[i]) + offx
                rho2 = ddy * ddy + ddx * ddx
                if rho2 <= core_r2:
                    c0 += 1.0
                    cxs += offx
                    cys += offy
                if rho2 > ring_lo2 and rho2 <= ring_hi2:
                    px = bx + offx
                    py = by + offy
                    if px < 0 or px > w_img - 1 or py < 0 or py > h_img - 1 or n_ring >= cap:
                        inside_img = False
                        continue
                    rho = math.sqrt(rho2)
                    sec = int((math.atan2(py - cv[i], px - cu[i]) + math.pi) * (n_sectors / two_pi))
                    rsec[n_ring] = min(max(sec, 0), n_sectors - 1)
                    if rho < ri - inner - 1.0:
                        rcls[n_ring] = 3  # ball side, inner half
                    elif rho < ri - inner:
                        rcls[n_ring] = 0
                    elif rho > ri + outer:
                        rcls[n_ring] = 2
                    else:
                        rcls[n_ring] = 1
                    rpx[n_ring] = px
                    rpy[n_ring] = py
                    yi = int(py)
                    xi = int(px)
                    rv = _F32(arr[yi, xi, ch_r])
                    gv = _F32(arr[yi, xi, ch_g])
                    bv = _F32(arr[yi, xi, ch_b])
                    if do_scale:
                        rv *= sc
                        gv *= sc
                        bv *= sc
                    rrgb[n_ring, 0] = rv
                    rrgb[n_ring, 1] = gv
                    rrgb[n_ring, 2] = bv
                    n_ring += 1
        if not inside_img:
            continue
        cx = cxs + c0 * bx
        cy = cys + c0 * by
        cnt_b[:] = 0.0
        cnt_g[:] = 0.0
        sum_b[:] = 0.0
        sum_g[:] = 0.0
        lum_in[:] = 0.0
        cnt_in[:] = 0.0
        for q in range(n_ring):
            sct = rsec[q]
            if rcls[q] == 0 or rcls[q] == 3:
                cnt_b[sct] += 1.0
                half = 0 if rcls[q] == 3 else 1
                cnt_in[sct, half] += 1.0
                for c in range(3):
                    sum_b[sct, c] += float(rrgb[q, c])
                    lum_in[sct, half] += float(rrgb[q, c])
            elif rcls[q] == 2:
                cnt_g[sct] += 1.0
                for c in range(3):
                    sum_g[sct, c] += float(rrgb[q, c])
        good = True
        for sct in range(n_sectors):
            if cnt_b[sct] <= 0 or cnt_g[sct] <= 0:
                good = False
            nb2 = 0.0
            ng2 = 0.0
            for c in range(3):
                sum_b[sct, c] /= max(cnt_b[sct], 1.0)
                sum_g[sct, c] /= max(cnt_g[sct], 1.0)
                nb2 += sum_b[sct, c] ** 2
                ng2 += sum_g[sct, c] ** 2
            # A marker-coloured ground sector (a touching ball) would add its mass: leave those.
            nb = max(math.sqrt(nb2), 1e-6)
            ng = max(math.sqrt(ng2), 1e-6)
            cos_bg = 0.0
            for c in range(3):
                cos_bg += (sum_b[sct, c] / nb) * (sum_g[sct, c] / ng)
            if not cos_bg < 0.97:
                good = False
            # Shading of the ball's rim relative to the B band: its radial brightness trend
            # carried on towards the edge (a sphere darkens towards its rim, most on the side
            # away from the light), never brighter than the band.
            shade[sct] = 1.0
            if cnt_in[sct, 0] > 0 and cnt_in[sct, 1] > 0:
                l_in = lum_in[sct, 0] / cnt_in[sct, 0]
                l_out = lum_in[sct, 1] / cnt_in[sct, 1]
                l_all = (lum_in[sct, 0] + lum_in[sct, 1]) / cnt_b[sct]
                if l_in > 0 and l_out > 0:
                    ext = l_out + rim_extrapolation * (l_out - l_in)
                    shade[sct] = min(max(ext / max(l_all, 1e-6), rim_shade_min), 1.0)
        if not good:
            continue
        # Edge ring: p = a * s * B + c * G (least squares in RGB, s the rim shade) and
        # alpha = a / (a + c): a pixel dimmed as a whole (penumbra, shaded ground) keeps it.
        a0 = 0.0
        ax = 0.0
        ay = 0.0
        for q in range(n_ring):
            if rcls[q] != 1:
                continue
            sct = rsec[q]
            bb = 0.0
            gg = 0.0
            bg = 0.0
            pb = 0.0
            pg = 0.0
            for c in range(3):
                bc = sum_b[sct, c]
                gc = sum_g[sct, c]
                pc = float(rrgb[q, c])
                bb += bc * bc
                gg += gc * gc
                bg += bc * gc
                pb += pc * bc
                pg += pc * gc
            det = max(bb * gg - bg * bg, 1e-6)
            ca = (gg * pb - bg * pg) / det / shade[sct]
            cg = (bb * pg - bg * pb) / det
            if ca + cg >= _MIN_MIX:
                alpha = min(max(ca / (ca + cg), -0.5), 1.5)
            else:
                # (Nearly) black: no ball/ground ratio to read; the edge fit's own coverage of
                # the pixel, so that it moves the moment neither way.
                rho_q = math.hypot(rpx[q] - cu[i], rpy[q] - cv[i])
                alpha = min(max(ri - rho_q + 0.5, 0.0), 1.0)
            a0 += alpha
            ax += alpha * rpx[q]
            ay += alpha * rpy[q]
        m0 = c0 + a0
        u = (cx + ax) / max(m0, 1e-9)
        v = (cy + ay) / max(m0, 1e-9)
        mu[i] = u
        mv[i] = v
        mr[i] = math.sqrt(max(m0, 0.0) / math.pi)
        ok[i] = m0 > 0
    return mu, mv, mr, ok


@_jit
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
) -> np.ndarray:
    """255 where 8-bit pixel (y0 + i * step, x0 + j * step) passes the marker's HSV test, else 0.

    The test is OpenCV's ``COLOR_RGB2HSV_FULL`` for 8-bit input (the same integer arithmetic
    and tables; R and B swapped with ``swap``, i.e. ``COLOR_BGR2HSV_FULL``) followed by
    ``cv2.inRange``, so the mask equals that of the subsampled crop: ``min_diff[v]`` (256,) is
    the smallest max - min channel difference whose saturation passes at value v (256: v
    fails), ``hue_ok`` (256,) the accepted hues. The frame is read in place: only the sampled
    pixels are touched.
    """
    rows = (y1 - y0 + step - 1) // step
    cols = (x1 - x0 + step - 1) // step
    out = np.zeros((rows, cols), np.uint8)
    c0, c1, c2 = ch[0], ch[1], ch[2]
    if swap:
        c0, c2 = c2, c0
    for i in range(rows):
        row = arr[y0 + i * step]
        o = out[i]
        for j in range(cols):
            x = x0 + j * step
            r = row[x, c0]
            g = row[x, c1]
            b = row[x, c2]
            v = max(b, g, r)
            diff = np.int64(v - min(b, g, r))
            if diff >= min_diff[v]:  # value and saturation pass: the hue decides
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
                if hue_ok[min(h, 255)]:
                    o[j] = 255
    return out


@_jit
def _p10_p90_ratio(d: np.ndarray, valid: np.ndarray, buf: np.ndarray) -> float:
    """10th / 90th percentile of the valid entries of d (0 for fewer than 3 or a zero p90)."""
    m = d.shape[0]
    srt = _masked_sorted(d, valid, buf)
    cnt = srt.shape[0]
    if cnt < 3:
        return 0.0
    q10 = srt[min(max(int(0.1 * (cnt - 1)), 0), m - 1)]
    q90 = srt[min(max(int(0.9 * (cnt - 1)), 0), m - 1)]
    if not (np.isfinite(q90) and q90 > 0):
        return 0.0
    return q10 / q90


@_jit
def edge_circularity(
    ex: np.ndarray, ey: np.ndarray, valid: np.ndarray, fu: np.ndarray, fv: np.ndarray
) -> np.ndarray:
    """Per row, p10 / p90 of the valid edge radii about (fu, fv); see markers._edge_circularity."""
    n, m = ex.shape
    out = np.empty(n)
    d = np.empty(m)
    buf = np.empty(m)
    for i in range(n):
        for j in range(m):
            d[j] = math.hypot(ex[i, j] - fu[i], ey[i, j] - fv[i])
        out[i] = _p10_p90_ratio(d, valid[i], buf)
    return out


@_jit
def _solve_small(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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


@_jit
def roundness(
    ex: np.ndarray,
    ey: np.ndarray,
    valid: np.ndarray,
    fu: np.ndarray,
    fv: np.ndarray,
    fr: np.ndarray,
    width: int,
    height: int,
    f_min_diag: float,
    elong_slack: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edge roundness after removing perspective's second harmonic; see markers._roundness.

    Per row: the edge radius about (fu, fv) is fitted robustly by ``r0 + a cos 2(t - psi)``
    (``psi`` the direction from the image centre, ``0 <= a <= r0 * e_max``). Returns the rms of
    the inlier residuals, the inlier count, max(p10/p90 of the raw radii, p10/p90 of
    ``fr + residual``), the fitted ``a / r0`` and the amplitude (px) of the 4th harmonic of the
    radius in a least-squares fit of harmonics 0, 2, 3, 4 to the valid rays (0 with < 10; NaN,
    which fails the square test, when their directions do not determine it).
    """
    n, m = ex.shape
    a4 = np.zeros(n)
    tt = np.empty(m)
    nrm = np.empty((7, 7))
    rhs = np.empty(7)
    basis = np.empty(7)
    rms = np.empty(n)
    n_inl = np.zeros(n, np.int64)
    circ = np.empty(n)
    elong = np.empty(n)
    rad = np.empty(m)
    c2 = np.empty(m)
    res = np.empty(m)
    ares = np.empty(m)
    w = np.empty(m)
    buf = np.empty(m)
    xy = np.empty(m)
    cx0 = 0.5 * (width - 1)
    cy0 = 0.5 * (height - 1)
    f_min = f_min_diag * math.hypot(width, height)
    for i in range(n):
        psi = math.atan2(fv[i] - cy0, fu[i] - cx0)
        theta = math.atan(math.hypot(fu[i] - cx0, fv[i] - cy0) / f_min)
        e_max = (1.0 - math.cos(theta)) / (1.0 + math.cos(theta)) + elong_slack
        for j in range(m):
            dx = ex[i, j] - fu[i]
            dy = ey[i, j] - fv[i]
            rad[j] = math.hypot(dx, dy)
            tt[j] = math.atan2(dy, dx)
            c2[j] = math.cos(2.0 * (tt[j] - psi))
            w[j] = 1.0 if valid[i, j] else 0.0
            res[j] = rad[j] - fr[i]
        r0 = fr[i]
        a = 0.0
        for _ in range(2):
            s0 = s1 = s2 = b0 = b1 = 0.0
            for j in range(m):
                s0 += w[j]
                s1 += w[j] * c2[j]
                s2 += w[j] * c2[j] * c2[j]
                b0 += w[j] * rad[j]
                b1 += w[j] * rad[j] * c2[j]
            det = s0 * s2 - s1 * s1
            ok = s0 >= 6 and det > 1e-9
            if not ok:
                det = 1.0
            r0 = (s2 * b0 - s1 * b1) / det if ok else fr[i]
            a = (s0 * b1 - s1 * b0) / det if ok else 0.0
            a = min(max(a, 0.0), e_max * max(r0, 0.0))
            r0 = (b0 - a * s1) / max(s0, 1.0) if ok else fr[i]
            for j in range(m):
                res[j] = rad[j] - r0 - a * c2[j]
                ares[j] = abs(res[j])
            mad = _masked_median_row(ares, valid[i], buf)
            thr = max(0.5, 3.0 * 1.4826 * mad)
            for j in range(m):
                w[j] = 1.0 if (valid[i, j] and ares[j] <= thr) else 0.0
        ss = 0.0
        k = 0
        for j in range(m):
            if w[j] > 0:
                ss += res[j] * res[j]
                k += 1
        rms[i] = math.sqrt(ss / max(k, 1))
        n_inl[i] = k
        elong[i] = a / max(r0, 1e-9)
        circ_raw = _p10_p90_ratio(rad, valid[i], buf)
        for j in range(m):
            xy[j] = abs(fr[i] + res[j])  # the edge radius about the fit with the stretch removed
        circ[i] = max(circ_raw, _p10_p90_ratio(xy, valid[i], buf))
        # Square-ness: the 4th harmonic of the radius (a square's corners), with the 2nd and
        # 3rd (perspective stretch, a shifted centre) fitted alongside.
        nrm[:] = 0.0
        rhs[:] = 0.0
        nv = 0
        for j in range(m):
            if not valid[i, j]:
                continue
            nv += 1
            t = tt[j]
            basis[0] = 1.0
            basis[1] = math.cos(2.0 * t)
            basis[2] = math.sin(2.0 * t)
            basis[3] = math.cos(3.0 * t)
            basis[4] = math.sin(3.0 * t)
            basis[5] = math.cos(4.0 * t)
            basis[6] = math.sin(4.0 * t)
            for p in range(7):
                rhs[p] += basis[p] * rad[j]
                for q in range(7):
                    nrm[p, q] += basis[p] * basis[q]
        if nv >= 10:
            coef = _solve_small(nrm, rhs)
            a4[i] = math.hypot(coef[5], coef[6])
    return rms, n_inl, circ, elong, a4

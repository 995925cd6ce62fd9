"""Compiled edge search of the default marker detector: sub-pixel edge points along rays from
each candidate centre, and the p10/p90 roundness of the edge radii."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.markers.kernels.common import masked_median_row, p10_p90_ratio
from orbitscan.core.markers.kernels.jit import cached_njit

_F32 = np.float32


# Each ray's samples go through short loops (corners in _ray_corners, at no cost; colours,
# profiles): ~0.65x the time of one loop doing it all per sample, which spilled its registers.
# long: one loop over the rays: its later steps as helpers, even numba-inlined, cost 4-10 %
@cached_njit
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
    relative_dark: float = -1.0,
    relative_ref: float = 384.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sub-pixel edge points along rays of every candidate; see rays.ray_edge_points.

    arr (H, W, C) uint8/uint16 image, ch the R, G, B channel indices, scale to 8 bit; cu, cv,
    s_lo, s_hi (n,) float64; frac (K,) sample fractions of the band; ct, st (R,) ray directions;
    wdir (3,) float32 marker chroma direction. With ``relative_dark`` >= 0 the chroma profile
    is per unit brightness, ``relative_ref`` (px . wdir) / (R + G + B + relative_dark). Returns
    ex, ey (n, R) float64, valid, inside (n, R) bool and contrast (n, R) float64.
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
    relative = relative_dark >= 0.0
    rel_dark = _F32(relative_dark)
    rel_ref = _F32(relative_ref)
    ct32 = ct.astype(np.float32)
    st32 = st.astype(np.float32)
    ex = np.empty((n, n_rays))
    ey = np.empty((n, n_rays))
    valid = np.zeros((n, n_rays), np.bool_)
    inside = np.zeros((n, n_rays), np.bool_)
    contrast = np.empty((n, n_rays))
    ok_ray = np.zeros((n, n_rays), np.bool_)
    ds, gs, usable, gmax = _sample_steps(cu, cv, s_lo, s_hi, k_n, centroid_half_px)
    f = np.empty(k_n, np.float32)
    d = np.zeros(k_n, np.float32)
    yl = np.empty(k_n, np.float32)
    cb = np.empty(k_n, np.float32)
    cr = np.empty(k_n, np.float32)
    d_loc = np.zeros(k_n, np.float32)
    wg = np.empty(2 * gmax + 1, np.float32)
    rad32 = np.empty(k_n, np.float32)
    buf = np.empty(n_rays)
    pfx = np.empty(k_n, np.float32)  # a ray's sample positions, then their pixel fractions
    pfy = np.empty(k_n, np.float32)
    px0 = np.empty(k_n, np.int64)  # the top-left pixel of each sample's 2x2 corners
    py0 = np.empty(k_n, np.int64)
    pr = np.empty(k_n, np.float32)  # a ray's bilinear R, G, B
    pg = np.empty(k_n, np.float32)
    pb = np.empty(k_n, np.float32)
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
            all_in = _ray_corners(
                cu32, cv32, rad32, ct32[j], st32[j], w_img, h_img, xmax, ymax, pfx, pfy, px0, py0
            )
            for k in range(k_n):
                x0 = px0[k]
                y0 = py0[k]
                fx = pfx[k]
                fy = pfy[k]
                p0 = arr[y0]
                p1 = arr[y0 + 1]
                r00 = _F32(p0[x0, c0])
                r01 = _F32(p0[x0 + 1, c0])
                r10 = _F32(p1[x0, c0])
                r11 = _F32(p1[x0 + 1, c0])
                g00 = _F32(p0[x0, c1])
                g01 = _F32(p0[x0 + 1, c1])
                g10 = _F32(p1[x0, c1])
                g11 = _F32(p1[x0 + 1, c1])
                b00 = _F32(p0[x0, c2])
                b01 = _F32(p0[x0 + 1, c2])
                b10 = _F32(p1[x0, c2])
                b11 = _F32(p1[x0 + 1, c2])
                rt = r00 + (r01 - r00) * fx
                rb = r10 + (r11 - r10) * fx
                pr[k] = rt + (rb - rt) * fy
                gt = g00 + (g01 - g00) * fx
                gb = g10 + (g11 - g10) * fx
                pg[k] = gt + (gb - gt) * fy
                bt = b00 + (b01 - b00) * fx
                bb = b10 + (b11 - b10) * fx
                pb[k] = bt + (bb - bt) * fy
            if do_scale:
                for k in range(k_n):
                    pr[k] *= sc
                    pg[k] *= sc
                    pb[k] *= sc
            for k in range(k_n):
                f[k] = pr[k] * w0 + pg[k] * w1 + pb[k] * w2
            if relative:
                for k in range(k_n):
                    f[k] = f[k] * rel_ref / (pr[k] + pg[k] + pb[k] + rel_dark)
            if adaptive:
                for k in range(k_n):
                    yy = _F32(0.299) * pr[k] + _F32(0.587) * pg[k] + _F32(0.114) * pb[k]
                    yl[k] = yy
                    cb[k] = pb[k] - yy
                    cr[k] = pr[k] - yy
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
        med = masked_median_row(contrast[i], inside[i], buf)
        thr_c = max(min_edge_contrast, 0.4 * med)
        for j in range(n_rays):
            valid[i, j] = ok_ray[i, j] and inside[i, j] and contrast[i, j] >= thr_c
    return ex, ey, valid, inside, contrast


@cached_njit(inline=True)
def _ray_corners(
    cu32: np.float32,
    cv32: np.float32,
    rad32: np.ndarray,
    cj: np.float32,
    sj: np.float32,
    w_img: int,
    h_img: int,
    xmax: np.float32,
    ymax: np.float32,
    pfx: np.ndarray,
    pfy: np.ndarray,
    px0: np.ndarray,
    py0: np.ndarray,
) -> bool:
    """One ray's samples (radii ``rad32`` along direction (cj, sj) from (cu32, cv32)): the
    top-left pixel of each one's 2x2 corners (``px0, py0``) and its fractions in them (``pfx,
    pfy``), clamped to the frame; whether all samples lie in it."""
    k_n = rad32.shape[0]
    all_in = True
    for k in range(k_n):
        pfx[k] = cu32 + rad32[k] * cj
        pfy[k] = cv32 + rad32[k] * sj
    # The samples run monotonically from the first to the last: with both well inside the
    # frame, so are all, and the clamps below would change none of them.
    lo_x, hi_x = min(pfx[0], pfx[k_n - 1]), max(pfx[0], pfx[k_n - 1])
    lo_y, hi_y = min(pfy[0], pfy[k_n - 1]), max(pfy[0], pfy[k_n - 1])
    if (
        lo_x >= 0
        and hi_x <= xmax
        and lo_y >= 0
        and hi_y <= ymax
        and int(hi_x) <= w_img - 2
        and int(hi_y) <= h_img - 2
    ):
        for k in range(k_n):
            x0 = int(pfx[k])
            y0 = int(pfy[k])
            pfx[k] = _F32(pfx[k] - x0)
            pfy[k] = _F32(pfy[k] - y0)
            px0[k] = x0
            py0[k] = y0
        return True
    for k in range(k_n):
        x = pfx[k]
        y = pfy[k]
        if not (x >= 0 and x <= w_img - 1 and y >= 0 and y <= h_img - 1):
            all_in = False
            if not (math.isfinite(x) and math.isfinite(y)):  # overflowed in float32
                pfx[k] = _F32(0.0)
                pfy[k] = _F32(0.0)
    for k in range(k_n):
        xc = min(max(pfx[k], _F32(0.0)), xmax)
        yc = min(max(pfy[k], _F32(0.0)), ymax)
        # Clamped as integers too: float32(w - 1.001) rounds to w - 1 from w = 32769.
        x0 = min(max(int(xc), 0), w_img - 2)
        y0 = min(max(int(yc), 0), h_img - 2)
        pfx[k] = _F32(xc - x0)
        pfy[k] = _F32(yc - y0)
        px0[k] = x0
        py0[k] = y0
    return all_in


@cached_njit
def _sample_steps(
    cu: np.ndarray,
    cv: np.ndarray,
    s_lo: np.ndarray,
    s_hi: np.ndarray,
    k_n: int,
    centroid_half_px: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Per candidate: the sample step (px), the gradient-centroid half width in samples, whether
    it is usable; and the widest half width (the centroid window is that wide for all)."""
    n = cu.shape[0]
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
    return ds, gs, usable, gmax


@cached_njit
def edge_circularity(
    ex: np.ndarray, ey: np.ndarray, valid: np.ndarray, fu: np.ndarray, fv: np.ndarray
) -> np.ndarray:
    """Per row, p10 / p90 of the valid edge radii about (fu, fv); see rays.circularity_of_edges."""
    n, m = ex.shape
    out = np.empty(n)
    d = np.empty(m)
    buf = np.empty(m)
    for i in range(n):
        for j in range(m):
            d[j] = math.hypot(ex[i, j] - fu[i], ey[i, j] - fv[i])
        out[i] = p10_p90_ratio(d, valid[i], buf)
    return out

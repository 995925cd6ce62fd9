"""Compiled coverage moment of the default marker detector: each ball's centre from the first
moment of its shading-unmixed coverage."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.markers.kernels.jit import cached_njit

_F32 = np.float32


@cached_njit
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
    min_mix: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First moment of each ball's unmixed coverage; see centres._moment_refine.

    Returns centre u, v, radius (n,) and ok (n,): False when the window leaves the image, a
    sector lacks ball or ground pixels or has marker-coloured ground, or the mass is not
    positive.
    """
    n = cu.shape[0]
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
    # Per sector: ball and ground pixel counts, brightness sums and counts of the inner / outer
    # half of the B band, rim shade, mean ball and ground colours.
    sectors = (
        np.empty(n_sectors),
        np.empty(n_sectors),
        np.empty((n_sectors, 2)),
        np.empty((n_sectors, 2)),
        np.empty(n_sectors),
        np.empty((n_sectors, 3)),
        np.empty((n_sectors, 3)),
    )
    # Ring pixels of one ball: position, sector, class (0 ball side, 1 edge ring, 2 ground), rgb.
    # At most the pixels of the widest ring (lattice points of an annulus lie within its area
    # grown by half a pixel diagonal), not the whole window: that is O(r^2) memory.
    ring_hi = rmax + outer + g_band + 1.0
    ring_lo = max(rmax - inner - b_band - 1.0, 0.0)
    cap = min(side * side, math.ceil(math.pi * (ring_hi * ring_hi - ring_lo * ring_lo)) + 1)
    ring = (
        np.empty(cap),
        np.empty(cap),
        np.empty(cap, np.intp),
        np.empty(cap, np.intp),
        np.empty((cap, 3), np.float32),
    )
    bands = (inner, outer, b_band, g_band)
    for i in range(n):
        if not (math.isfinite(cu[i]) and math.isfinite(cv[i]) and math.isfinite(r[i])):
            continue  # ok stays False
        bx = np.rint(cu[i])
        by = np.rint(cv[i])
        c0, cxs, cys, n_ring, inside_img = _ring_pixels(
            arr, ch, sc, do_scale, cu[i], cv[i], r[i], bx, by, bands, n_sectors, big, ring
        )
        if not inside_img:
            continue
        cx = cxs + c0 * bx
        cy = cys + c0 * by
        if not _sector_colours(n_ring, ring, sectors, rim_extrapolation, rim_shade_min):
            continue
        a0, ax, ay = _edge_mass(n_ring, ring, sectors, cu[i], cv[i], r[i], min_mix)
        m0 = c0 + a0
        u = (cx + ax) / max(m0, 1e-9)
        v = (cy + ay) / max(m0, 1e-9)
        mu[i] = u
        mv[i] = v
        mr[i] = math.sqrt(max(m0, 0.0) / math.pi)
        ok[i] = m0 > 0
    return mu, mv, mr, ok


@cached_njit(inline=True)
def _ring_pixels(
    arr: np.ndarray,
    ch: np.ndarray,
    sc: np.float32,
    do_scale: bool,
    cui: float,
    cvi: float,
    ri: float,
    bx: float,
    by: float,
    bands: tuple[float, float, float, float],
    n_sectors: int,
    big: int,
    ring: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[float, float, float, int, bool]:
    """One ball's window (+-big px about the pixel bx, by): the core's pixel count and offset
    sums, and the ring pixels (position, sector, class, RGB) into the ring buffers. Returns the
    core count, its offset sums, the ring pixel count and whether the ring lies in the image.
    """
    inner, outer, b_band, g_band = bands
    rpx, rpy, rsec, rcls, rrgb = ring
    h_img, w_img = arr.shape[0], arr.shape[1]
    ch_r, ch_g, ch_b = ch[0], ch[1], ch[2]
    side = 2 * big + 1
    cap = rpx.shape[0]
    two_pi = 2.0 * math.pi
    core_r2 = (ri - inner) ** 2
    ring_lo2 = (ri - inner - b_band) ** 2
    ring_hi2 = (ri + outer + g_band) ** 2
    c0 = 0.0
    cxs = 0.0
    cys = 0.0
    n_ring = 0
    inside_img = True
    # Only rows and chords that can reach the core or the ring (a pixel-wide margin: float
    # rounding cannot bring a pixel left out within them); the window is the largest ball's.
    lim2 = max(ring_hi2, core_r2)
    for iy in range(side):
        offy = float(iy - big)
        ddy = (by - cvi) + offy
        if ddy * ddy > lim2:
            continue
        half = math.sqrt(lim2 - ddy * ddy) + 1.0
        ix0 = max(0, math.ceil(cui - bx - half) + big)
        ix1 = min(side - 1, math.floor(cui - bx + half) + big)
        for ix in range(ix0, ix1 + 1):
            offx = float(ix - big)
            ddx = (bx - cui) + offx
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
                sec = int((math.atan2(py - cvi, px - cui) + math.pi) * (n_sectors / two_pi))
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
    return c0, cxs, cys, n_ring, inside_img


@cached_njit(inline=True)
def _sector_colours(
    n_ring: int,
    ring: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    sectors: tuple[np.ndarray, ...],
    rim_extrapolation: float,
    rim_shade_min: float,
) -> bool:
    """Per sector the mean ball colour B (sum_b), ground colour G (sum_g) and rim shade of the
    ring pixels. False when a sector lacks ball or ground pixels or its ground is marker-coloured.
    """
    _rpx, _rpy, rsec, rcls, rrgb = ring
    cnt_b, cnt_g, lum_in, cnt_in, shade, sum_b, sum_g = sectors
    n_sectors = cnt_b.shape[0]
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
    return good


@cached_njit(inline=True)
def _edge_mass(
    n_ring: int,
    ring: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    sectors: tuple[np.ndarray, ...],
    cui: float,
    cvi: float,
    ri: float,
    min_mix: float,
) -> tuple[float, float, float]:
    """The edge ring's coverage mass and its first moments (px)."""
    rpx, rpy, rsec, rcls, rrgb = ring
    _cnt_b, _cnt_g, _lum_in, _cnt_in, shade, sum_b, sum_g = sectors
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
        if ca + cg >= min_mix:
            alpha = min(max(ca / (ca + cg), -0.5), 1.5)
        else:
            # (Nearly) black: no ball/ground ratio to read; the edge fit's own coverage of
            # the pixel, so that it moves the moment neither way.
            rho_q = math.hypot(rpx[q] - cui, rpy[q] - cvi)
            alpha = min(max(ri - rho_q + 0.5, 0.0), 1.0)
        a0 += alpha
        ax += alpha * rpx[q]
        ay += alpha * rpy[q]
    return a0, ax, ay

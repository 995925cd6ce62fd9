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
    """First moment of each ball's unmixed coverage; see refine._moment_refine.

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
            if ca + cg >= min_mix:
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

"""Compiled circle fits of the default marker detector: the robust Kasa + Gauss-Newton circle
per candidate, and the roundness of its edge with perspective's stretch removed."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.markers.kernels.common import (
    masked_median_row,
    p10_p90_ratio,
    solve3,
    solve_small,
)
from orbitscan.core.markers.kernels.jit import cached_njit


@cached_njit
def robust_fit(
    x: np.ndarray, y: np.ndarray, valid: np.ndarray, iterations: int, gn_steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kasa fits with outlier rejection then Gauss-Newton, per row; see circle.robust_fit_batch."""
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
            cx, cy, r = _kasa_circle(xs, ys, inl, a, b)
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
                mad = masked_median_row(res, inl, buf)
                thresh = max(0.5, 3.0 * 1.4826 * mad)
            for j in range(m):
                inl[j] = valid[i, j] and res[j] <= thresh
        # Gauss-Newton on the geometric distance (the algebraic fit is slightly biased on arcs).
        for _ in range(gn_steps):
            cx, cy, r = _gauss_newton_step(xs, ys, inl, cx, cy, r, a, b)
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


@cached_njit(inline=True)
def _kasa_circle(
    xs: np.ndarray, ys: np.ndarray, inl: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[float, float, float]:
    """Kasa's algebraic circle (centre, radius) through the points ``inl`` marks (3x3 normal
    equations built in ``a``, ``b``, slightly regularised)."""
    m = xs.shape[0]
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
    p0, p1, p2 = solve3(a, b)
    cx = p0 / 2.0
    cy = p1 / 2.0
    r = math.sqrt(max(p2 + cx * cx + cy * cy, 0.0))
    return cx, cy, r


@cached_njit(inline=True)
def _gauss_newton_step(
    xs: np.ndarray,
    ys: np.ndarray,
    inl: np.ndarray,
    cx: float,
    cy: float,
    r: float,
    a: np.ndarray,
    b: np.ndarray,
) -> tuple[float, float, float]:
    """One Gauss-Newton step of the circle on the geometric distance of the points ``inl``
    marks (unchanged with fewer than 3)."""
    m = xs.shape[0]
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
        d0, d1, d2 = solve3(a, b)
        cx += d0
        cy += d1
        r += d2
    return cx, cy, r


@cached_njit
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
    """Edge roundness after removing perspective's second harmonic; see rays.roundness_of_edges.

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
        r0, a = _stretch_fit(rad, c2, valid[i], fr[i], e_max, w, res, ares, buf)
        ss = 0.0
        k = 0
        for j in range(m):
            if w[j] > 0:
                ss += res[j] * res[j]
                k += 1
        rms[i] = math.sqrt(ss / max(k, 1))
        n_inl[i] = k
        elong[i] = a / max(r0, 1e-9)
        circ_raw = p10_p90_ratio(rad, valid[i], buf)
        for j in range(m):
            xy[j] = abs(fr[i] + res[j])  # the edge radius about the fit with the stretch removed
        circ[i] = max(circ_raw, p10_p90_ratio(xy, valid[i], buf))
        a4[i] = _fourth_harmonic(tt, rad, valid[i], nrm, rhs, basis)
    return rms, n_inl, circ, elong, a4


@cached_njit(inline=True)
def _stretch_fit(
    rad: np.ndarray,
    c2: np.ndarray,
    valid_i: np.ndarray,
    fr_i: float,
    e_max: float,
    w: np.ndarray,
    res: np.ndarray,
    ares: np.ndarray,
    buf: np.ndarray,
) -> tuple[float, float]:
    """``r0 + a cos 2(t - psi)`` fitted to edge radii ``rad`` (``c2`` the cosines), two 3-MAD
    passes from weights ``w``, ``0 <= a <= r0 * e_max``; leaves the residuals in ``res``, their
    magnitudes in ``ares`` and the inlier weights in ``w``. Returns r0 and a."""
    m = rad.shape[0]
    r0 = fr_i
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
        r0 = (s2 * b0 - s1 * b1) / det if ok else fr_i
        a = (s0 * b1 - s1 * b0) / det if ok else 0.0
        a = min(max(a, 0.0), e_max * max(r0, 0.0))
        r0 = (b0 - a * s1) / max(s0, 1.0) if ok else fr_i
        for j in range(m):
            res[j] = rad[j] - r0 - a * c2[j]
            ares[j] = abs(res[j])
        mad = masked_median_row(ares, valid_i, buf)
        thr = max(0.5, 3.0 * 1.4826 * mad)
        for j in range(m):
            w[j] = 1.0 if (valid_i[j] and ares[j] <= thr) else 0.0
    return r0, a


@cached_njit(inline=True)
def _fourth_harmonic(
    tt: np.ndarray,
    rad: np.ndarray,
    valid_i: np.ndarray,
    nrm: np.ndarray,
    rhs: np.ndarray,
    basis: np.ndarray,
) -> float:
    """Square-ness: the amplitude (px) of the 4th harmonic of the radius (a square's corners),
    with the 2nd and 3rd (perspective stretch, a shifted centre) fitted alongside, at ray
    angles ``tt``; 0 for fewer than 10 valid rays (``nrm``, ``rhs``, ``basis`` are buffers)."""
    m = rad.shape[0]
    nrm[:] = 0.0
    rhs[:] = 0.0
    nv = 0
    for j in range(m):
        if not valid_i[j]:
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
        coef = solve_small(nrm, rhs)
        return math.hypot(coef[5], coef[6])
    return 0.0

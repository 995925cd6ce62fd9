"""Depth of a reference view from one stereo partner: both images rectified with the SfM poses,
OpenCV's semi-global matching, and the disparities turned into depths on the reference view's
own pixel grid."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.dense.params import DenseParams
from orbitscan.io.reconstruct.dense.views import View

__all__ = ["pair_depth"]


def _relative(ref: View, src: View) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``x_src = r @ x_ref + t`` (camera frames, metres)."""
    r = src.rotation @ ref.rotation.T
    return r, src.translation - r @ ref.translation


def pair_depth(
    ref: View,
    src: View,
    grey_ref: NDArray[np.uint8],
    grey_src: NDArray[np.uint8],
    params: DenseParams,
) -> NDArray[np.float32]:
    """Depth (H, W) in metres along the reference camera's z axis, on the reference image's
    pixel grid; 0 where the matcher found nothing or the pair left it unchecked."""
    import cv2

    h, w = grey_ref.shape
    out = np.zeros((h, w), np.float32)
    zmin, zmax = ref.depth_range_m
    if not (math.isfinite(zmin) and math.isfinite(zmax)):
        return out
    r, t = _relative(ref, src)
    zero = np.zeros(5)
    r1, r2, p1, p2, _q, _roi1, _roi2 = cv2.stereoRectify(
        ref.k,
        zero,
        src.k,
        zero,
        (w, h),
        r,
        t.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=0,
    )
    f = float(p1[0, 0])
    base = float(p2[0, 3]) / f  # -B for a partner to the right (OpenCV's convention)
    if abs(base) < 1e-9:
        return out
    # Disparity x_ref - x_src = -base * f / z; a partner on the left gives negative disparities,
    # so flip both images: then the reference is always the left image.
    flip = base > 0
    zlo, zhi = zmin * (1 - params.depth_margin_frac), zmax * (1 + params.depth_margin_frac)
    dlo, dhi = abs(base) * f / zhi, abs(base) * f / zlo
    min_disp = math.floor(dlo) - 2
    num_disp = math.ceil((dhi - min_disp + 2) / 16.0) * 16
    if num_disp > 1024:
        return out  # a baseline this long for the depth range: not a usable pair
    mx1, my1 = cv2.initUndistortRectifyMap(ref.k, zero, r1, p1, (w, h), cv2.CV_32FC1)
    mx2, my2 = cv2.initUndistortRectifyMap(src.k, zero, r2, p2, (w, h), cv2.CV_32FC1)
    rect1 = cv2.remap(grey_ref, mx1, my1, cv2.INTER_LINEAR)
    rect2 = cv2.remap(grey_src, mx2, my2, cv2.INTER_LINEAR)
    if flip:
        rect1, rect2 = rect1[:, ::-1].copy(), rect2[:, ::-1].copy()
    b = params.sgbm_block_px
    sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
        minDisparity=min_disp,
        numDisparities=num_disp,
        blockSize=b,
        P1=8 * b * b,
        P2=32 * b * b,
        disp12MaxDiff=1,
        uniquenessRatio=params.sgbm_uniqueness_pct,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    disp = sgbm.compute(rect1, rect2).astype(np.float32) / 16.0
    if flip:
        disp = disp[:, ::-1]
    disp[disp <= min_disp] = np.nan
    # Each reference pixel's ray in the rectified frame: where it lands and how deep it is.
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack(
        [(u - ref.k[0, 2]) / ref.k[0, 0], (v - ref.k[1, 2]) / ref.k[1, 1], np.ones_like(u)], axis=-1
    )
    rr = rays @ r1.T  # rectified-frame directions (camera 1's rectified frame)
    ur = p1[0, 0] * rr[..., 0] / rr[..., 2] + p1[0, 2]
    vr = p1[1, 1] * rr[..., 1] / rr[..., 2] + p1[1, 2]
    d = cv2.remap(
        disp,
        ur.astype(np.float32),
        vr.astype(np.float32),
        cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=float("nan"),
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        z_rect = abs(base) * f / d  # depth along the rectified z axis
        z_ref = z_rect / rr[..., 2]  # the ray direction has unit z in the reference frame
    ok = np.isfinite(z_ref) & (z_ref >= zlo) & (z_ref <= zhi)
    out[ok] = z_ref[ok]
    return out

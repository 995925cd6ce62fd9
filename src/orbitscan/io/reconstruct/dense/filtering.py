"""Geometric consistency of depth maps: the two stereo pairs of a view must agree, and then
other views' depth maps must confirm each point (it lies on their surface too)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.dense.views import View

__all__ = ["agree_pairs", "confirm_across_views", "unproject"]


def agree_pairs(depths: list[NDArray[np.float32]], agree_frac: float) -> NDArray[np.float32]:
    """One depth map from the pair maps of a view: the mean where every pair found a depth
    and all lie within ``agree_frac`` of their mean, else 0. A single pair map is returned
    as it is (nothing to check it against)."""
    if len(depths) == 1:
        return depths[0]
    stack = np.stack(depths)
    valid = np.all(stack > 0, axis=0)
    mean = stack.mean(axis=0)
    spread = stack.max(axis=0) - stack.min(axis=0)
    ok = valid & (spread <= agree_frac * mean)
    return np.where(ok, mean, 0.0).astype(np.float32)


def unproject(
    view: View, depth: NDArray[np.float32], mask: NDArray[np.bool_] | None = None
) -> NDArray[np.float64]:
    """World points (N, 3) of the pixels with a depth (and ``mask``), row-major order."""
    ok = depth > 0 if mask is None else (depth > 0) & mask
    v, u = np.nonzero(ok)
    z = depth[v, u].astype(np.float64)
    x = np.stack(
        [(u - view.k[0, 2]) / view.k[0, 0] * z, (v - view.k[1, 2]) / view.k[1, 1] * z, z], axis=1
    )
    return (x - view.translation) @ view.rotation


def confirm_across_views(
    views: list[View],
    depths: list[NDArray[np.float32]],
    index: int,
    others: list[int],
    agree_frac: float,
    min_agree: int,
) -> NDArray[np.bool_]:
    """Which pixels of ``depths[index]`` at least ``min_agree`` of the ``others`` views
    confirm: the point projects into that view where its depth map has a depth within
    ``agree_frac`` of the point's depth there."""
    d = depths[index]
    ok = d > 0
    if min_agree == 0 or not ok.any():
        return ok
    pts = unproject(views[index], d)
    count = np.zeros(len(pts), np.int32)
    for j in others:
        vj, dj = views[j], depths[j]
        uv, z = vj.project(pts)
        ui = np.round(uv[:, 0]).astype(np.int64)
        vi = np.round(uv[:, 1]).astype(np.int64)
        inside = (z > 0) & (ui >= 0) & (ui < dj.shape[1]) & (vi >= 0) & (vi < dj.shape[0])
        dz = np.zeros(len(pts))
        dz[inside] = dj[vi[inside], ui[inside]]
        count += (inside & (dz > 0) & (np.abs(dz - z) <= agree_frac * z)).astype(np.int32)
    keep = np.zeros_like(ok)
    keep[ok] = count >= min_agree
    return keep

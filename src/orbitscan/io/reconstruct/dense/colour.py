"""Vertex colours from the photos: each vertex takes the weighted mean of the images that see it
(visible by a z-buffer of the mesh itself, weighted by how squarely the camera faces it)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.dense.views import View

__all__ = ["colour_vertices"]


def _zbuffer(
    uv: NDArray[np.float64], z: NDArray[np.float64], shape: tuple[int, int], cell: int
) -> NDArray[np.float64]:
    """Nearest depth per ``cell`` x ``cell`` pixel block of the projected vertices."""
    h, w = shape[0] // cell + 1, shape[1] // cell + 1
    zb = np.full(h * w, np.inf)
    ok = (z > 0) & np.all(np.isfinite(uv), axis=1)
    iu = np.clip((uv[ok, 0] // cell).astype(np.int64), 0, w - 1)
    iv = np.clip((uv[ok, 1] // cell).astype(np.int64), 0, h - 1)
    np.minimum.at(zb, iv * w + iu, z[ok])
    return zb.reshape(h, w)


def colour_vertices(
    verts: NDArray[np.float64],
    normals: NDArray[np.float64],
    views: list[View],
    read_rgb: Callable[[View], NDArray[np.uint8]],
    *,
    tol_m: float,
    cell_px: int = 4,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[NDArray[np.uint8], int]:
    """RGB (N, 3) for vertices (N, 3, world) with unit ``normals`` (N, 3), and how many
    vertices no image saw (they are left mid-grey). ``tol_m``: how far behind the nearest
    surface a vertex may lie and still count as seen."""
    acc = np.zeros((len(verts), 3))
    wsum = np.zeros(len(verts))
    for n, view in enumerate(views):
        uv, z = view.project(verts)
        inside = (
            (z > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] <= view.width - 1)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] <= view.height - 1)
        )
        facing = -np.sum(normals * (verts - view.centre), axis=1) / np.maximum(z, 1e-9)
        cand = inside & (facing > 0.2)
        if cand.any():
            zb = _zbuffer(uv[cand], z[cand], (view.height, view.width), cell_px)
            iu = (uv[cand, 0] // cell_px).astype(np.int64)
            iv = (uv[cand, 1] // cell_px).astype(np.int64)
            seen = z[cand] <= zb[iv, iu] + tol_m
            idx = np.nonzero(cand)[0][seen]
            rgb = read_rgb(view)
            px = np.round(uv[idx]).astype(np.int64)
            col = rgb[np.clip(px[:, 1], 0, view.height - 1), np.clip(px[:, 0], 0, view.width - 1)]
            wgt = facing[idx] ** 2
            acc[idx] += wgt[:, None] * col
            wsum[idx] += wgt
        if progress:
            progress(n + 1, len(views))
    out = np.full((len(verts), 3), 128, np.uint8)
    seen_any = wsum > 0
    out[seen_any] = np.clip(acc[seen_any] / wsum[seen_any, None] + 0.5, 0, 255).astype(np.uint8)
    return out, int((~seen_any).sum())

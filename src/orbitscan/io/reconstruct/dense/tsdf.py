"""Fusion of depth maps into a truncated signed distance volume (Curless & Levoy 1996) over the
object's box, and its zero level set as a triangle mesh (marching cubes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["TsdfVolume", "extract_mesh", "integrate"]


@dataclass(kw_only=True, slots=True)
class TsdfVolume:
    """Voxel grid over the box from ``origin`` (world, m), ``voxel_m`` apart; ``tsdf`` in
    [-1, 1] (positive in front of the surface), ``weight`` = depth maps that saw a voxel."""

    origin: NDArray[np.float64]
    voxel_m: float
    trunc_m: float
    tsdf: NDArray[np.float32]
    weight: NDArray[np.float32]
    # Free space is marked only this far in front of a measured surface, so that a wrong depth
    # at a silhouette (the background behind an object pixel) carves nothing far from it. On the
    # default draft run this made no measurable difference (accuracy 82.76 vs 82.72 % before
    # the band fix of extract_mesh); kept as the safer rule.
    free_m: float = float("inf")

    @classmethod
    def over_box(
        cls,
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
        voxel_m: float,
        trunc_m: float,
        free_m: float,
    ) -> TsdfVolume:
        shape = tuple(int(n) for n in np.ceil((np.asarray(hi) - lo) / voxel_m).astype(int) + 1)
        return cls(
            origin=np.asarray(lo, float),
            voxel_m=voxel_m,
            trunc_m=trunc_m,
            free_m=free_m,
            tsdf=np.ones(shape, np.float32),
            weight=np.zeros(shape, np.float32),
        )


def _kernel():  # compiled on first use (numba)
    import numba

    @numba.njit(parallel=True, cache=True, fastmath=True)
    def fuse(
        tsdf, weight, origin, voxel, trunc, band, rot, trans, fx, fy, cx, cy, depth
    ):  # pragma: no cover
        nx, ny, nz = tsdf.shape
        h, w = depth.shape
        for ix in numba.prange(nx):
            px = origin[0] + ix * voxel
            for iy in range(ny):
                py = origin[1] + iy * voxel
                for iz in range(nz):
                    pz = origin[2] + iz * voxel
                    xc = rot[0, 0] * px + rot[0, 1] * py + rot[0, 2] * pz + trans[0]
                    yc = rot[1, 0] * px + rot[1, 1] * py + rot[1, 2] * pz + trans[1]
                    zc = rot[2, 0] * px + rot[2, 1] * py + rot[2, 2] * pz + trans[2]
                    if zc <= 0.0:
                        continue
                    u = int(fx * xc / zc + cx + 0.5)
                    v = int(fy * yc / zc + cy + 0.5)
                    if u < 0 or u >= w or v < 0 or v >= h:
                        continue
                    d = depth[v, u]
                    if d <= 0.0:
                        continue
                    sdf = d - zc
                    if sdf < -trunc or sdf > band:
                        continue
                    val = min(1.0, sdf / trunc)
                    wo = weight[ix, iy, iz]
                    tsdf[ix, iy, iz] = (tsdf[ix, iy, iz] * wo + val) / (wo + 1.0)
                    weight[ix, iy, iz] = wo + 1.0

    return fuse


_FUSE = None


def integrate(
    vol: TsdfVolume,
    rotation: NDArray[np.float64],
    translation: NDArray[np.float64],
    k: NDArray[np.float64],
    depth: NDArray[np.float32],
) -> None:
    """Fuse one depth map (H, W, metres along the camera z axis; 0 = none) seen by a camera
    ``x_cam = rotation @ p_world + translation`` with pinhole ``k``."""
    global _FUSE
    if _FUSE is None:
        _FUSE = _kernel()
    _FUSE(
        vol.tsdf,
        vol.weight,
        vol.origin,
        vol.voxel_m,
        vol.trunc_m,
        vol.free_m,
        np.ascontiguousarray(rotation, np.float64),
        np.ascontiguousarray(translation, np.float64),
        float(k[0, 0]),
        float(k[1, 1]),
        float(k[0, 2]),
        float(k[1, 2]),
        np.ascontiguousarray(depth, np.float32),
    )


def extract_mesh(
    vol: TsdfVolume, min_weight: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (N, 3, world) and triangles (M, 3) of the zero level set, over voxels seen by
    at least ``min_weight`` depth maps (the back of the truncation band and unseen space make
    no surface)."""
    from skimage.measure import marching_cubes

    seen = vol.weight >= min_weight
    if seen.sum() < 8 or not ((vol.tsdf[seen] > 0).any() and (vol.tsdf[seen] < 0).any()):
        return np.empty((0, 3)), np.empty((0, 3), np.int64)
    verts, faces, _n, _v = marching_cubes(vol.tsdf, level=0.0, mask=seen, allow_degenerate=False)
    # A vertex on an edge from a seen voxel to an unseen one is the back of the truncation band
    # (measured: 25 % of the mesh, all inside the object, with skimage's mask alone, which
    # tests only one corner of a cube): keep the faces whose vertices lie in cells with all
    # eight corners seen.
    core = seen[:-1, :-1, :-1].copy()
    n0, n1, n2 = (s - 1 for s in seen.shape)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                core &= seen[dx : dx + n0, dy : dy + n1, dz : dz + n2]
    cell = np.clip(np.floor(verts).astype(np.int64), 0, [n0 - 1, n1 - 1, n2 - 1])
    good_v = core[cell[:, 0], cell[:, 1], cell[:, 2]]
    faces = faces[good_v[faces].all(axis=1)]
    used = np.unique(faces)
    remap = np.full(len(verts), -1, np.int64)
    remap[used] = np.arange(len(used))
    return verts[used] * vol.voxel_m + vol.origin, remap[faces]

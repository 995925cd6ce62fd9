"""Coverage against the object itself: the share of the simulator's truth mesh seen by at least
``min_photos`` sharp photos at the planned ground sampling distance, by ray casting.

The surface is sampled uniformly by area (seeded); a sample counts as seen by a photo when it
projects inside the image, faces the camera (within ``max_incidence`` of its normal), is imaged
at a GSD within ``gsd_tolerance`` times the planned one, and the ray from the camera centre meets
no other part of the mesh first (Moller-Trumbore against every triangle, in chunks).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = [
    "SurfaceCoverage",
    "SurfaceCoverageParams",
    "sample_surface",
    "surface_coverage",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class SurfaceCoverageParams:
    samples: int = 4000  # surface samples (uniform by area)
    seed: int = 0
    min_photos: int = 3  # a sample is covered when this many sharp photos see it
    # a sighting counts when its GSD (distance / focal, over the cosine of the incidence) is at
    # most this many times the planned GSD
    gsd_tolerance: float = 1.5
    max_incidence: float = math.radians(80.0)  # between the ray and the surface normal
    occlusion_tol_m: float = 0.02  # a first hit this close before the sample is the sample

    def __post_init__(self) -> None:
        if not 1 <= self.samples <= 1_000_000:
            raise ValueError(f"samples must be in 1..1000000, got {self.samples}")
        if not 1 <= self.min_photos <= 1000:
            raise ValueError(f"min_photos must be in 1..1000, got {self.min_photos}")
        if not self.gsd_tolerance >= 1:
            raise ValueError(f"gsd_tolerance must be >= 1, got {self.gsd_tolerance}")
        if not 0 < self.max_incidence <= math.pi / 2:
            raise ValueError("max_incidence must be in (0, pi/2] rad")
        if not self.occlusion_tol_m >= 0:
            raise ValueError("occlusion_tol_m must be >= 0 m")


@dataclass(frozen=True, kw_only=True, slots=True)
class SurfaceCoverage:
    """How much of the surface the photos saw (area shares, 0-1)."""

    fraction: float  # seen by >= min_photos photos at the planned GSD
    fraction_any: float  # seen by at least one photo (any GSD)
    seen: NDArray[np.int64]  # (samples,) sharp photos seeing each sample at the planned GSD
    points: NDArray[np.float64]  # (samples, 3) the samples (world ENU m)
    planned_gsd_m: float
    min_photos: int

    def fraction_above(self, z_m: float) -> float:
        """The covered share of the samples above height ``z_m`` (the top of a tower, say)."""
        up = self.points[:, 2] >= z_m
        if not up.any():
            return float("nan")
        return float(np.mean(self.seen[up] >= self.min_photos))


def sample_surface(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], n: int, seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``n`` points uniform by area on a triangle mesh and their unit normals (right-hand
    rule of each face's vertex order)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    if not area.sum() > 0:
        raise ValueError("the mesh has no area")
    rng = np.random.default_rng(seed)
    tri = rng.choice(len(f), size=n, p=area / area.sum())
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    pts = (
        (1 - r1)[:, None] * a[tri] + (r1 * (1 - r2))[:, None] * b[tri] + (r1 * r2)[:, None] * c[tri]
    )
    normals = cross[tri] / np.maximum(np.linalg.norm(cross[tri], axis=1), 1e-12)[:, None]
    return pts, normals


def _first_hit(
    origin: NDArray[np.float64], dirs: NDArray[np.float64], tris: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance along each unit ray ``dirs`` (R, 3) from ``origin`` (3,) to the first triangle
    of ``tris`` (F, 3, 3) it meets (inf: none). Moller-Trumbore, chunked over the rays."""
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    s = origin[None, :] - tris[:, 0]  # (F, 3)
    out = np.full(len(dirs), np.inf)
    chunk = max(1, 2_000_000 // max(len(tris), 1))
    for i in range(0, len(dirs), chunk):
        d = dirs[i : i + chunk]  # (R, 3)
        p = np.cross(d[:, None, :], e2[None, :, :])  # (R, F, 3)
        det = np.einsum("rfk,fk->rf", p, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        u = np.einsum("rfk,fk->rf", p, s) * inv
        q = np.cross(s, e1)  # (F, 3)
        v = np.einsum("rk,fk->rf", d, q) * inv
        t = np.einsum("fk,fk->f", e2, q)[None, :] * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
        out[i : i + chunk] = np.where(hit, t, np.inf).min(axis=1)
    return out


def surface_coverage(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    cameras: Sequence[tuple[NDArray[np.float64], CameraIntrinsics]],
    *,
    planned_gsd_m: float,
    params: SurfaceCoverageParams = SurfaceCoverageParams(),
) -> SurfaceCoverage:
    """The share of the mesh's area seen by ``params.min_photos`` of ``cameras`` (each a
    world_from_camera 4x4 in the optical frame, x right, y down, z forward, and the photo's
    intrinsics) at a GSD within ``params.gsd_tolerance`` x ``planned_gsd_m`` (m/px)."""
    if not (math.isfinite(planned_gsd_m) and planned_gsd_m > 0):
        raise ValueError(f"planned_gsd_m must be > 0, got {planned_gsd_m}")
    pts, normals = sample_surface(vertices, faces, params.samples, params.seed)
    v = np.asarray(vertices, float)
    tris = v[np.asarray(faces, np.int64)]
    seen = np.zeros(len(pts), np.int64)
    seen_any = np.zeros(len(pts), bool)
    cos_max = math.cos(params.max_incidence)
    for world_from_cam, k in cameras:
        t = np.asarray(world_from_cam, float)
        centre, r = t[:3, 3], t[:3, :3]
        to_cam = centre[None, :] - pts
        dist = np.linalg.norm(to_cam, axis=1)
        # two-sided: a face seen from behind is hidden by the front one the ray meets first
        cos_inc = np.abs(np.einsum("ij,ij->i", normals, to_cam)) / np.maximum(dist, 1e-9)
        in_cam = (pts - centre[None, :]) @ r  # rows: points in the camera frame
        front = in_cam[:, 2] > 1e-6
        cand = front & (cos_inc > cos_max)
        if not cand.any():
            continue
        idx = np.nonzero(cand)[0]
        uv = k.project(in_cam[idx])
        idx = idx[np.asarray(k.in_image(uv), bool)]
        if len(idx) == 0:
            continue
        dirs = -to_cam[idx] / dist[idx, None]
        hit = _first_hit(centre, dirs, tris)
        visible = hit >= dist[idx] - params.occlusion_tol_m - 1e-3 * dist[idx]
        idx = idx[visible]
        seen_any[idx] = True
        gsd = dist[idx] / k.fx / np.maximum(cos_inc[idx], 1e-3)
        seen[idx[gsd <= params.gsd_tolerance * planned_gsd_m]] += 1
    return SurfaceCoverage(
        fraction=float(np.mean(seen >= params.min_photos)),
        fraction_any=float(np.mean(seen_any)),
        seen=seen,
        points=pts,
        planned_gsd_m=planned_gsd_m,
        min_photos=params.min_photos,
    )

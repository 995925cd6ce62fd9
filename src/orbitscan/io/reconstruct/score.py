"""Reconstructed points against the true surface: accuracy and completeness within a tolerance."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SurfaceSampling",
    "SurfaceScore",
    "distances_to_mesh",
    "load_mesh",
    "score_against_mesh",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class SurfaceSampling:
    """How densely the true surface is sampled to measure distances to it. The sampling finds
    the candidate faces of each point (exact point-to-triangle distances follow) and stands in
    for the surface area in completeness."""

    spacing_m: float = 0.004  # ~1 sample per 4 mm square: well below the 1 cm tolerance
    min_samples: int = 20_000  # small meshes still get a usable KD-tree
    max_samples: int = 1_500_000  # memory and time bound on large meshes
    candidate_faces: int = 8  # faces of the nearest samples tried per point
    completeness_samples: int = 300_000  # surface samples checked for a nearby point

    def __post_init__(self) -> None:
        if not self.spacing_m > 0:
            raise ValueError(f"spacing_m must be > 0, got {self.spacing_m}")
        if not 1 <= self.min_samples <= self.max_samples:
            raise ValueError(
                f"need 1 <= min_samples <= max_samples, got {self.min_samples}, {self.max_samples}"
            )
        if self.candidate_faces < 1:
            raise ValueError(f"candidate_faces must be >= 1, got {self.candidate_faces}")
        if self.completeness_samples < 1:
            raise ValueError(f"completeness_samples must be >= 1, got {self.completeness_samples}")


@dataclass(frozen=True, kw_only=True, slots=True)
class SurfaceScore:
    """Reconstructed points versus a true surface (both in the same frame, metres)."""

    object_points: int
    accuracy_frac: float  # fraction of object points within tolerance of the surface
    completeness_frac: float  # fraction of the surface area within tolerance of some point
    median_error_m: float
    tolerance_m: float


def _surface_samples(mesh: Any, sampling: SurfaceSampling, seed: int) -> Any:
    import trimesh

    n_area = mesh.area / sampling.spacing_m**2
    n = int(min(sampling.max_samples, max(sampling.min_samples, n_area)))
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts), np.asarray(faces)


def _exact_distances(
    points: NDArray[np.float64], mesh: Any, tree: Any, sample_faces: NDArray[np.int64], k: int
) -> NDArray[np.float64]:
    """Point-to-surface distances: exact to the faces of the ``k`` nearest surface samples."""
    import trimesh

    _, idx = tree.query(points, k=k)
    faces = sample_faces[idx.reshape(len(points), k)]
    tris = np.asarray(mesh.triangles)[faces.reshape(-1)]
    rep = np.repeat(points, k, axis=0)
    closest = trimesh.triangles.closest_point(tris, rep)
    return np.linalg.norm(closest - rep, axis=1).reshape(-1, k).min(axis=1)


def distances_to_mesh(
    points: NDArray[np.float64],
    mesh: Any,
    *,
    sampling: SurfaceSampling | None = None,
    seed: int = 0,
) -> NDArray[np.float64]:
    """Distance (m) of each point (N, 3) to the surface of a ``trimesh.Trimesh``."""
    from scipy.spatial import cKDTree

    sampling = sampling or SurfaceSampling()
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts):
        return np.empty(0)
    samples, sample_faces = _surface_samples(mesh, sampling, seed)
    return _exact_distances(pts, mesh, cKDTree(samples), sample_faces, sampling.candidate_faces)


def score_against_mesh(
    points_in_world: NDArray[np.float64],
    mesh: Any,
    *,
    tolerance_m: float = 0.01,
    object_margin_m: float = 0.05,
    ground_clearance_m: float = 0.02,
    seed: int = 0,
    sampling: SurfaceSampling | None = None,
) -> SurfaceScore:
    """Accuracy and completeness of points (N, 3) against a ``trimesh.Trimesh``.

    Point-to-surface distances are exact point-to-triangle distances to the candidate faces
    found through a KD-tree over a dense area-uniform surface sampling (no rtree needed).
    """
    sampling = sampling or SurfaceSampling()
    from scipy.spatial import cKDTree

    pts = np.asarray(points_in_world, dtype=float).reshape(-1, 3)
    lo, hi = np.asarray(mesh.bounds[0]), np.asarray(mesh.bounds[1])
    box_lo = lo - object_margin_m
    box_lo[2] = lo[2] + ground_clearance_m
    box_hi = hi + object_margin_m
    inside = np.all((pts >= box_lo) & (pts <= box_hi), axis=1)
    obj = pts[inside]
    samples, sample_faces = _surface_samples(mesh, sampling, seed)
    tree = cKDTree(samples)
    if len(obj):
        d = _exact_distances(obj, mesh, tree, sample_faces, sampling.candidate_faces)
        accuracy = float(np.mean(d <= tolerance_m))
        median = float(np.median(d))
    else:
        accuracy, median = 0.0, float("nan")
    if len(pts):
        rng = np.random.default_rng(seed)
        n_sub = min(len(samples), sampling.completeness_samples)
        sub = samples[rng.choice(len(samples), size=n_sub, replace=False)]
        dist, _ = cKDTree(pts).query(sub, k=1, distance_upper_bound=tolerance_m)
        completeness = float(np.mean(np.isfinite(dist)))
    else:
        completeness = 0.0
    return SurfaceScore(
        object_points=len(obj),
        accuracy_frac=accuracy,
        completeness_frac=completeness,
        median_error_m=median,
        tolerance_m=tolerance_m,
    )


def load_mesh(run_dir: Path) -> Any:
    """``run_dir/truth/object.ply`` as a ``trimesh.Trimesh``, None when there is none;
    ValueError for a file that is not a mesh with faces."""
    path = run_dir / "truth" / "object.ply"
    if not path.is_file():
        return None
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for broken files
        raise ValueError(f"{path}: not a readable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: the mesh has no faces")
    return mesh

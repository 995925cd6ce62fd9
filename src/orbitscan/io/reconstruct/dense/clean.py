"""What is object and what is not, from the orbit and the ground alone (never the truth): the
ground plane under the sparse cloud, the object region inside the camera ring, and the mesh
with the ground and floating pieces cut away."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ObjectRegion", "clean_mesh", "fit_ground_plane", "object_region"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ObjectRegion:
    """The object's box (world) above the ground plane ``normal . p = offset`` (normal up),
    inside the cylinder of ``radius_m`` about the ring's axis through ``centre`` (x, y)."""

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    normal: NDArray[np.float64]
    offset: float
    centre: NDArray[np.float64]
    radius_m: float
    ring_radius_m: float
    ground_points: int  # sparse points on the plane (its support)

    def height(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Height of points (N, 3) above the ground plane (m)."""
        return p @ self.normal - self.offset

    def inside(self, p: NDArray[np.float64], clearance_m: float) -> NDArray[np.bool_]:
        """Points (N, 3) in the box, in the cylinder and more than ``clearance_m`` above ground."""
        r = np.linalg.norm(p[:, :2] - self.centre, axis=1)
        box = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        return box & (r <= self.radius_m) & (self.height(p) > clearance_m)


def fit_ground_plane(
    points: NDArray[np.float64],
    *,
    up: NDArray[np.float64],
    tol_m: float,
    max_tilt_deg: float = 15.0,
    seed: int = 0,
) -> tuple[NDArray[np.float64], float, int]:
    """RANSAC plane (unit normal facing ``up``, offset, inliers) through the points (N, 3),
    among planes tilted at most ``max_tilt_deg`` from ``up``; the most supported wins. The
    ground of an orbit is the largest such plane under the object."""
    rng = np.random.default_rng(seed)
    best = (np.asarray(up, float), float(np.min(points @ up)) if len(points) else 0.0, 0)
    if len(points) < 3:
        return best
    cos_max = np.cos(np.radians(max_tilt_deg))
    for _ in range(300):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n = n / norm
        if n @ up < 0:
            n = -n
        if n @ up < cos_max:
            continue
        d = float(n @ a)
        count = int(np.sum(np.abs(points @ n - d) <= tol_m))
        if count > best[2]:
            best = (n, d, count)
    n, d, _ = best
    near = np.abs(points @ n - d) <= tol_m
    if near.sum() >= 3:  # least squares on the inliers
        q = points[near]
        mu = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - mu, full_matrices=False)  # (not the N x N U)
        n2 = vt[2] if vt[2] @ up > 0 else -vt[2]
        n, d = n2, float(n2 @ mu)
    return n, d, int(near.sum())


def object_region(
    sparse_world: NDArray[np.float64],
    cameras_world: NDArray[np.float64],
    *,
    crop_radius_frac: float,
    margin_m: float,
    up: NDArray[np.float64],
) -> ObjectRegion:
    """The object region of an orbit: the ring's centre and radius from the camera centres,
    the ground plane from the sparse points below the cameras, the box around the sparse
    points inside the crop cylinder above the ground (grown by ``margin_m``)."""
    centre = cameras_world[:, :2].mean(axis=0)
    ring = float(np.median(np.linalg.norm(cameras_world[:, :2] - centre, axis=1)))
    radius = crop_radius_frac * ring
    r = np.linalg.norm(sparse_world[:, :2] - centre, axis=1)
    below = sparse_world[sparse_world @ up < float(np.min(cameras_world @ up))]
    n, d, support = fit_ground_plane(below, up=up, tol_m=max(0.01, 0.005 * ring))
    h = sparse_world @ n - d
    obj = sparse_world[(r <= radius) & (h > 2 * margin_m)]
    if len(obj) < 10:
        obj = sparse_world[r <= radius]
    lo = np.percentile(obj, 0.5, axis=0) - margin_m if len(obj) else np.full(3, -1.0)
    hi = np.percentile(obj, 99.5, axis=0) + margin_m if len(obj) else np.full(3, 1.0)
    lo[:2] = np.maximum(lo[:2], centre - radius)
    hi[:2] = np.minimum(hi[:2], centre + radius)
    # down to the ground under the box's footprint (the plane may tilt a little)
    corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    ground_z = (d - corners @ n[:2]) / n[2] if abs(n[2]) > 1e-6 else np.array([lo[2]])
    lo[2] = min(lo[2], float(ground_z.min()) - margin_m)
    return ObjectRegion(
        lo=lo,
        hi=hi,
        normal=n,
        offset=d,
        centre=centre,
        radius_m=radius,
        ring_radius_m=ring,
        ground_points=support,
    )


def clean_mesh(
    verts: NDArray[np.float64],
    faces: NDArray[np.int64],
    region: ObjectRegion,
    *,
    clearance_m: float,
    keep_frac: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], dict[str, int]]:
    """Cut the faces with a vertex on or under the ground (+ ``clearance_m``) or outside the
    object region, then drop connected pieces with fewer faces than ``keep_frac`` of the
    largest. Returns the mesh (unused vertices removed) and the counts of what went."""
    import trimesh

    ok_v = region.inside(verts, clearance_m)
    keep = ok_v[faces].all(axis=1)
    stats = {"faces_marching_cubes": len(faces), "faces_ground_or_outside": int((~keep).sum())}
    mesh = trimesh.Trimesh(verts, faces[keep], process=False)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        stats["faces_floating"] = 0
        return np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64), stats
    labels = trimesh.graph.connected_component_labels(
        mesh.face_adjacency, node_count=len(mesh.faces)
    )
    sizes = np.bincount(labels)
    big = sizes >= keep_frac * sizes.max()
    keep_f = big[labels]
    stats["faces_floating"] = int((~keep_f).sum())
    stats["pieces_kept"] = int(big.sum())
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[keep_f], process=False)
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64), stats

"""The model's files: ``mesh.ply`` (world ENU, z up, metres), ``mesh.glb`` (glTF binary, y up
as glTF wants: x east, y up, z south), ``points.ply`` (the fused dense cloud), and a decimated
mesh for browsers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.ply import write_ply

__all__ = ["GLTF_FROM_WORLD", "decimate", "write_glb", "write_mesh_ply", "write_points_ply"]

# glTF is y-up, right-handed: (east, north, up) -> (east, up, -north)
GLTF_FROM_WORLD = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def decimate(
    verts: NDArray[np.float64], faces: NDArray[np.int64], target_faces: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Quadric edge-collapse decimation (fast-simplification) down to about ``target_faces``;
    the mesh as it is when it is already that small."""
    if len(faces) <= target_faces:
        return verts, faces
    import fast_simplification

    v, f = fast_simplification.simplify(
        verts.astype(np.float32),
        faces.astype(np.int32),
        target_reduction=1.0 - target_faces / len(faces),
    )
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def write_mesh_ply(
    path: Path, verts: NDArray[np.float64], faces: NDArray[np.int64], rgb: NDArray[np.uint8]
) -> None:
    """Coloured triangle mesh, world frame (double precision: ENU coordinates far from the
    origin keep their millimetres)."""
    write_ply(path, verts, faces=faces, colours=rgb, precision="<f8")


def write_points_ply(
    path: Path, points: NDArray[np.float64], rgb: NDArray[np.uint8] | None
) -> None:
    """The fused dense cloud, world frame."""
    write_ply(path, points, colours=rgb)


def write_glb(
    path: Path, verts: NDArray[np.float64], faces: NDArray[np.int64], rgb: NDArray[np.uint8]
) -> int:
    """glTF binary of the coloured mesh (y up; vertex colours as COLOR_0); returns its size in
    bytes."""
    import trimesh

    rgba = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    mesh = trimesh.Trimesh(verts @ GLTF_FROM_WORLD.T, faces, vertex_colors=rgba, process=False)
    data = mesh.export(file_type="glb")
    if not isinstance(data, bytes):
        raise TypeError(f"trimesh's glb export gave {type(data).__name__}, not bytes")
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return len(data)

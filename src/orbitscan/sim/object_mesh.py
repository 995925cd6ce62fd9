"""The scene's object as a mesh: built from its config (cached), and moved into the world."""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.sim import objects
from orbitscan.sim.scene import ObjectConfig, Scene

__all__ = ["build_object_mesh", "object_mesh_in_world", "object_vertices_in_world"]


def build_object_mesh(scene: Scene) -> objects.TexturedMesh:
    """The scene's object as a textured mesh in its own frame (cached per object config)."""
    base = str(scene.base_dir or "") if scene.object.mesh else ""  # only a file's path needs it
    return _object_mesh_cached(scene.object.model_dump_json(), base)


@lru_cache(maxsize=4)
def _object_mesh_cached(obj_json: str, base_dir: str) -> objects.TexturedMesh:
    o = ObjectConfig.model_validate_json(obj_json)
    if o.kind == "sculpture":
        return objects.sculpture(o.height_m, o.width_m, seed=o.seed, texture_style=o.style)
    if o.kind == "tower":
        return objects.tower(o.height_m, o.width_m, seed=o.seed)
    if o.kind == "building":
        return objects.box_building(o.height_m, o.width_m, o.depth_m or o.width_m, seed=o.seed)
    assert o.mesh is not None
    path = Path(o.mesh)
    if not path.is_absolute() and base_dir:
        path = Path(base_dir) / path
    return objects.load_user_mesh(path, height_m=o.height_m)


def object_mesh_in_world(scene: Scene) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """The object's true surface: vertices (N, 3) in the world (m, ENU) and faces (M, 3)."""
    mesh = build_object_mesh(scene)
    return object_vertices_in_world(scene, mesh.vertices), mesh.faces


def object_vertices_in_world(scene: Scene, vertices_in_object: NDArray) -> NDArray[np.float64]:
    """Move object-frame vertices (N, 3) into the world by the object's yaw and centre."""
    yaw = math.radians(scene.object.yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(vertices_in_object, float) @ rot.T + scene.object_centre_in_world

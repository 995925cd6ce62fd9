"""Worlds kept for the next vehicle of the same scene in this process (campaign workers).

A Ray worker flies mission after mission. Each :class:`~orbitscan.vehicles.sim.SimVehicle`
builds a :class:`SimWorld`: the MuJoCo model, and a GL context per renderer whose first frame
compiles its shaders. In a warm process that is ~0.7 s of CPU per mission. With
``keep_worlds(n)`` a closed vehicle's world waits, idle, for the next vehicle of the same world,
which gets it back as a fresh one would be: new physics and render data, and the model's fields
that a flight changes (the view camera, the marker positions a fault moves) put back as they
were compiled. A flight on a kept world is the same flight, bit for bit, as on a new one
(tests/sim/test_world_pool.py). The default, ``keep_worlds(0)``, keeps none: :func:`open_world`
is then ``SimWorld(...)`` and :func:`release_world` its ``close()``.

Two worlds are the same when the MJCF text, the object mesh's and ground texture's inputs, the
object's pose, the offscreen size, the shadow map and the quadrotor's parameters are. A world
with a moving target is never kept.
"""

from __future__ import annotations

import inspect
import weakref
from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np

from orbitscan.sim.drone.params import QuadrotorParams
from orbitscan.sim.object_mesh import build_object_mesh
from orbitscan.sim.scene import Scene
from orbitscan.sim.world import SimWorld, build_mjcf

__all__ = ["keep_worlds", "kept_worlds", "open_world", "release_world"]

# the model's fields a flight writes: the view camera (every render), markers (faults)
_MUTABLE = ("cam_sensorsize", "cam_resolution", "cam_intrinsic", "geom_pos", "geom_quat")


class _Pool:
    """Idle worlds by key, the most recently released last; at most ``size``."""

    def __init__(self) -> None:
        self.size = 0
        self.idle: OrderedDict[tuple[Any, ...], SimWorld] = OrderedDict()

    def trim(self, size: int | None = None) -> None:
        """Close the oldest idle worlds until at most ``size`` (default: the pool's) are left."""
        while len(self.idle) > (self.size if size is None else max(size, 0)):
            _, world = self.idle.popitem(last=False)
            world.close()


_POOL = _Pool()
# each world open_world made: its key (None: never kept) and its model's fields as compiled
_MADE: weakref.WeakKeyDictionary[SimWorld, tuple[tuple[Any, ...] | None, dict[str, Any]]] = (
    weakref.WeakKeyDictionary()
)


_WORLD_ARGS = inspect.signature(SimWorld.__init__)


def keep_worlds(count: int) -> None:
    """Keep up to ``count`` idle worlds in this process (0: none, closing those kept)."""
    if not 0 <= count <= 16:
        raise ValueError(f"count must be in [0, 16], got {count}")
    _POOL.size = count
    _POOL.trim()


def kept_worlds() -> int:
    """How many idle worlds this process holds now."""
    return len(_POOL.idle)


def _key(scene: Scene, kwargs: dict[str, Any]) -> tuple[Any, ...] | None:
    # SimWorld's own defaults fill what the caller left out: one source for them
    args = _WORLD_ARGS.bind(None, scene, **kwargs)
    args.apply_defaults()
    a = args.arguments
    if a["target"] is not None:
        return None
    quad = a["quad"] or QuadrotorParams()
    offscreen = tuple(a["offscreen_size"])
    shadow = int(a["shadow_size"])
    xml = build_mjcf(
        scene,
        build_object_mesh(scene),
        quad=quad,
        physics_hz=float(a["physics_hz"]),
        offscreen_size=offscreen,  # type: ignore[arg-type]
        shadow_size=shadow,
    )
    g = scene.ground
    return (
        xml,
        scene.object.model_dump_json(),
        str(scene.base_dir or "") if scene.object.mesh else "",  # where a mesh file's path is
        np.asarray(scene.object_centre_in_world, float).tobytes(),
        (g.texture, g.texture_px, scene.seed),
        offscreen,
        shadow,
        repr(quad),
    )


def open_world(scene: Scene, **kwargs: Any) -> SimWorld:
    """``SimWorld(scene, **kwargs)``, or an idle kept world of the same key made fresh."""
    key = _key(scene, kwargs) if _POOL.size else None
    world = _POOL.idle.pop(key, None) if key is not None else None
    if key is None:
        return SimWorld(scene, **kwargs)
    if world is None:
        # room first: the world made now will be released into the pool, which would then
        # close its oldest idle world anyway (two worlds at once were a worker's memory peak)
        _POOL.trim(_POOL.size - 1)
        world = SimWorld(scene, **kwargs)
        _MADE[world] = (key, {f: getattr(world.model, f).copy() for f in _MUTABLE})
        return world
    for name, value in _MADE[world][1].items():
        getattr(world.model, name)[...] = value
    world.scene = scene
    world.quad = kwargs.get("quad") or QuadrotorParams()
    world.data = mujoco.MjData(world.model)
    mujoco.mj_forward(world.model, world.data)
    world._rdata = mujoco.MjData(world.model)
    return world


def release_world(world: SimWorld) -> None:
    """Keep ``world`` for the next vehicle of its key, or close it (no keeping, a target)."""
    key = _MADE[world][0] if world in _MADE else None
    if key is None or _POOL.size == 0:
        world.close()
        return
    old = _POOL.idle.pop(key, None)
    if old is not None and old is not world:
        old.close()
    _POOL.idle[key] = world
    _POOL.trim()

"""A kept world (sim/world_pool.py) flies and renders bit for bit as a new one."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from orbitscan.sim.scene import load_scene, parse_scene
from orbitscan.sim.world_pool import keep_worlds, kept_worlds, open_world, release_world
from orbitscan.vehicles.sim import SimVehicle


@pytest.fixture
def pool():
    keep_worlds(1)
    try:
        yield
    finally:
        keep_worlds(0)


def _fly(vehicle: SimVehicle) -> list[bytes]:
    """A reference photo, a take-off, frames while turning (fast and full renderers both)."""

    async def run() -> list[bytes]:
        out = [(await vehicle.reference_photo()).image.tobytes()]
        await vehicle.takeoff(2.5)
        for _ in range(3):
            await vehicle.send_stick(0.3, 0.0, 0.4, 0.0, 0.5)  # forward, turning
            frame = await vehicle.frame()
            tel = frame.telemetry
            out += [frame.image.tobytes(), np.array([tel.t_s, *tel.position_in_world]).tobytes()]
        await vehicle.close()
        return out

    return asyncio.run(run())


def _vehicle(scene, **kw) -> SimVehicle:
    return SimVehicle(scene, seed=3, video_size=(160, 120), still_size=(160, 120), **kw)


def test_a_kept_world_gives_the_same_flight_as_a_new_one(pool):
    scene = load_scene()
    first = _vehicle(scene, fast_frames=True)
    world = first.world
    # what a fault does to the model (vehicles/sim_faults.py: the balls under the ground)
    world.model.geom_pos[world.marker_geom_ids, 2] -= 5.0
    _fly(first)
    assert kept_worlds() == 1
    again = _vehicle(scene, fast_frames=True)
    assert again.world is world and kept_worlds() == 0  # the kept one, taken out of the pool
    kept = _fly(again)
    keep_worlds(0)
    fresh = _vehicle(scene, fast_frames=True)
    assert fresh.world is not world
    assert kept == _fly(fresh)


def test_other_worlds_are_not_shared(pool):
    scene = parse_scene("[sun]\nelevation_deg = 50.0\n", source="a")
    other_sun = parse_scene("[sun]\nelevation_deg = 20.0\n", source="b")
    keep_worlds(3)  # room for all: none closed to make another
    a = open_world(scene, offscreen_size=(160, 120))
    release_world(a)
    b = open_world(other_sun, offscreen_size=(160, 120))
    assert b is not a  # another sun: another model
    c = open_world(scene, offscreen_size=(320, 240))
    assert c is not a  # another offscreen size
    d = open_world(scene, offscreen_size=(160, 120))
    assert d is a
    for w in (b, c, d):
        release_world(w)
    assert kept_worlds() == 3
    keep_worlds(1)
    assert kept_worlds() == 1  # the pool holds one: the others were closed
    with pytest.raises(ValueError, match="count"):
        keep_worlds(-1)


def test_a_new_world_is_made_after_the_idle_one_it_would_evict_is_closed(pool):
    """With one kept world, a vehicle of another world closes the idle one before building its
    own (it would be evicted at the release anyway): a worker holds one world at a time."""
    a = open_world(parse_scene("[sun]\nelevation_deg = 50.0\n", source="a"),
                   offscreen_size=(160, 120))  # fmt: skip
    release_world(a)
    assert kept_worlds() == 1
    closed = []
    original = a.close
    a.close = lambda: (closed.append(kept_worlds()), original())  # type: ignore[method-assign]
    b = open_world(parse_scene("[sun]\nelevation_deg = 20.0\n", source="b"),
                   offscreen_size=(160, 120))  # fmt: skip
    assert closed and b is not a and kept_worlds() == 0
    release_world(b)
    assert kept_worlds() == 1
    keep_worlds(2)  # two kept: the idle one stays while the other is made
    c = open_world(parse_scene("[sun]\nelevation_deg = 30.0\n", source="c"),
                   offscreen_size=(160, 120))  # fmt: skip
    assert kept_worlds() == 1
    release_world(c)
    assert kept_worlds() == 2

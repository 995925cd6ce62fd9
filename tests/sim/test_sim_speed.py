"""The simulator's speed options keep what they promise: a still not rendered leaves the flight
and the frames after it unchanged, fast frames are other pixels of the same view, and the
stabilised camera turns with the heading only."""

from __future__ import annotations

import asyncio
import math

import numpy as np

from orbitscan.sim.camera import PhotometricParams, apply_photometrics, skip_photometrics
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.sim import SimVehicle


def test_skip_photometrics_draws_what_apply_photometrics_draws():
    image = np.full((24, 32, 3), 120, np.uint8)
    for params in (PhotometricParams(), PhotometricParams(enabled=False)):
        a, b = np.random.default_rng(5), np.random.default_rng(5)
        apply_photometrics(image, a, params)
        skip_photometrics(b, params)
        assert a.integers(0, 2**62) == b.integers(0, 2**62)


async def _frame_photo_frame(render_stills: bool):
    veh = SimVehicle(
        load_scene(), seed=2, video_size=(160, 120), still_size=(240, 180),
        render_stills=render_stills,
    )  # fmt: skip
    try:
        await veh.takeoff(3.0)
        before = await veh.frame()
        photo = await veh.capture_photo()
        await veh.sleep(0.3)
        after = await veh.frame()
        return before, photo, after, veh.t_s
    finally:
        await veh.close()


def test_a_still_not_rendered_changes_neither_clock_nor_frames():
    full = asyncio.run(_frame_photo_frame(True))
    none = asyncio.run(_frame_photo_frame(False))
    (b1, p1, a1, t1), (b2, p2, a2, t2) = full, none
    assert t1 == t2 and p1.t_s == p2.t_s
    assert np.array_equal(b1.image, b2.image) and np.array_equal(a1.image, a2.image)
    assert p1.image.shape == (180, 240, 3) and p2.image.size == 0 and p2.jpeg is None
    assert p2.intrinsics == p1.intrinsics
    assert np.array_equal(p1.truth.world_from_camera, p2.truth.world_from_camera)
    assert np.array_equal(p1.truth.markers_visible, p2.truth.markers_visible)
    assert np.allclose(p1.telemetry.position_in_world, p2.telemetry.position_in_world)


def test_fast_frames_are_the_same_view_drawn_cheaper():
    scene = load_scene()
    veh = SimVehicle(scene, video_size=(160, 120), still_size=(160, 120))
    try:
        s = scene.start
        from orbitscan.core.frames import world_from_camera

        pose = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
        k = veh.video_intrinsics
        full = veh.world.render(pose, k).image
        fast = veh.world.render(pose, k, fast=True).image
        again = veh.world.render(pose, k).image
    finally:
        asyncio.run(veh.close())
    assert fast.shape == full.shape and np.array_equal(full, again)
    diff = np.abs(fast.astype(int) - full.astype(int))
    assert diff.max() > 0  # no shadows, no anti-aliasing
    assert diff.mean() < 10  # ... of the same view (a wrong pose differs by tens)


def test_the_stabilised_camera_turns_with_the_heading_not_the_body_wobble():
    veh = SimVehicle(load_scene(), video_size=(64, 48), still_size=(64, 48))
    try:
        q = veh.quad
        a, v = q.qpos_adr, q.qvel_adr
        pitch = math.radians(15.0)  # a body pitched (accelerating), heading east
        veh.world.data.qpos[a + 3 : a + 7] = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
        veh.world.data.qvel[v : v + 6] = [0.0, 0.0, 0.0, 0.4, 0.0, 0.0]  # rolling, not turning
        dt = 0.1
        start = veh.camera_pose()
        stabilised = veh._pose_after(dt, stabilised=True)
        body = veh._pose_after(dt)
    finally:
        asyncio.run(veh.close())

    def heading(t):
        axis = t[:3, :3] @ np.array([0.0, 0.0, 1.0])
        return math.atan2(axis[1], axis[0])

    # the heading does not change: a stabilised camera does not turn
    assert abs(heading(stabilised) - heading(start)) < 1e-9
    # the body's world-z rate carries the roll of the pitched body: -sin(pitch) * roll rate
    assert math.isclose(heading(body) - heading(start), -math.sin(pitch) * 0.4 * dt, rel_tol=1e-6)

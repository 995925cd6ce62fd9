"""Fast frames (campaigns, issue 20) stay valid frames: the ground drawn on a coarse grid is the
same ground, and the sensor noise read from the bank has the statistics of the noise drawn
afresh, independent from pixel to pixel and from frame to frame."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from orbitscan.core.frames import world_from_camera
from orbitscan.sim import camera, world
from orbitscan.sim.camera import PhotometricParams, apply_photometrics, normal_bank
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.sim import SimVehicle


def _noise(from_bank: bool, draw: int, sigma: float = 3.0) -> np.ndarray:
    flat = np.full((120, 160, 3), 120, np.uint8)
    out = camera._add_noise(flat, sigma, draw, from_bank)
    return out.astype(float) - 120.0


def _draws(n: int) -> list[int]:
    # as apply_photometrics draws them: one per frame from the camera's generator
    return [int(d) for d in np.random.default_rng(8).integers(0, 2**31 - 1, n)]


def test_the_banked_noise_has_the_statistics_of_drawn_noise():
    bank = np.concatenate([_noise(True, d).ravel() for d in _draws(40)])
    drawn = np.concatenate([_noise(False, d).ravel() for d in _draws(40)])
    assert abs(bank.mean()) < 0.02 and abs(drawn.mean()) < 0.02
    assert bank.std() == pytest.approx(drawn.std(), rel=0.01)
    assert bank.std() == pytest.approx(3.0, rel=0.02)
    # the same rounded values, as often (-12..12 steps: 4 sigma)
    values = np.arange(-12, 13)
    f_bank = np.array([(bank == v).mean() for v in values])
    f_drawn = np.array([(drawn == v).mean() for v in values])
    assert np.max(np.abs(f_bank - f_drawn)) < 0.002
    kurtosis = np.mean((bank - bank.mean()) ** 4) / bank.var() ** 2
    assert kurtosis == pytest.approx(3.0, abs=0.05)  # normal tails, not uniform or clipped


def test_the_banked_noise_is_independent_across_pixels_channels_and_frames():
    a, b = (_noise(True, d) for d in _draws(2))
    assert not np.array_equal(a, b)
    for x, y in (
        (a[:, 1:], a[:, :-1]),  # neighbours in a row
        (a[1:], a[:-1]),  # neighbours in a column
        (a[..., 0], a[..., 1]),  # channels of a pixel
        (a, b),  # the same pixel in two frames
    ):
        assert abs(np.corrcoef(x.ravel(), y.ravel())[0, 1]) < 0.02


def test_the_bank_is_the_same_in_every_process_and_replays_bit_for_bit():
    first = normal_bank(57_600).copy()
    camera._NOISE_BANKS.clear()  # as in a new process
    assert np.array_equal(normal_bank(57_600), first)
    assert len(first) == 57_600 + 2**21
    assert np.array_equal(_noise(True, 5), _noise(True, 5))


def test_apply_photometrics_with_the_bank_keeps_the_draw_count_and_the_picture():
    image = np.full((48, 64, 3), 110, np.uint8)
    image[10:30, 20:40] = (220, 90, 30)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    params = PhotometricParams()
    drawn, _, gain_a = apply_photometrics(image, a, params, still=False)
    banked, _, gain_b = apply_photometrics(image, b, params, still=False, noise_bank=True)
    assert gain_a == gain_b
    assert a.integers(0, 2**62) == b.integers(0, 2**62)  # one draw each: streams stay aligned
    diff = np.abs(drawn.astype(int) - banked.astype(int))
    assert 0 < diff.mean() < 4  # other noise on the same picture


def test_fast_frames_draw_the_ground_on_a_coarse_grid_with_the_same_pixels(monkeypatch):
    scene = load_scene()
    veh = SimVehicle(scene, video_size=(320, 240), still_size=(320, 240))
    try:
        s = scene.start
        pose = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
        k = veh.video_intrinsics
        w = veh.world
        coarse = w.render(pose, k, fast=True).image
        ground = w._ground_geom
        assert w.model.geom_size[ground][2] == pytest.approx(0.1)  # the model keeps its grid
        for r in w._renderers.values():
            r.close()
        w._renderers.clear()
        monkeypatch.setattr(world, "_FAST_GROUND_GRID_M", 0.1)  # MuJoCo's fine grid
        fine = w.render(pose, k, fast=True).image
    finally:
        asyncio.run(veh.close())
    diff = np.abs(coarse.astype(int) - fine.astype(int)).max(axis=2)
    assert (diff > 2).mean() < 1e-3  # a few pixels where the ground meets the sky, if any
    assert diff.mean() < 0.05


def _min_filters(renderer, model) -> list[int]:
    from OpenGL import GL

    renderer._gl_context.make_current()
    out = []
    for i in np.flatnonzero(model.tex_type == 0):  # the 2D textures (ground, object)
        GL.glBindTexture(GL.GL_TEXTURE_2D, int(renderer._mjr_context.texture[i]))
        out.append(int(GL.glGetTexParameteriv(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER)))
    return out


def test_only_the_fast_renderer_samples_the_nearest_mip_level_without_a_shadow_map():
    from OpenGL import GL

    scene = load_scene()
    veh = SimVehicle(scene, video_size=(160, 120), still_size=(160, 120))
    try:
        s = scene.start
        pose = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
        k = veh.video_intrinsics
        w = veh.world
        w.render(pose, k, fast=True)
        w.render(pose, k)
        fast, full = w._renderers[(160, 120, True)], w._renderers[(160, 120, False)]
        assert set(_min_filters(fast, w.model)) == {GL.GL_LINEAR_MIPMAP_NEAREST}
        assert set(_min_filters(full, w.model)) == {GL.GL_LINEAR_MIPMAP_LINEAR}  # MuJoCo's
        # a fast frame draws no shadows, so its context has no shadow map
        assert fast._mjr_context.shadowSize == 0 and full._mjr_context.shadowSize > 0
    finally:
        asyncio.run(veh.close())


def test_fast_frames_of_a_vehicle_use_the_bank_and_replay():
    scene = load_scene()

    async def frames() -> list[bytes]:
        veh = SimVehicle(scene, seed=4, video_size=(160, 120), still_size=(160, 120),
                         fast_frames=True)  # fmt: skip
        try:
            await veh.takeoff(2.0)
            return [(await veh.frame()).image.tobytes() for _ in range(2)]
        finally:
            await veh.close()

    camera._NOISE_BANKS.clear()
    first = asyncio.run(frames())
    assert 160 * 120 * 3 in camera._NOISE_BANKS  # the frames' noise came from the bank
    assert asyncio.run(frames()) == first

"""Renderer against the camera model: ball centres, principal point, visibility, occlusion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from orbitscan.core.frames import world_from_camera
from orbitscan.io.cameras import find_camera
from orbitscan.sim.scene import load_scene, parse_scene
from orbitscan.sim.world import SimWorld, look_at


@pytest.fixture(scope="module")
def world():
    w = SimWorld(load_scene(), offscreen_size=(320, 240), shadow_size=2048)
    yield w
    w.close()


def _mask_centres(
    world: SimWorld, geom_ids: np.ndarray | None
) -> dict[int, tuple[np.ndarray, int]]:
    assert geom_ids is not None  # rendered with segmentation=True
    out = {}
    for i, g in enumerate(world.marker_geom_ids):
        vv, uu = np.nonzero(geom_ids == g)
        if len(uu) >= 20:
            out[i] = (np.array([uu.mean(), vv.mean()]), len(uu))
    return out


K0 = find_camera("phantom4").intrinsics.scaled(320, 240)


@pytest.mark.parametrize(
    ("k", "pitch"),
    [
        (K0, None),
        (K0, -0.9),
        (dataclasses.replace(K0, cx=K0.cx + 17.0, cy=K0.cy - 11.0), None),  # off-centre
        (dataclasses.replace(K0, fx=K0.fx * 1.1), -0.7),  # non-square pixels
    ],
)
def test_projected_ball_centre_matches_render(world: SimWorld, k, pitch) -> None:
    s = world.scene.start
    t = world_from_camera(s.position_in_world, s.yaw + 0.15, pitch or s.gimbal_pitch)
    res = world.render(t, k, segmentation=True)
    centres = _mask_centres(world, res.geom_ids)
    assert len(centres) >= 3
    for i, (c, _n) in centres.items():
        # Off axis a sphere images as an ellipse whose centroid moves outwards; the balls here
        # are small, so the difference stays well below the tolerance.
        err = np.linalg.norm(res.truth.markers_uv[i] - c)
        assert err < 0.5, (i, err)


def test_start_view_truth(world: SimWorld) -> None:
    s = world.scene.start
    t = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
    res = world.render(t, K0)
    assert res.image.shape == (240, 320, 3) and res.image.dtype == np.uint8
    assert res.truth.markers_visible.sum() >= 6
    assert res.truth.object_visible_frac == 1.0
    np.testing.assert_allclose(res.truth.world_from_camera, t)
    # the image is not blank: ground texture has contrast
    assert res.image.std() > 15


def test_occluded_marker_is_not_visible(world: SimWorld) -> None:
    markers = world.scene.markers_in_world()
    c = world.scene.object_centre_in_world
    m = markers[0]
    away = (c[:2] - m[:2]) / np.linalg.norm(c[:2] - m[:2])
    eye = np.array([c[0] + away[0] * 3.0, c[1] + away[1] * 3.0, 0.6])
    t = look_at(eye, m)
    res = world.render(t, K0, segmentation=True)
    assert world.scene.object.height_m > 0.6
    assert not res.truth.markers_visible[0]
    assert 0 not in _mask_centres(world, res.geom_ids)
    # ... while from the opposite side it is
    eye2 = np.array([m[0] - away[0] * 2.0, m[1] - away[1] * 2.0, 1.5])
    res2 = world.render(look_at(eye2, m), K0)
    assert res2.truth.markers_visible[0]


def test_markers_behind_camera_are_not_visible(world: SimWorld) -> None:
    t = look_at([0.0, 0.0, 30.0], [0.0, 0.0, 60.0])  # looking at the sky
    res = world.render(t, K0)
    assert not res.truth.markers_visible.any()
    assert res.truth.object_visible_frac == 0.0


def test_depth_is_metric() -> None:
    scene = parse_scene(
        "[markers]\ncount = 0\n[object]\nkind = 'building'\nwidth_m = 4\nheight_m = 6\n"
    )
    with SimWorld(scene, offscreen_size=(64, 48), shadow_size=1024) as w:
        t = world_from_camera([0.0, 0.0, 20.0], 0.0, -math.pi / 2)  # nadir, 20 m up
        k = find_camera("phantom4").intrinsics.scaled(64, 48)
        res = w.render(t, k, depth=True)
        assert res.depth_m is not None
        # centre pixel sees the 6 m roof: 14 m away
        assert res.depth_m[24, 32] == pytest.approx(14.0, abs=0.05)
        # a corner pixel sees the ground: depth is along the optical axis, not the ray
        assert res.depth_m[0, 0] == pytest.approx(20.0, abs=0.05)


def test_distorted_intrinsics_are_refused(world: SimWorld) -> None:
    with pytest.raises(ValueError, match="pinhole"):
        world.render(np.eye(4), dataclasses.replace(K0, k1=-0.1))

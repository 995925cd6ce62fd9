"""`plan_marker_layout` and `choose_ball_colour`: the advice checked against the camera model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.core.markers.ball_colour import BALL_COLOURS, choose_ball_colour
from orbitscan.core.planning.markers import MarkerLayoutParams, plan_marker_layout
from orbitscan.core.planning.orbit import OrbitParams

CAMERA = CameraIntrinsics.from_sensor(
    sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=640, height_px=480
)


def _seen(cam: CameraIntrinsics, pos, yaw, pitch, balls_xy, radius_m, obstacle_r):  # type: ignore[no-untyped-def]
    """Whole balls in one view, projected point by point (the test's own projection): every
    point of the ball's silhouette circle in the frame, the sight line clear of the object."""
    cam_from_world = np.linalg.inv(world_from_camera(pos, yaw, pitch))
    n = 0
    for x, y in balls_xy:
        c = np.array([x, y, radius_m])
        p = cam_from_world[:3, :3] @ c + cam_from_world[:3, 3]
        if p[2] <= radius_m:
            continue
        # the sphere's silhouette: points on it perpendicular to the line of sight
        d = p / np.linalg.norm(p)
        e1 = np.cross(d, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        t = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        rim = p + radius_m * (np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2))
        uv = cam.project(rim)
        inside = (
            np.isfinite(uv).all()
            and (uv[:, 0] >= -0.5).all()
            and (uv[:, 0] <= cam.width_px - 0.5).all()
            and (uv[:, 1] >= -0.5).all()
            and (uv[:, 1] <= cam.height_px - 0.5).all()
        )
        # sight line against the object's disc (centre 0, 0)
        a, b = np.asarray(pos[:2], float), np.array([x, y])
        s = np.clip(np.dot(-a, b - a) / np.dot(b - a, b - a), 0, 1)
        clear = np.linalg.norm(a + s * (b - a)) > obstacle_r
        n += int(inside and clear)
    return n


@pytest.mark.parametrize(
    ("radius", "standoff", "height", "pitch_deg"),
    [(1.0, 3.0, 3.0, -35.0), (2.0, 4.0, 5.0, -45.0), (0.5, 2.5, 2.5, -30.0)],
)
def test_counts_agree_with_projecting_the_layout(radius, standoff, height, pitch_deg) -> None:  # type: ignore[no-untyped-def]
    params = MarkerLayoutParams(height_m=height, gimbal_pitch=math.radians(pitch_deg))
    orbit = OrbitParams(object_radius_m=radius, standoff_m=standoff)
    lay = plan_marker_layout(CAMERA, orbit, params)
    assert lay.feasible, lay.reason
    assert lay.count >= 3 and lay.balls_xy.shape == (lay.count, 2)
    r = lay.diameter_m / 2
    seen = [
        _seen(CAMERA, p, y, params.gimbal_pitch, lay.balls_xy, r, radius)
        for p, y in zip(lay.views_xyz, lay.views_yaw, strict=True)
    ]
    # the rim test is a little stricter than the disc's bounding circle: at most one ball apart
    assert np.abs(np.array(seen) - lay.visible).max() <= 1
    assert min(seen) >= params.min_visible  # the seed's two, from the test's own projection
    assert lay.min_visible >= params.min_visible + params.spare and lay.margin >= params.spare
    # balls stay outside the object and the diameter meets the floor in the farthest view
    assert (np.hypot(lay.balls_xy[:, 0], lay.balls_xy[:, 1]) > radius).all()
    assert lay.radius_px[0] >= params.reliable_min_px - 1e-6
    assert lay.diameter_range_m[0] <= lay.diameter_m <= lay.diameter_range_m[1]
    # the smallest diameter meeting the floor, rounded up to whole centimetres
    assert lay.diameter_m == pytest.approx(math.ceil(lay.diameter_range_m[0] / 0.01 - 1e-9) * 0.01)


def test_fewer_balls_would_leave_a_view_short() -> None:
    params = MarkerLayoutParams(height_m=3.0, gimbal_pitch=math.radians(-35.0), spare=0)
    orbit = OrbitParams(object_radius_m=4.0, standoff_m=3.0)
    lay = plan_marker_layout(CAMERA, orbit, params)
    assert lay.feasible and lay.count > 3
    from shapely.geometry import Point

    from orbitscan.core.planning.markers import _along, visible_balls

    fewer = _along(lay.balls_xy, lay.count - 1)  # the same ring with one ball less
    obstacle = Point(0.0, 0.0).buffer(4.0, 64)
    worst = min(
        int(
            visible_balls(
                CAMERA,
                world_from_camera(p, y, params.gimbal_pitch),
                fewer,
                lay.diameter_m / 2,
                obstacle,
            )[0].sum()
        )
        for p, y in zip(lay.views_xyz, lay.views_yaw, strict=True)
    )
    assert worst < params.min_visible


def test_pitch_that_sees_no_ground_is_refused() -> None:
    with pytest.raises(ValueError, match="sees no ground"):
        plan_marker_layout(
            CAMERA,
            OrbitParams(object_radius_m=1.0, standoff_m=3.0),
            MarkerLayoutParams(height_m=3.0, gimbal_pitch=math.radians(-1.0), aim_row_fraction=0.3),
        )
    with pytest.raises(ValueError, match="gimbal_pitch"):
        MarkerLayoutParams(height_m=3.0, gimbal_pitch=0.5)


def _ground(base_rgb, spread, seed):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    img = np.asarray(base_rgb, float) + rng.normal(0, spread, (120, 160, 3))
    img += rng.normal(0, spread, (120, 160, 1))  # brightness texture
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize(
    ("name", "ground", "not_best"),
    [
        ("grass", (70, 120, 45), {"green", "yellow"}),
        ("sand", (194, 170, 120), {"orange", "yellow"}),
        ("asphalt", (80, 82, 85), set()),
        ("red clay", (160, 70, 50), {"red", "orange", "magenta"}),
    ],
)
def test_colour_choice_stands_away_from_the_ground(name, ground, not_best) -> None:  # type: ignore[no-untyped-def]
    choice = choose_ball_colour(_ground(ground, 8.0, 1))
    assert choice.best.name not in not_best, (name, choice.scores)
    assert choice.best.margin_deg == max(s.margin_deg for s in choice.scores)
    assert choice.best.margin_deg > choice.hue_tol_deg  # outside the detector's tolerance
    assert {s.name for s in choice.scores} == set(BALL_COLOURS)
    # a colour in the ground's own hue scores worst or near it
    if name == "grass":
        green = next(s for s in choice.scores if s.name == "green")
        assert green.margin_deg < 25 and green.ground_fraction > 0


def test_colour_choice_bad_input() -> None:
    with pytest.raises(ValueError, match="RGB uint8"):
        choose_ball_colour(np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="too grey"):
        choose_ball_colour(np.zeros((10, 10, 3), np.uint8), {"grey": (120, 120, 120)})

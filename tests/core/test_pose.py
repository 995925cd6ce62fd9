"""Camera pose from points, lines and image pairs, against poses known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera, yaw_from_heading_deg
from orbitscan.core.pose import (
    LinePoseParams,
    PointPoseParams,
    camera_attitude_deg,
    estimate_pose_from_lines,
    estimate_pose_from_points,
    relative_attitude_deg,
    rotation_angle_deg,
)
from orbitscan.io.cameras import find_camera

K = find_camera("phantom4").intrinsics  # 4000 x 3000, fx 2340 px


def _pose(rng: np.random.Generator) -> np.ndarray:
    """A drone camera 20-30 m from a 16 m scene, heading, pitch and roll varied."""
    heading = rng.uniform(0.0, 360.0)
    yaw = yaw_from_heading_deg(heading)
    back = np.array([-math.cos(yaw), -math.sin(yaw), 0.0]) * rng.uniform(20.0, 30.0)
    pitch = -rng.uniform(0.35, 0.8)
    centre = back + np.array([0.0, 0.0, -np.linalg.norm(back) * math.tan(pitch)])
    return world_from_camera(centre, yaw, pitch, gimbal_roll=rng.uniform(-0.4, 0.4))


def _points(rng, pose, n, *, planar=False, noise_px=0.5, outliers=0, k=K):
    pts = rng.uniform([-8, -8, 0], [8, 8, 0 if planar else 8], (n, 3))
    uv = k.project(transform_points(np.linalg.inv(pose), pts))
    uv += rng.normal(0.0, noise_px, uv.shape)
    uv[:outliers] = rng.uniform([0, 0], [k.width_px, k.height_px], (outliers, 2))
    return pts, uv


def _lines(rng, pose, n, *, planar=False, noise_px=0.5, outliers=0, k=K):
    """World lines and two image points on each image line, not the projections of the world
    points: picked anywhere along the imaged segment."""
    ends = rng.uniform([-8, -8, 0], [8, 8, 0 if planar else 8], (n, 2, 3))
    cam = transform_points(np.linalg.inv(pose), ends.reshape(-1, 3)).reshape(n, 2, 3)
    s = np.stack([rng.uniform(-0.2, 0.3, n), rng.uniform(0.7, 1.2, n)], axis=1)
    on_line = cam[:, :1] + s[:, :, None] * (cam[:, 1:] - cam[:, :1])
    uv = k.project(on_line.reshape(-1, 3)).reshape(n, 2, 2)
    uv += rng.normal(0.0, noise_px, uv.shape)
    uv[:outliers] = rng.uniform([0, 0], [k.width_px, k.height_px], (outliers, 2, 2))
    return ends, uv


def _errors(est, pose) -> tuple[float, float]:
    """Rotation error (deg) and position error (% of the distance to the scene centre)."""
    rot = rotation_angle_deg(est.world_from_camera[:3, :3].T @ pose[:3, :3])
    pos = np.linalg.norm(est.world_from_camera[:3, 3] - pose[:3, 3])
    return rot, 100.0 * pos / np.linalg.norm(pose[:3, 3])


def test_attitude_round_trips_world_from_camera() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        h, p, r = rng.uniform(0, 360), rng.uniform(-89, 89), rng.uniform(-60, 60)
        t = world_from_camera(
            [0, 0, 0], yaw_from_heading_deg(h), math.radians(p), gimbal_roll=math.radians(r)
        )
        got = camera_attitude_deg(t)
        assert abs((got[0] - h + 180) % 360 - 180) < 1e-9
        assert got[1] == pytest.approx(p, abs=1e-9)
        assert got[2] == pytest.approx(r, abs=1e-9)
    # nadir: heading is the direction the top of the image faces... the optical axis is down
    nadir = world_from_camera([0, 0, 50], yaw_from_heading_deg(30.0), -math.pi / 2)
    assert camera_attitude_deg(nadir)[:2] == pytest.approx((30.0, -90.0), abs=1e-6)


def test_relative_attitude_of_a_camera_turned_right_and_up() -> None:
    a = world_from_camera([0, 0, 0], yaw_from_heading_deg(200.0), math.radians(-40))
    b = world_from_camera([1, 0, 0], yaw_from_heading_deg(215.0), math.radians(-40))
    heading, pitch, roll = relative_attitude_deg(np.linalg.inv(a) @ b)
    # a pure turn about the world vertical, seen from a camera pitched down: heading and roll
    assert rotation_angle_deg(np.linalg.inv(a) @ b) == pytest.approx(15.0)
    assert heading > 10.0 and abs(pitch) < 1.0 and abs(roll) > 1.0


@pytest.mark.parametrize("planar", [False, True])
def test_points_recover_pose_with_noise_and_outliers(planar: bool) -> None:
    rng = np.random.default_rng(11 + planar)
    for _ in range(10):
        pose = _pose(rng)
        pts, uv = _points(rng, pose, 40, planar=planar, outliers=4)
        est = estimate_pose_from_points(pts, uv, K)
        assert est, getattr(est, "reason", "")
        rot, pos = _errors(est, pose)
        assert rot < 0.1 and pos < 0.3, (rot, pos)
        assert not est.inlier_mask[:4].any() and est.inlier_mask[4:].all()
        assert est.inliers == 36 and 0.2 < est.reprojection_rms_px < 1.0
        assert est.height_m == pytest.approx(pose[2, 3], rel=3e-3)
        assert est.heading_deg == pytest.approx(camera_attitude_deg(pose)[0], abs=0.1)


def test_points_failures_name_the_problem() -> None:
    pose = _pose(np.random.default_rng(0))
    pts, uv = _points(np.random.default_rng(1), pose, 10, noise_px=0.0)
    assert not estimate_pose_from_points(pts[:3], uv[:3], K)
    line = np.outer(np.linspace(0, 1, 6), [1.0, 2.0, 0.5])
    got = estimate_pose_from_points(line, uv[:6], K)
    assert not got and "degenerate" in got.reason
    with pytest.raises(ValueError, match="not finite"):
        estimate_pose_from_points(np.where(pts == pts[0, 0], np.nan, pts), uv, K)
    with pytest.raises(ValueError, match="threshold"):
        PointPoseParams(ransac_threshold_px=0.0)


@pytest.mark.parametrize("planar", [False, True])
def test_lines_recover_pose_with_noise_and_outliers(planar: bool) -> None:
    rng = np.random.default_rng(21 + planar)
    for _ in range(6):
        pose = _pose(rng)
        ends, uv = _lines(rng, pose, 30, planar=planar, outliers=3)
        est = estimate_pose_from_lines(ends, uv, K)
        assert est, getattr(est, "reason", "")
        rot, pos = _errors(est, pose)
        assert rot < 0.2 and pos < 0.5, (rot, pos)
        assert not est.inlier_mask[:3].any() and est.inliers == 27
        assert est.method == "lines" and est.reprojection_rms_px < 1.5


def test_lines_agree_with_points_on_the_same_scene() -> None:
    """Lines through pairs of the scene's points give the pose PnP gives from the points."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        pose = _pose(rng)
        pts, uv = _points(rng, pose, 40)
        by_points = estimate_pose_from_points(pts, uv, K)
        pairs = rng.permutation(40).reshape(20, 2)
        by_lines = estimate_pose_from_lines(pts[pairs], uv[pairs], K)
        assert by_points and by_lines
        assert (
            rotation_angle_deg(
                by_points.world_from_camera[:3, :3].T @ by_lines.world_from_camera[:3, :3]
            )
            < 0.15
        )
        gap = np.linalg.norm(by_points.position_in_world - by_lines.position_in_world)
        assert gap < 0.004 * np.linalg.norm(pose[:3, 3])


@pytest.mark.parametrize("n", [4, 5, 6])
def test_few_lines_without_noise_are_exact(n: int) -> None:
    """Below the RANSAC size the seed's iteration starts from many rotations."""
    rng = np.random.default_rng(40 + n)
    pose = _pose(rng)
    ends, uv = _lines(rng, pose, n, noise_px=0.0)
    est = estimate_pose_from_lines(ends, uv, K)
    assert est and _errors(est, pose)[0] < 1e-4


def test_line_failures_name_the_problem() -> None:
    rng = np.random.default_rng(2)
    pose = _pose(rng)
    ends, uv = _lines(rng, pose, 8, noise_px=0.0)
    got = estimate_pose_from_lines(ends[:2], uv[:2], K)
    assert not got and got.reason.startswith("too few lines")
    same = uv.copy()
    same[3, 1] = same[3, 0]
    got = estimate_pose_from_lines(ends, same, K)
    assert not got and "line 3" in got.reason and "coincide" in got.reason
    # every image line through one pixel: the distance along the ray is free
    star = uv.copy()
    star[:, 0] = [2000.0, 1500.0]
    got = estimate_pose_from_lines(ends, star, K)
    assert not got and "degenerate" in got.reason
    with pytest.raises(ValueError, match="shape"):
        estimate_pose_from_lines(ends[:, 0], uv, K)
    with pytest.raises(ValueError, match="inlier_threshold_px"):
        LinePoseParams(inlier_threshold_px=-1.0)


def test_distorted_lens_is_undistorted_before_the_pose() -> None:
    k = CameraIntrinsics(
        fx=1000.0,
        fy=1000.0,
        cx=640.0,
        cy=480.0,
        width_px=1280,
        height_px=960,
        k1=-0.12,
        k2=0.03,
        p1=1e-3,
        p2=-5e-4,
    )
    rng = np.random.default_rng(8)
    pose = _pose(rng)
    pts, uv = _points(rng, pose, 30, noise_px=0.0, k=k)
    est = estimate_pose_from_points(pts, uv, k)
    assert est and _errors(est, pose)[0] < 1e-4
    ends = pts[rng.permutation(30).reshape(15, 2)]
    est = estimate_pose_from_lines(
        ends,
        k.project(transform_points(np.linalg.inv(pose), ends.reshape(-1, 3))).reshape(15, 2, 2),
        k,
    )
    assert est and _errors(est, pose)[0] < 1e-4


# --- relative pose on a rendered pair ---------------------------------------------------------


@pytest.fixture(scope="module")
def rendered_pair():
    """Two 640x480 views of the shipped building scene 15 deg apart around it, rendered."""
    from orbitscan.sim.scene import load_scene
    from orbitscan.sim.world import SimWorld, look_at

    target = np.array([0.0, 0.0, 2.0])

    def eye(bearing_deg: float) -> np.ndarray:
        b, e = math.radians(bearing_deg), math.radians(25.0)
        return target + 20.0 * np.array(
            [math.sin(b) * math.cos(e), -math.cos(b) * math.cos(e), math.sin(e)]
        )

    k = K.scaled(640, 480)
    a, b = look_at(eye(0.0), target), look_at(eye(15.0), target)
    with SimWorld(load_scene("building"), offscreen_size=(640, 480), shadow_size=2048) as world:
        images = [world.render(t, k, truth=False).image for t in (a, b)]
    return images, np.linalg.inv(a) @ b, k


def test_relative_pose_recovers_rotation_and_translation_direction(rendered_pair) -> None:
    from orbitscan.core.pose import RelativePoseParams, estimate_relative_pose

    (img_a, img_b), a_from_b, k = rendered_pair
    truth_dir = a_from_b[:3, 3] / np.linalg.norm(a_from_b[:3, 3])
    for refine in ("sampson", "seed"):
        est = estimate_relative_pose(img_a, img_b, k, RelativePoseParams(refine=refine))
        assert est, getattr(est, "reason", "")
        err = rotation_angle_deg(est.a_from_b[:3, :3].T @ a_from_b[:3, :3])
        assert err < 0.1, (refine, err)
        assert math.degrees(math.acos(min(1.0, truth_dir @ est.translation_dir))) < 0.5
        assert est.rotation_deg == pytest.approx(15.0, abs=0.1)
        want = relative_attitude_deg(a_from_b)
        assert (est.heading_deg, est.pitch_deg, est.roll_deg) == pytest.approx(want, abs=0.1)
        assert est.inliers > 100 and est.epipolar_rms_px < 0.5


def test_relative_pose_refuses_a_pure_rotation_and_bad_sizes(rendered_pair) -> None:
    from orbitscan.core.pose import estimate_relative_pose, relative_pose_from_matches

    (img_a, _), _, k = rendered_pair
    # the same view: every ray meets its partner at 0 deg, no translation can be recovered
    same = estimate_relative_pose(img_a, img_a, k)
    assert not same and "degenerate" in same.reason
    assert not relative_pose_from_matches(np.zeros((3, 2)), np.zeros((3, 2)), k)
    with pytest.raises(ValueError, match="640x480"):
        estimate_relative_pose(img_a[:200], img_a[:200], k)


def test_relative_pose_of_matches_on_one_plane_is_never_the_wrong_pose() -> None:
    """Ground-only matches fit two relative poses unless cheirality tells them apart: the
    estimate is the true one or a refusal naming the plane, never the other pose."""
    from orbitscan.core.pose import relative_pose_from_matches

    rng = np.random.default_rng(9)
    k = K.scaled(1280, 960)
    a = world_from_camera([0.0, -20.0, 12.0], math.pi / 2, -0.6)
    b = world_from_camera([4.0, -18.0, 14.0], math.pi / 2 + 0.2, -0.75)
    ground = np.column_stack([rng.uniform(-10, 10, (400, 2)), np.zeros(400)])
    uv_a = k.project(transform_points(np.linalg.inv(a), ground)) + rng.normal(0, 0.3, (400, 2))
    uv_b = k.project(transform_points(np.linalg.inv(b), ground)) + rng.normal(0, 0.3, (400, 2))
    seen = k.in_image(uv_a) & k.in_image(uv_b)
    got = relative_pose_from_matches(uv_a[seen], uv_b[seen], k)
    truth = (np.linalg.inv(a) @ b)[:3, :3]
    if got:
        assert rotation_angle_deg(got.a_from_b[:3, :3].T @ truth) < 0.2
    else:
        assert "one plane" in got.reason
    # the same views of a scene with relief are fine
    relief = np.column_stack([ground[:, :2], rng.uniform(0, 6, 400)])
    uv_a = k.project(transform_points(np.linalg.inv(a), relief)) + rng.normal(0, 0.3, (400, 2))
    uv_b = k.project(transform_points(np.linalg.inv(b), relief)) + rng.normal(0, 0.3, (400, 2))
    seen = k.in_image(uv_a) & k.in_image(uv_b)
    got = relative_pose_from_matches(uv_a[seen], uv_b[seen], k)
    assert got and rotation_angle_deg(got.a_from_b[:3, :3].T @ (np.linalg.inv(a) @ b)[:3, :3]) < 0.1

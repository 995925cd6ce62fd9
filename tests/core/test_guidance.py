"""Guidance estimators on synthetic marker layouts with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.guidance.circle import fit_circle
from orbitscan.core.guidance.geometry import ViewGeometry, ground_points
from orbitscan.core.guidance.results import EstimationFailure
from orbitscan.core.guidance.segment import estimate_alpha, estimate_yt, yaw_correction
from orbitscan.core.guidance.tangent import distance_gain_m_per_px, tangent_alpha
from orbitscan.core.guidance.trajectory import GuidanceParams, estimate_trajectory

K = CameraIntrinsics.from_sensor(
    sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=640, height_px=480
)
RING_R = 2.5
MARKER_R = 0.1


def ring(n: int = 8, phase: float = 0.0, a: float = RING_R, b: float = RING_R) -> np.ndarray:
    ang = phase + (np.arange(n) + 0.5) * 2 * math.pi / n - math.pi / 2
    return np.c_[a * np.cos(ang), b * np.sin(ang), np.full(n, MARKER_R)]


def view(
    markers: np.ndarray, pos: tuple[float, float, float], yaw: float, pitch: float
) -> np.ndarray:
    pose = world_from_camera(pos, yaw, pitch)
    pc = transform_points(np.linalg.inv(pose), markers)
    uv = K.project(pc)
    keep = K.in_image(uv) & (pc[:, 2] > 0)
    return uv[keep]


def geom(h: float = 4.0, pitch: float = math.radians(-34)) -> ViewGeometry:
    return ViewGeometry(intrinsics=K, height_m=h, gimbal_pitch=pitch, marker_radius_m=MARKER_R)


def test_alpha_sign_follows_the_paper():
    # yawed clockwise (to the right) of the correct attitude: the line rises -> alpha > 0 (CCW)
    m = ring()
    pitch = math.radians(-34)
    uv_cw = view(m, (0, -4.5, 4), math.pi / 2 - math.radians(5), pitch)
    uv_ccw = view(m, (0, -4.5, 4), math.pi / 2 + math.radians(5), pitch)
    a_cw, a_ccw = estimate_alpha(uv_cw, K), estimate_alpha(uv_ccw, K)
    assert a_cw and a_ccw
    assert a_cw.alpha > 0 > a_ccw.alpha
    assert a_cw.alpha == pytest.approx(-a_ccw.alpha, abs=1e-9)
    centred = estimate_alpha(view(m, (0, -4.5, 4), math.pi / 2, pitch), K)
    assert centred and abs(centred.alpha) < 1e-9


def test_alpha_size_on_a_drawn_segment():
    est = estimate_alpha([[100.0, 300.0], [500.0, 300.0 - 400 * math.tan(0.1)]], K)
    assert est and est.alpha == pytest.approx(0.1)
    assert yaw_correction(est.alpha, alpha_min=math.radians(2), k_p=0.8) == pytest.approx(0.08)


def test_alpha_and_yt_fail_with_a_reason():
    one = estimate_alpha([[10.0, 10.0]], K)
    assert not one and isinstance(one, EstimationFailure) and "need at least 2" in one.reason
    same_side = estimate_yt([[10.0, 400.0], [100.0, 420.0]], K)
    assert not same_side and "right" in same_side.reason


def test_yt_moves_down_when_nearer_and_gain_matches_geometry():
    m = ring()
    pitch = math.radians(-34)
    far = estimate_yt(view(m, (0, -4.6, 4), math.pi / 2, pitch), K)
    near = estimate_yt(view(m, (0, -4.4, 4), math.pi / 2, pitch), K)
    assert far and near and near.y_t > far.y_t
    # k_S predicts the 0.2 m step from the row change
    k_s = distance_gain_m_per_px(geom(), (far.y_t + near.y_t) / 2)
    assert k_s * (near.y_t - far.y_t) == pytest.approx(0.2, rel=0.05)


@settings(max_examples=40, deadline=None)
@given(
    dyaw=st.floats(-0.15, 0.15),
    dist=st.floats(1.6, 2.4),
    phase=st.floats(-0.3, 0.3),
)
def test_metric_estimate_on_a_circle(dyaw: float, dist: float, phase: float):
    m = ring(12, phase)
    r = RING_R + dist
    pos = (0.0, -r, 4.0)
    uv = view(m, pos, math.pi / 2 + dyaw, math.radians(-34))
    est = estimate_trajectory(uv, geom(), target_distance_m=2.0)
    assert est, getattr(est, "reason", "")
    assert est.model == "circle"
    # the axis crosses the circle where the heading error is the angle to the inward normal
    # (ground truth by construction: intersect the ray from the camera with the ring)
    d = np.array([math.cos(math.pi / 2 + dyaw), math.sin(math.pi / 2 + dyaw)])
    p = np.array(pos[:2])
    bq = 2 * p @ d
    cq = p @ p - RING_R**2
    t = (-bq - math.sqrt(bq * bq - 4 * cq)) / 2
    hit = p + t * d
    inward = -hit / np.linalg.norm(hit)
    want = math.atan2(d[0] * inward[1] - d[1] * inward[0], d @ inward)
    assert est.distance_m == pytest.approx(t, abs=0.01)
    assert est.heading_error == pytest.approx(want, abs=math.radians(0.3))
    assert est.distance_error_m == pytest.approx(t - 2.0, abs=0.01)
    assert 0 < est.distance_sigma_m < 0.1 and 0 < est.heading_sigma < 0.05


def test_metric_estimate_rejects_one_false_marker():
    m = ring(12)
    pitch = math.radians(-34)
    pos = (0.0, -4.5, 4.0)
    uv = view(m, pos, math.pi / 2, pitch)
    clean = estimate_trajectory(uv, geom())
    assert clean and not clean.rejected
    # red things on the ground just outside the ring (on the hull) and inside it (not on it)
    for xy, on_hull in (((0.5, -2.75), True), ((-1.0, -2.6), True), ((0.8, -1.5), False)):
        fake = view(np.array([[*xy, MARKER_R]]), pos, math.pi / 2, pitch)
        assert len(fake) == 1
        est = estimate_trajectory(np.vstack([uv, fake]), geom())
        assert est
        assert est.rejected == ((len(uv),) if on_hull else ())
        assert est.distance_m == pytest.approx(clean.distance_m, abs=0.02)
        assert est.heading_error == pytest.approx(clean.heading_error, abs=math.radians(0.5))


def test_leave_one_out_keeps_a_ball_the_fit_without_it_encloses():
    # a simulated frame of the 8-ball ellipse (2.5 x 1.9 m) with the near-left ball missed by
    # the detector: the fit without the nearest ball (right of the axis) is smoother, but
    # bulges past it towards the camera (distance 2.00 m; the true crossing is 2.47 m away)
    uv = np.array(
        [
            [387.75, 234.95],
            [206.27, 239.17],
            [471.04, 284.96],
            [152.08, 291.15],
            [466.89, 368.25],
            [344.54, 407.73],
        ]
    )
    g = geom()
    kept = estimate_trajectory(uv, g)
    assert kept and kept.rejected == ()
    assert kept.distance_m == pytest.approx(2.47, abs=0.1)
    dropped = estimate_trajectory(uv, g, params=GuidanceParams(keep_inside=False))
    assert dropped and dropped.rejected == (5,) and dropped.distance_m < 2.1


def test_metric_estimate_failures():
    assert not estimate_trajectory(np.empty((0, 2)), geom())
    above = estimate_trajectory([[100.0, 5.0], [500.0, 5.0]], geom(pitch=-0.05))
    assert not above and "ground" in above.reason
    with pytest.raises(ValueError, match="gimbal_pitch"):
        ViewGeometry(intrinsics=K, height_m=4, gimbal_pitch=0.3)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        estimate_trajectory(np.zeros((3, 3)), geom())


def test_ground_points_round_trip():
    pts = np.array([[3.0, 1.0, MARKER_R], [5.0, -2.0, MARKER_R]])
    uv = view(pts, (0, 0, 4), 0.0, -0.6)
    back = ground_points(
        uv, ViewGeometry(intrinsics=K, height_m=4, gimbal_pitch=-0.6, marker_radius_m=MARKER_R)
    )
    np.testing.assert_allclose(back, pts[:, :2], atol=1e-9)


def test_tangent_alpha_has_the_papers_sign():
    m = ring(12)
    pitch = math.radians(-34)
    uv = view(m, (0, -4.5, 4), math.pi / 2 - 0.08, pitch)
    est = estimate_trajectory(uv, geom())
    seg = estimate_alpha(uv, K)
    assert est and seg
    assert tangent_alpha(est, geom()) > 0 and seg.alpha > 0


def test_fit_circle_needs_three_points():
    with pytest.raises(ValueError, match="at least 3"):
        fit_circle([[0, 0], [1, 1]])


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    dx=st.floats(-0.4, 0.4),
    dy=st.floats(-0.4, 0.4),
    dyaw=st.floats(-0.1, 0.1),
    yaw_err=st.floats(-0.08, 0.08),
)
def test_motion_moves_the_estimate_to_the_pose_after_it(dx, dy, dyaw, yaw_err):
    # the estimate of one frame, moved by the vehicle's own motion since it, is the estimate
    # the frame taken after that motion gives (latency compensation)
    markers = ring(12)
    yaw_a = math.pi / 2 + yaw_err
    pos_a = np.array([0.0, -4.5])
    c, s = math.cos(yaw_a), math.sin(yaw_a)
    pos_b = pos_a + np.array([c * dx - s * dy, s * dx + c * dy])  # dx forward, dy left
    g = geom()
    uv_a = view(markers, (*pos_a, 4.0), yaw_a, math.radians(-34))
    uv_b = view(markers, (*pos_b, 4.0), yaw_a + dyaw, math.radians(-34))
    moved = estimate_trajectory(uv_a, g, motion=(dx, dy, dyaw))
    after = estimate_trajectory(uv_b, g)
    assert not isinstance(moved, EstimationFailure) and not isinstance(after, EstimationFailure)
    assert moved.heading_error == pytest.approx(after.heading_error, abs=math.radians(0.05))
    assert moved.distance_m == pytest.approx(after.distance_m, abs=0.005)
    still = estimate_trajectory(uv_a, g, motion=(0.0, 0.0, 0.0))
    assert still.heading_error == pytest.approx(estimate_trajectory(uv_a, g).heading_error)

"""Moving-target tracking, pure parts: route kinematics, eq. 6-1 segmentation on tracks with
known turns, the CTRV filter on a known track, the gimbal law on a synthetic target, the
colour detector on drawn cars."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.core.tracking import (
    Arc,
    ColourTargetDetector,
    DetectionFailure,
    DetectionHint,
    DriveRoute,
    GimbalLawParams,
    GimbalLawState,
    SegmentationParams,
    Straight,
    init_filter,
    latest_motion,
    predict_filter,
    predict_target,
    route_state,
    segment_track,
    step_gimbal_law,
    turning_angles,
    update_filter,
)
from orbitscan.core.tracking.follow import FollowParams, follow_velocity, smooth_velocity
from orbitscan.core.tracking.geometry import centre_error_stats, ground_point_from_pixel
from orbitscan.core.tracking.route import sample_route


def _route(turn: float = math.pi / 2, radius: float = 10.0) -> DriveRoute:
    return DriveRoute(
        start_in_world=(0.0, 0.0),
        heading=0.0,
        start_speed_m_s=10.0,
        legs=(
            Straight(length_m=50.0, speed_m_s=10.0),
            Arc(turn=turn, radius_m=radius, speed_m_s=10.0),
            Straight(length_m=50.0, speed_m_s=10.0),
        ),
    )


# --- route ------------------------------------------------------------------------------
def test_route_corner_and_end_are_where_the_geometry_says():
    r = _route()
    corner = route_state(r, 5.0)  # 50 m at 10 m/s: the turn starts
    assert np.allclose(corner.position_in_world, [50.0, 0.0], atol=1e-9)
    end = route_state(r, r.duration_s + 1.0)
    assert np.allclose(end.position_in_world, [60.0, 60.0], atol=1e-9)  # left turn r=10
    assert end.heading == pytest.approx(math.pi / 2)
    assert end.speed_m_s == 0.0
    mid = route_state(r, 5.0 + (math.pi / 4 * 10.0) / 10.0)
    assert mid.yaw_rate == pytest.approx(1.0)  # v / r
    assert mid.heading == pytest.approx(math.pi / 4)


def test_route_speed_change_at_the_acceleration():
    r = DriveRoute(
        start_in_world=(0.0, 0.0),
        heading=0.0,
        start_speed_m_s=5.0,
        accel_m_s2=2.0,
        legs=(Straight(length_m=200.0, speed_m_s=15.0),),
    )
    assert route_state(r, 2.5).speed_m_s == pytest.approx(10.0)
    assert route_state(r, 6.0).speed_m_s == pytest.approx(15.0)
    # 5 s of acceleration covers 50 m, the remaining 150 m take 10 s
    assert r.duration_s == pytest.approx(15.0)
    p = sample_route(r, 0.5)
    assert np.all(np.diff(p[:, 0]) > 0)


@pytest.mark.parametrize("bad", [{"length_m": 0.0}, {"length_m": math.nan}, {"speed_m_s": 0.0}])
def test_route_legs_refuse_bad_numbers(bad):
    kw = {"length_m": 10.0, "speed_m_s": 5.0} | bad
    with pytest.raises(ValueError):
        Straight(**kw)


# --- segmentation (eq. 6-1) -------------------------------------------------------------
@pytest.mark.parametrize("turn", [math.pi / 2, -math.pi / 2, math.pi])
def test_segmentation_finds_the_known_turn(turn):
    r = _route(turn=turn, radius=8.0)
    pts = sample_route(r, 0.1)
    segs = segment_track(pts)
    kinds = [s.kind for s in segs]
    assert kinds == ["straight", "turn", "straight"]
    t_turn_start = 5.0
    t_turn_end = 5.0 + abs(turn) * 8.0 / 10.0
    s = segs[1]
    # the turn is found within one spacing (3 m = 0.3 s) of where it is
    assert s.start * 0.1 == pytest.approx(t_turn_start, abs=0.35)
    assert s.end * 0.1 == pytest.approx(t_turn_end, abs=0.35)
    assert s.turn == pytest.approx(turn, abs=math.radians(10))


def test_turning_angle_is_eq_6_1_on_a_circle():
    # on a circle of radius R with neighbours d away, the angle between the chords is d / R
    th = np.linspace(0, math.pi, 2000)
    pts = np.column_stack([20 * np.cos(th), 20 * np.sin(th)])
    a = turning_angles(pts, SegmentationParams(spacing_m=3.0))
    mid = a[1000]
    assert mid == pytest.approx(2 * math.asin(3.0 / 40.0), rel=0.02)  # left turn: positive


def test_segmentation_of_a_noisy_straight_stays_straight():
    rng = np.random.default_rng(3)
    x = np.linspace(0, 80, 400)
    pts = np.column_stack([x, rng.normal(0, 0.05, x.size)])
    assert [s.kind for s in segment_track(pts)] == ["straight"]
    kind, _ = latest_motion(pts)
    assert kind == "straight"


def test_latest_motion_sees_a_turn_in_progress():
    pts = sample_route(_route(radius=8.0), 0.1)
    i = int((5.0 + 0.8) / 0.1)  # 0.8 s into the turn
    kind, angle = latest_motion(pts[: i + 1])
    assert kind == "turn" and angle > 0


# --- CTRV filter --------------------------------------------------------------------------
def _run_filter(route: DriveRoute, noise_m: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    dt = 1 / 15
    ts = np.arange(0.0, route.duration_s, dt)
    truth = [route_state(route, float(t)) for t in ts]
    z = [s.position_in_world + rng.normal(0, noise_m, 2) for s in truth]
    est = init_filter(0.0, z[0], noise_m, heading=0.0)
    est.mean[2] = 10.0
    history = []
    errs = []
    for t, s, zi in zip(ts[1:], truth[1:], z[1:], strict=True):
        est = predict_filter(est, float(t))
        est, _ok = update_filter(est, zi, noise_m)
        history.append(est.mean[:2].copy())
        kind, _ = latest_motion(np.array(history[-45:]))
        est = type(est)(
            t_s=est.t_s, mean=est.mean, cov=est.cov, updates=est.updates, turning=kind == "turn"
        )
        errs.append((float(np.linalg.norm(est.mean[:2] - s.position_in_world)), s, est))
    return errs


def test_filter_follows_a_known_ctrv_track():
    errs = _run_filter(_route(radius=12.0), noise_m=0.3)
    pos = np.array([e for e, _, _ in errs[30:]])
    assert np.sqrt(np.mean(pos**2)) < 0.3  # under the measurement noise
    # in the turn (after it has been picked up) the turn rate is estimated
    in_turn = [(s, est) for _, s, est in errs if s.leg == 1 and s.t_s > 5.8]
    rates = np.array([est.mean[4] for _, est in in_turn])
    assert np.median(rates) == pytest.approx(10.0 / 12.0, rel=0.2)
    # on the last straight the speed is the route's
    last = [est for _, s, est in errs if s.leg == 2]
    assert last[-1].mean[2] == pytest.approx(10.0, abs=0.5)


def test_prediction_over_the_latency_uses_the_segmentation():
    """On the straights the segmented prediction (straight ahead) misses less than the plain
    CTRV one, whose turn-rate noise bends it; in the turn both use the turn rate."""
    r = _route(radius=12.0)
    lat = 0.5
    seg: dict[str, list[float]] = {"straight": [], "turn": []}
    ctrv: dict[str, list[float]] = {"straight": [], "turn": []}
    for seed in (1, 2, 3):
        for _, s, est in _run_filter(r, noise_m=0.2, seed=seed)[30:]:
            if s.t_s + lat >= r.duration_s:
                break
            future = route_state(r, s.t_s + lat).position_in_world
            kind = "turn" if s.leg == 1 else "straight"
            seg[kind].append(float(np.linalg.norm(predict_target(est, lat) - future)))
            plain = predict_target(dataclasses.replace(est, turning=True), lat)
            ctrv[kind].append(float(np.linalg.norm(plain - future)))
    assert np.percentile(seg["straight"], 95) < np.percentile(ctrv["straight"], 95)
    assert np.percentile(seg["straight"], 95) < 1.5
    assert np.mean(seg["turn"]) < 3.0  # 5 m of the car's travel in 0.5 s, on a 12 m radius


def test_filter_gate_refuses_a_wild_measurement():
    est = init_filter(0.0, np.zeros(2), 0.3)
    for k in range(1, 6):
        est = predict_filter(est, k * 0.1)
        est, ok = update_filter(est, np.array([k * 1.0, 0.0]), 0.3)
    est2, ok = update_filter(predict_filter(est, 0.6), np.array([40.0, 40.0]), 0.3)
    assert not ok and np.allclose(est2.mean, predict_filter(est, 0.6).mean)
    assert est2.cov[4, 4] > predict_filter(est, 0.6).cov[4, 4]  # a manoeuvre may have begun


# --- gimbal law -------------------------------------------------------------------------
def test_gimbal_law_keeps_a_synthetic_target_centred():
    """A target circling on the ground, the camera hovering 30 m up: after the first second
    every frame's target projects within 1 % of the width of the centre, and the pitch stays
    within its limits and rate."""
    k = CameraIntrinsics(fx=374.4, fy=374.4, cx=319.5, cy=239.5, width_px=640, height_px=480)
    params = GimbalLawParams()
    st = GimbalLawState(pitch=math.radians(-60))
    cam = np.array([0.0, 0.0, 30.0])
    body_yaw, gimbal_yaw = 0.0, 0.0
    dt = 1 / 15
    errs, pitches = [], []
    for i in range(300):
        t = i * dt
        ang = 0.3 * t
        tgt = np.array([25 * math.cos(ang), 25 * math.sin(ang), 0.75])
        vel = np.array([-25 * 0.3 * math.sin(ang), 25 * 0.3 * math.cos(ang), 0.0])
        pose = world_from_camera(cam, body_yaw, st.pitch, gimbal_yaw=gimbal_yaw)
        inv = np.linalg.inv(pose)
        uv = k.project((inv[:3, :3] @ tgt + inv[:3, 3]).reshape(1, 3))[0]
        errs.append(math.hypot(uv[0] - k.cx, uv[1] - k.cy) / k.width_px)
        err = (math.atan2(uv[0] - k.cx, k.fx), math.atan2(uv[1] - k.cy, k.fy))
        st, cmd = step_gimbal_law(
            st,
            camera_in_world=cam,
            camera_velocity_in_world=np.zeros(3),
            body_yaw=body_yaw,
            target_in_world=tgt + vel * dt,  # predicted to when the command acts
            target_velocity_in_world=vel,
            image_error=err,
            dt_s=dt,
            params=params,
        )
        pitches.append(cmd.pitch)
        body_yaw += cmd.body_yaw_rate * dt  # an ideal body follows its yaw rate
        gimbal_yaw = cmd.gimbal_yaw
        assert abs(gimbal_yaw) <= params.yaw_limit + 1e-12
    assert max(errs[15:]) < 0.01
    assert all(params.min_pitch <= p <= params.max_pitch for p in pitches)
    assert np.max(np.abs(np.diff(pitches))) <= params.pitch_rate * dt + 1e-12


def test_gimbal_law_respects_the_pitch_limit():
    st = GimbalLawState(pitch=0.0)
    params = GimbalLawParams(min_pitch=math.radians(-60))
    for _ in range(100):
        st, cmd = step_gimbal_law(
            st,
            camera_in_world=np.array([0.0, 0.0, 50.0]),
            camera_velocity_in_world=np.zeros(3),
            body_yaw=0.0,
            target_in_world=np.array([5.0, 0.0, 0.0]),  # 84 deg down: beyond the limit
            target_velocity_in_world=np.zeros(2),
            image_error=None,
            dt_s=0.1,
            params=params,
        )
    assert cmd.pitch == pytest.approx(math.radians(-60))
    assert cmd.aim_pitch < math.radians(-80)


# --- follow modes --------------------------------------------------------------------------
def test_follow_flies_at_the_fixed_speed_and_standoff_holds_its_point():
    fp = FollowParams(speed_m_s=8.0, height_m=30.0)
    v, up = follow_velocity(
        np.array([0.0, 0.0, 29.0]), 29.0, np.array([80.0, 0.0]), np.array([12.0, 0.0]), fp
    )
    assert np.linalg.norm(v) == pytest.approx(8.0) and up > 0
    sp = FollowParams(mode="standoff", height_m=30.0, standoff_m=20.0)
    v, _ = follow_velocity(
        np.array([-20.0, 0.0, 30.0]), 30.0, np.array([0.0, 0.0]), np.array([10.0, 0.0]), sp
    )
    assert np.allclose(v, [10.0, 0.0])  # on its point behind the target: the target's speed


# --- detection and geometry ----------------------------------------------------------------
@pytest.mark.parametrize("wanted", [(4.0, 0.0), (-3.0, 2.0), (0.3, 0.0), (8.0, 8.0)])
def test_follow_setpoints_are_an_s_curve_without_overshoot(wanted):
    p = FollowParams(max_accel_m_s2=2.0, max_jerk_m_s3=6.0)
    dt = 1 / 15
    target = np.array(wanted)
    v, a = np.zeros(2), np.zeros(2)
    vs, accs = [v], [a]
    for _ in range(300):
        v, a = smooth_velocity(v, a, target, dt, p)
        vs.append(v)
        accs.append(a)
    vs, accs = np.array(vs), np.array(accs)
    # reaches the wanted velocity and stays there; never beyond it along the way
    assert np.allclose(vs[-1], target) and np.allclose(accs[-1], 0.0)
    along = (vs @ target) / float(np.linalg.norm(target)) ** 2
    assert along.max() <= 1.0 + 1e-9
    # the acceleration is bounded and changes at most by the jerk limit per step (twice it on
    # the step that lands on the wanted velocity)
    assert np.linalg.norm(accs, axis=1).max() <= 2.0 + 1e-9
    jerk = np.linalg.norm(np.diff(accs, axis=0), axis=1)
    landed = int(np.argmax(np.all(np.isclose(vs, target), axis=1)))
    assert np.delete(jerk, landed - 1).max() <= 6.0 * dt + 1e-9
    assert jerk.max() <= 2 * 6.0 * dt + 1e-9


def test_colour_detector_finds_the_car_and_refuses_the_wrong_size():
    rng = np.random.default_rng(0)
    img = rng.integers(40, 120, (240, 320, 3)).astype(np.uint8)
    img[..., 1] = np.clip(img[..., 1].astype(int) + 40, 0, 255)  # greenish ground
    img[100:112, 150:176] = (210, 40, 180)
    img[20:24, 20:24] = (210, 40, 180)  # a small blob of the same paint
    det = ColourTargetDetector().detect(img, DetectionHint(u=160, v=105, expected_area_px=300))
    assert det and det.u == pytest.approx(162.5) and det.v == pytest.approx(105.5)
    miss = ColourTargetDetector().detect(img, DetectionHint(expected_area_px=5000))
    assert isinstance(miss, DetectionFailure) and "size" in miss.reason
    assert not ColourTargetDetector().detect(np.zeros((50, 50, 3), np.uint8))


def test_ground_point_round_trip_and_centre_stats():
    k = CameraIntrinsics(fx=400.0, fy=400.0, cx=319.5, cy=239.5, width_px=640, height_px=480)
    pose = world_from_camera([3.0, -2.0, 40.0], 0.7, math.radians(-50))
    p = np.array([20.0, 15.0, 0.75])
    inv = np.linalg.inv(pose)
    uv = k.project((inv[:3, :3] @ p + inv[:3, 3]).reshape(1, 3))[0]
    g = ground_point_from_pixel(uv, k, pose, 0.75)
    assert g is not None and np.allclose(g, p[:2], atol=1e-6)
    s = centre_error_stats([[319.5, 239.5], [np.nan, np.nan]], [True, False], k)
    assert s.in_view_frac == 0.5 and s.rms_pct_width == 0.0

"""Keeping the moving target sharp: the gimbal law's feed-forward rates are the line of sight's
rates, the predicted image speeds vanish for a camera that pans with the target, and the
shutter priority keeps the predicted blur within its budget inside the camera's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.tracking import GimbalLawParams, GimbalLawState, aim_angles, step_gimbal_law
from orbitscan.core.tracking.exposure import (
    ShutterParams,
    daylight_shortest_s,
    shutter_for_motion,
)
from orbitscan.core.tracking.geometry import target_image_speeds_px_s


@pytest.mark.parametrize(
    ("cam_v", "tgt_v"),
    [((0.0, 0.0, 0.0), (0.0, 10.0)), ((8.0, 0.0, 0.5), (6.0, -9.0)), ((-3.0, 4.0, 0.0), (12, 2))],
)
def test_the_feed_forward_rates_are_the_line_of_sights_rates(cam_v, tgt_v):
    cam = np.array([-10.0, 5.0, 40.0])
    tgt = np.array([25.0, 12.0, 0.75])
    cam_v, tgt_v = np.array(cam_v, float), np.array(tgt_v, float)
    _, cmd = step_gimbal_law(
        GimbalLawState(pitch=math.radians(-45.0)),
        camera_in_world=cam,
        camera_velocity_in_world=cam_v,
        body_yaw=0.0,
        target_in_world=tgt,
        target_velocity_in_world=tgt_v,
        image_error=None,
        dt_s=1 / 15,
    )
    h = 1e-4
    y0, p0, _ = aim_angles(cam, tgt)
    y1, p1, _ = aim_angles(cam + cam_v * h, tgt + np.append(tgt_v, 0.0) * h)
    assert cmd.pitch_rate == pytest.approx((p1 - p0) / h, rel=1e-3, abs=1e-6)
    # the body turns at its commanded rate; the gimbal's yaw takes the rest of the bearing's
    assert cmd.body_yaw_rate + cmd.gimbal_yaw_rate == pytest.approx((y1 - y0) / h, rel=1e-3)


def test_no_feed_forward_at_the_pitch_limit():
    params = GimbalLawParams(min_pitch=math.radians(-60))
    st = GimbalLawState(pitch=math.radians(-60))
    _, cmd = step_gimbal_law(
        st,
        camera_in_world=np.array([0.0, 0.0, 50.0]),
        camera_velocity_in_world=np.zeros(3),
        body_yaw=0.0,
        target_in_world=np.array([5.0, 0.0, 0.0]),
        target_velocity_in_world=np.array([-3.0, 0.0]),
        image_error=None,
        dt_s=0.1,
        params=params,
    )
    assert cmd.pitch == pytest.approx(params.min_pitch) and cmd.pitch_rate == 0.0


def test_a_camera_panning_with_the_target_leaves_no_image_speed():
    cam, tgt = np.array([0.0, 0.0, 30.0]), np.array([20.0, 10.0, 0.75])
    cam_v, tgt_v = np.array([5.0, 0.0, 0.0]), np.array([9.0, 6.0])
    y0, p0, _ = aim_angles(cam, tgt)
    h = 1e-5
    y1, p1, _ = aim_angles(cam + cam_v * h, tgt + np.append(tgt_v, 0.0) * h)
    res, still = target_image_speeds_px_s(
        cam,
        cam_v,
        tgt,
        tgt_v,
        2300.0,
        camera_yaw_rate=(y1 - y0) / h,
        camera_pitch_rate=(p1 - p0) / h,
    )
    assert still > 100.0 and res < 1e-3 * still
    res_still, still2 = target_image_speeds_px_s(cam, cam_v, tgt, tgt_v, 2300.0, camera_yaw_rate=0)
    assert res_still == pytest.approx(still2) == pytest.approx(still)


@pytest.mark.parametrize("residual", [0.0, 20.0, 200.0, 800.0, 5000.0])
@pytest.mark.parametrize("unpanned", [0.0, 300.0, 3000.0])
def test_shutter_priority_keeps_the_blur_budget_within_the_cameras_limits(residual, unpanned):
    p = ShutterParams()
    longest, fastest = 1 / 500, 1 / 8000
    t = shutter_for_motion(residual, unpanned, longest_s=longest, fastest_s=fastest, params=p)
    shortest = max(fastest, p.daylight_limit_s)
    assert shortest <= t <= longest
    speed = residual + p.pan_residual_frac * unpanned
    if t > shortest:  # not at the limit: the budget is kept
        assert speed * t <= p.blur_budget_px + 1e-12
    if t < longest:  # shorter than usual only when needed
        assert speed * t >= p.blur_budget_px - 1e-12 or t == shortest
    faster = shutter_for_motion(2 * residual + 1, unpanned, longest_s=longest, fastest_s=fastest)
    assert faster <= t


def test_daylight_limits_the_shutter():
    assert daylight_shortest_s(15.0, 2.8, 100.0) == pytest.approx(2.8**2 / 2**15)
    dim = ShutterParams(daylight_ev100=10.0, max_iso=100.0)  # overcast: 1/130 s at ISO 100
    t = shutter_for_motion(5000.0, 0.0, longest_s=1 / 500, fastest_s=1 / 8000, params=dim)
    assert t == pytest.approx(1 / 500)  # daylight allows nothing shorter: the usual one
    with pytest.raises(ValueError, match="max_iso"):
        ShutterParams(max_iso=10.0)

"""The servo's command frame and held distance under a biased compass (core/mission/servo.py,
core/mission/velocity_frame.py): unit tests of the logic, and a kinematic closed loop whose
autopilot turns the body commands by its compass as the simulator's and a real one's do."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_mission import PITCH, K  # the mission tests' camera and gimbal pitch

from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.markermap.model import Ball, map_from_balls
from orbitscan.core.mission import MissionParams, Observation, Velocity, initial_state, step
from orbitscan.core.mission.recovery import keep_out
from orbitscan.core.mission.servo import held_distance_m
from orbitscan.core.mission.velocity_frame import (
    TURN_PARAMS,
    FrameTurn,
    body_command,
    update_turn,
)

RING_M = 2.5
MARKERS = np.array(
    [[RING_M * math.cos(a), RING_M * math.sin(a), 0.1] for a in np.radians(np.arange(0, 360, 30))]
)


def _estimate(distance_m: float, heading_error: float, curvature: float) -> TrajectoryEstimate:
    return TrajectoryEstimate(
        heading_error=heading_error,
        distance_m=distance_m,
        distance_error_m=0.0,
        heading_sigma=0.0,
        distance_sigma_m=0.0,
        curvature_per_m=curvature,
        n_used=3,
        model="map",
    )


@pytest.mark.parametrize("off_deg", [0.0, 5.0, 19.0, -25.0])
def test_held_distance_is_the_nearest_distance_to_a_circular_ring(off_deg: float) -> None:
    # a camera 4.5 m from the centre of a 2.5 m ring, its axis off_deg off the centre's
    # direction; the estimate's heading error is the axis's angle to the normal where it
    # crosses the ring
    centre_m, ring_m, off = 4.5, 2.5, math.radians(off_deg)
    along = centre_m * math.cos(off) - math.sqrt(ring_m**2 - (centre_m * math.sin(off)) ** 2)
    camera = np.array([0.0, -centre_m])
    axis = np.array([math.sin(off), math.cos(off)])
    crossing = camera + along * axis
    inward = -crossing / ring_m
    heading_error = math.atan2(axis[0] * inward[1] - axis[1] * inward[0], axis @ inward)
    held = held_distance_m(_estimate(along, heading_error, 1.0 / ring_m))
    assert held == pytest.approx(centre_m - ring_m, abs=1e-9)
    if off_deg:
        assert along > held + 0.01  # what the axis reads is farther
    # a straight ring: the axis's distance times the cosine
    assert held_distance_m(_estimate(2.0, off, 0.0)) == pytest.approx(2.0 * math.cos(off))


def test_body_command_undoes_the_autopilots_turn() -> None:
    turn = math.radians(12.0)
    fwd, left = body_command(0.1, -0.3, turn)
    c, s = math.cos(turn), math.sin(turn)
    assert (c * fwd - s * left, s * fwd + c * left) == pytest.approx((0.1, -0.3))


def test_the_turn_fit_finds_the_map_frames_angle_along_an_orbit() -> None:
    rng = np.random.default_rng(3)
    phi = math.radians(-10.0)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    start = np.array([0.0, -4.5])
    fit = None
    angles = []
    for a in np.linspace(-math.pi / 2, math.pi, 200):
        true = np.array([4.5 * math.cos(a), 4.5 * math.sin(a)])
        estimate = true + rng.normal(0.0, 0.02, 2)  # the position estimate's noise
        in_map = start + rot @ (true - start) + rng.normal(0.0, 0.01, 2)
        t = in_map - estimate
        fit = update_turn(fit, (float(estimate[0]), float(estimate[1])), (t[0], t[1], 0.0),
                          TURN_PARAMS)  # fmt: skip
        angles.append(fit.angle(TURN_PARAMS))
    assert angles[1] == 0.0  # not moved far enough to believe a fit
    assert math.degrees(angles[-1]) == pytest.approx(-10.0, abs=0.3)
    # a jump of the position estimate starts the fit again
    assert fit is not None
    jumped = update_turn(fit, (fit.last_m[0] + 5.0, fit.last_m[1]), (0.0, 0.0, 0.0), TURN_PARAMS)
    assert jumped.span_m == 0.0 and jumped.angle(TURN_PARAMS) == 0.0


def _fly(bias_deg: float, frames: int = 160, dt: float = 0.25) -> np.ndarray:
    """A servo orbit on a kinematic drone whose autopilot turns the body commands by its
    compass (the true heading plus ``bias_deg``); the true distance to the ring at each frame
    from the 40th on (m)."""
    bias = math.radians(bias_deg)
    p = MissionParams(marker_radius_m=0.1, controller="servo", control_period_s=dt)
    xy, yaw = np.array([0.0, -4.5]), math.pi / 2 + bias  # the start pose flown on the compass
    s = initial_state()
    out = []
    for k in range(frames):
        pose = world_from_camera((xy[0], xy[1], 4.0), yaw - bias, PITCH)
        pc = transform_points(np.linalg.inv(pose), MARKERS)
        uv = K.project(pc)
        uv = uv[K.in_image(uv) & (pc[:, 2] > 0)]
        obs = Observation(
            t_s=k * dt, markers_uv=uv, intrinsics=K, height_m=4.0, gimbal_pitch=PITCH,
            yaw=yaw, position_m=(float(xy[0]), float(xy[1])),
        )  # fmt: skip
        s, cmds = step(s, obs, p)
        v = next(c for c in cmds if isinstance(c, Velocity))
        c, sn = math.cos(yaw), math.sin(yaw)  # the autopilot: body to world on its compass
        xy = xy + dt * np.array(
            [c * v.forward_m_s - sn * v.left_m_s, sn * v.forward_m_s + c * v.left_m_s]
        )
        yaw += dt * v.yaw_rate_rad_s
        if k >= 40:
            out.append(math.hypot(*xy) - RING_M)
    return np.array(out)


def test_a_biased_compass_leaves_no_steady_distance_error() -> None:
    calm = _fly(0.0)
    for bias in (10.0, -10.0):
        held = _fly(bias)
        # before the command frame and the held distance: +-4 cm of the bias's sign
        assert abs(float(np.mean(held - calm.mean()))) < 0.01, bias
        assert float(np.std(held)) < 0.01


def test_the_keep_out_judges_the_position_in_the_turned_map_frame() -> None:
    # a map built with a compass biased by -20 deg is the ring turned by -20 deg about the start
    ring_m, standoff_m, phi = 2.5, 2.0, math.radians(-20.0)  # the default scene
    start = np.array([ring_m + standoff_m, 0.0])
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    true_balls = np.c_[ring_m * np.cos(angles), ring_m * np.sin(angles)]
    balls = [
        Ball(x_m=float(x), y_m=float(y), sigma_m=0.01, sightings=1)
        for x, y in start + (true_balls - start) @ rot.T
    ]
    s = initial_state(map_from_balls(balls, sightings=1000))
    s = replace(s, phase="orbit", level=1)
    s = replace(s, baseline=replace(s.baseline, target_distance_m=standoff_m))
    fit = FrameTurn(
        origin_m=(float(start[0]), float(start[1])),
        origin_map_m=(float(start[0]), float(start[1])),
        last_m=(float(start[0]), float(start[1])),
        cross_m2=1000.0 * math.sin(phi),
        dot_m2=1000.0 * math.cos(phi),
        span_m=30.0,
    )
    p = MissionParams(marker_radius_m=0.1)
    fired_before = 0
    for a in np.radians(np.arange(0.0, 360.0, 5.0)):
        here = (ring_m + standoff_m) * np.array([math.cos(a), math.sin(a)])  # on its orbit
        obs = Observation(
            t_s=30.0, markers_uv=np.empty((0, 2)), intrinsics=K, height_m=4.0,
            gimbal_pitch=PITCH, yaw=a + math.pi, position_m=(float(here[0]), float(here[1])),
        )  # fmt: skip
        fired_before += keep_out(s, obs, p) is not None  # the position estimate as it is
        assert keep_out(replace(s, velocity_turn=fit), obs, p) is None
    assert fired_before > 0  # without the turn the drone on its orbit looked inside the ring

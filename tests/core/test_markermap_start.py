"""The distance the mapped orbit holds is the start pose's distance to the ring, measured on the
map once it holds the balls around the start, not the start view's own estimate: at a short
standoff the ball nearest the start lies below the frame, and the start view's curve spans the
gap to the balls beyond it (issue 14, held-out scenes irregular11-red and ellipse9)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.guidance.results import EstimationFailure
from orbitscan.core.guidance.trajectory import estimate_trajectory
from orbitscan.core.markermap import MarkerMapParams, ring_curve
from orbitscan.core.markermap.guide import start_distance
from orbitscan.core.mission import MissionParams, Observation, initial_state
from orbitscan.core.mission.mapped import map_frame

K = CameraIntrinsics(fx=470, fy=470, cx=319.5, cy=239.5, width_px=640, height_px=480)
HEIGHT = 4.0
PITCH = math.radians(-34.0)
BALL_R = 0.1


def _ring() -> np.ndarray:
    # 10 balls on a 2.8 x 2.2 m ellipse, one of them straight ahead of the start (south)
    rng = np.random.default_rng(5)
    t = np.arange(10) * 2 * math.pi / 10 - math.pi / 2
    return np.c_[2.8 * np.cos(t), 2.2 * np.sin(t)] + rng.normal(0, 0.03, (10, 2))


def _fly(ring: np.ndarray, standoff: float, frames: int = 200):
    """Orbit the ring's outward offset by ``standoff`` once, facing the normal, through the
    mission's map_frame; yield (state, the start camera, the view's ball count) per frame."""
    params = MissionParams()
    s = initial_state()
    balls3 = np.c_[ring, np.full(len(ring), BALL_R)]
    rng = np.random.default_rng(2)
    start = None
    for k, t in enumerate(np.linspace(-math.pi / 2, 1.5 * math.pi, frames)):
        on = np.array([2.8 * math.cos(t), 2.2 * math.sin(t)])
        normal = np.array([math.cos(t) / 2.8, math.sin(t) / 2.2])
        normal /= np.linalg.norm(normal)
        cam = on + standoff * normal
        yaw = math.atan2(-normal[1], -normal[0])
        pose = world_from_camera([cam[0], cam[1], HEIGHT], yaw, PITCH)
        uv = K.project(transform_points(np.linalg.inv(pose), balls3))
        keep = K.in_image(uv)
        uv = uv[keep] + rng.normal(0, 0.5, (int(keep.sum()), 2))
        obs = Observation(
            t_s=0.25 * k,
            markers_uv=uv,
            intrinsics=K,
            height_m=HEIGHT,
            gimbal_pitch=PITCH,
            yaw=yaw,
            position_m=(float(cam[0]), float(cam[1])),
        )
        geom = ViewGeometry(
            intrinsics=K, height_m=HEIGHT, gimbal_pitch=PITCH, marker_radius_m=BALL_R
        )
        # the frame's own estimate (its local circle), which the map's replaces when it can
        own = estimate_trajectory(uv, geom, params=params.guidance)
        s, est = map_frame(s, obs, params, geom, own, None)
        if k == 0:
            start = cam
            assert not isinstance(est, EstimationFailure), est.reason
            # what the mission's baseline records from the start view (step.py)
            s = replace(s, baseline=replace(s.baseline, target_distance_m=est.distance_m))
        yield s, start, int(keep.sum())


def test_target_is_the_start_pose_distance_on_the_grown_map():
    ring = _ring()
    truth = ring_curve(ring, (0.0, 0.0), open_gap=MarkerMapParams().open_gap)
    assert truth is not None
    states = list(_fly(ring, standoff=1.5))
    start = states[0][1]
    foot = truth.nearest(start)
    assert foot is not None
    d0 = foot[0]
    assert abs(d0 - 1.5) < 0.05
    first_target = states[0][0].baseline.target_distance_m
    # the premise: the start view misses the ball ahead of it (below the frame), so its
    # estimate spans the gap between the balls beside it
    assert abs(first_target - d0) > 0.05, (first_target, d0)
    final = states[-1][0]
    assert abs(final.baseline.target_distance_m - d0) < 0.02
    assert start_distance(final.marker_map, MarkerMapParams()) == final.baseline.target_distance_m


def test_nearest_is_none_past_an_open_end():
    a = np.radians([0, 30, 60, 90, 120])
    arc = ring_curve(np.c_[2 * np.cos(a), 2 * np.sin(a)], (0, 0), open_gap=1.6)
    assert arc is not None and not arc.closed
    assert arc.nearest((0.0, -4.0)) is None  # nearest the arc's end: the ring goes on unmapped
    foot = arc.nearest((3.0 * math.cos(1.0), 3.0 * math.sin(1.0)))  # 57 deg: balls at 30, 60
    assert foot is not None and abs(foot[0] - 1.0) < 0.01
    assert foot[1] == (1, 2)


def test_target_stays_the_start_view_s_when_it_saw_the_ring_there():
    # a standoff at which the start view sees the balls either side of its foot point: its
    # own figure stands (the flights of the named scenes are unchanged)
    states = list(_fly(_ring(), standoff=2.3, frames=120))
    first_target = states[0][0].baseline.target_distance_m
    assert all(st.baseline.target_distance_m == first_target for st, _, _ in states)

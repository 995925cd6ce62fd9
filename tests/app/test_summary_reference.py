"""The orbit metric's intended distance is the camera's at the start pose, not the body's."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from orbitscan.app.summary import start_camera_xy
from orbitscan.core.orbit_metrics import reference_curve, trajectory_metrics
from orbitscan.sim.drone.params import QuadrotorParams
from orbitscan.sim.scene import load_scene


def _rec(vehicle: Any = None) -> Any:
    return SimpleNamespace(scene=load_scene(None), vehicle=vehicle)


def test_the_camera_start_is_the_forward_offset_towards_the_object() -> None:
    rec = _rec()
    body = np.asarray(rec.scene.start.position_in_world, float)[:2]
    centre = np.asarray(rec.scene.object_centre_in_world, float)[:2]
    cam = start_camera_xy(rec)
    fwd = QuadrotorParams().camera_offset_in_body[0]
    assert math.isclose(float(np.linalg.norm(cam - body)), fwd, abs_tol=1e-12)
    # the camera faces the object at the start, so it is that much nearer the axis
    assert math.isclose(
        float(np.linalg.norm(body - centre) - np.linalg.norm(cam - centre)), fwd, abs_tol=1e-9
    )


def test_the_flying_airframes_offset_is_used() -> None:
    quad = SimpleNamespace(p=SimpleNamespace(camera_offset_in_body=(0.0, 0.25, -0.1)))
    rec = _rec(SimpleNamespace(quad=quad))
    body = np.asarray(rec.scene.start.position_in_world, float)[:2]
    cam = start_camera_xy(rec)
    yaw = rec.scene.start.yaw
    left = np.array([-math.sin(yaw), math.cos(yaw)])
    np.testing.assert_allclose(cam, body + 0.25 * left, atol=1e-12)


def test_photos_at_the_camera_start_distance_read_no_radial_error() -> None:
    rec = _rec()
    scene = rec.scene
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    markers = np.asarray(scene.markers_in_world(), float)[:, :2]
    curve = reference_curve(markers, centre)
    cam = start_camera_xy(rec)
    d0 = float(curve.signed_distance(cam.reshape(1, 2))[0][0])
    # photos on the curve offset outwards by the camera's start distance, facing inwards
    idx = np.linspace(0, len(curve.points), 24, endpoint=False).astype(int)
    xy = curve.points[idx] + d0 * curve.normals_out[idx]
    heading = np.arctan2(-curve.normals_out[idx, 1], -curve.normals_out[idx, 0])
    body = np.asarray(scene.start.position_in_world, float)[:2]
    standoff = float(np.linalg.norm(body - centre))
    m = trajectory_metrics(curve, xy, heading, cam, standoff)
    assert m["radial_error_rms_pct"] < 0.05
    # judged from the body's start the same flight reads the offset as an error
    m_body = trajectory_metrics(curve, xy, heading, body, standoff)
    assert m_body["radial_error_rms_pct"] > 1.0


def test_cap_photos_are_judged_against_the_centre_and_left_out_of_the_radial_figures() -> None:
    # 12 balls on a jittered 9 m ring around the origin; the curve's nearest normal does not
    # point at the centre from a 6 m circle inside it
    rng = np.random.default_rng(2)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    rad = 9.0 + rng.normal(0.0, 0.15, 12)
    markers = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    curve = reference_curve(markers, np.zeros(2))
    ring_idx = np.linspace(0, len(curve.points), 24, endpoint=False).astype(int)
    d0 = 4.0
    ring_xy = curve.points[ring_idx] + d0 * curve.normals_out[ring_idx]
    ring_heading = np.arctan2(-curve.normals_out[ring_idx, 1], -curve.normals_out[ring_idx, 0])
    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    cap_xy = np.c_[6.0 * np.cos(a), 6.0 * np.sin(a)]
    cap_heading = np.arctan2(-cap_xy[:, 1], -cap_xy[:, 0])  # exactly at the centre
    xy = np.vstack([ring_xy, cap_xy])
    heading = np.concatenate([ring_heading, cap_heading])
    flags = np.r_[np.zeros(24, bool), np.ones(16, bool)]
    m = trajectory_metrics(curve, xy, heading, ring_xy[0], 13.0, flags)
    assert m["heading_error_rms_deg"] < 1e-6
    assert m["radial_error_rms_pct"] < 0.05
    # without the flags the same perfect flight reads the cap as errors
    plain = trajectory_metrics(curve, xy, heading, ring_xy[0], 13.0)
    assert plain["heading_error_rms_deg"] > 0.3
    assert plain["radial_error_rms_pct"] > 10.0
    # a cap alone: a heading, no radial figure
    alone = trajectory_metrics(curve, cap_xy, cap_heading, ring_xy[0], 13.0, np.ones(16, bool))
    assert alone["heading_error_rms_deg"] < 1e-6
    assert math.isnan(alone["radial_error_rms_pct"])

"""The paper's alpha and y_T read on the smooth trajectory of the metric estimate, and the
view's gains: how much the image slope moves per radian of yaw, metres of distance per row."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.frames import world_from_camera
from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.guidance.results import TrajectoryEstimate

__all__ = ["alpha_gain", "distance_gain_m_per_px", "tangent_alpha", "tangent_yt"]


def tangent_alpha(est: TrajectoryEstimate, geometry: ViewGeometry, step_m: float = 0.2) -> float:
    """The paper's alpha measured on the smooth trajectory: the image slope of its tangent.

    §3.3 defines alpha as the angle of the tangent to the imaged trajectory where it crosses the
    mid-line, and approximates it by the segment between two markers. With sparse markers that
    segment turns by the full polygon angle at each marker, so the stop-and-go loop flips
    between two segments there; projecting the tangent of the local circle of
    :func:`estimate_trajectory` into the image keeps the paper's sign and scale without it.
    """
    he = est.heading_error
    p = np.array([est.distance_m, 0.0])
    t_left = np.array([-math.sin(he), math.cos(he)])
    pts = np.array([p + step_m * t_left, p - step_m * t_left])
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    world = np.c_[pts, np.full(2, geometry.marker_radius_m)]
    inv = np.linalg.inv(pose)
    cam = world @ inv[:3, :3].T + inv[:3, 3]
    uv = geometry.intrinsics.project(cam)
    (ul, vl), (ur, vr) = uv
    return math.atan2(vl - vr, ur - ul)


def alpha_gain(geometry: ViewGeometry, distance_m: float, probe: float = 0.02) -> float:
    """d(alpha)/d(heading error) for a straight trajectory at ``distance_m``: how much the image
    slope exaggerates (> 1) or understates (< 1) a yaw error in this view geometry."""
    est = TrajectoryEstimate(
        heading_error=probe,
        distance_m=distance_m,
        distance_error_m=0.0,
        heading_sigma=0.0,
        distance_sigma_m=0.0,
        curvature_per_m=0.0,
        n_used=2,
        model="chord",
    )
    return tangent_alpha(est, geometry) / probe


def tangent_yt(est: TrajectoryEstimate, geometry: ViewGeometry) -> float:
    """The paper's y_T on the smooth trajectory: image row (px) of the axis crossing P_T."""
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    inv = np.linalg.inv(pose)
    p = np.array([est.distance_m, 0.0, geometry.marker_radius_m])
    cam = inv[:3, :3] @ p + inv[:3, 3]
    return float(geometry.intrinsics.project(cam.reshape(1, 3))[0, 1])


def distance_gain_m_per_px(geometry: ViewGeometry, y_t: float) -> float:
    """dD/dy_T: metres of horizontal distance per pixel row at row ``y_t`` (the paper's k_S).

    The paper found k_S ~ 2 cm/px for its drone and camera; this is the same quantity from the
    geometry D = h / tan(theta + phi), so it scales with height, pitch and focal length.
    """
    k = geometry.intrinsics
    h = geometry.height_m - geometry.marker_radius_m
    phi = math.atan2(y_t - k.cy, k.fy)  # below the optical axis
    depression = -geometry.gimbal_pitch + phi
    if depression <= 1e-3:
        raise ValueError(f"row {y_t:.1f} px looks at or above the horizon; no distance gain")
    dphi_dv = k.fy / (k.fy**2 + (y_t - k.cy) ** 2)
    return h / math.sin(depression) ** 2 * dphi_dv

"""Guidance from the map: the camera's heading error and distance to the mapped ring's curve."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.guidance.results import EstimationFailure, TrajectoryEstimate
from orbitscan.core.markermap.curve import ring_curve
from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.core.markermap.update import FrameFix

__all__ = ["estimate_from_map", "start_distance"]


def estimate_from_map(
    m: MarkerMap,
    fix: FrameFix,
    params: MarkerMapParams,
    *,
    target_distance_m: float | None = None,
    motion: tuple[float, float, float] | None = None,
) -> TrajectoryEstimate | EstimationFailure:
    """Heading error and distance from the pose ``fix`` (moved by ``motion``: forward m, left
    m, yaw rad in the frame's heading frame) to the curve through the map's confirmed balls.

    The result is a :class:`TrajectoryEstimate` with ``model == "map"``; its
    ``points_in_heading`` are the confirmed balls in the heading frame of that pose.
    """
    if fix.registered < 2:
        return EstimationFailure(reason=f"{fix.registered} mapped ball(s) in view, need 2")
    balls, centre = m.ring(params.confirm_sightings)
    curve = ring_curve(balls, centre, open_gap=params.open_gap)
    if curve is None:
        return EstimationFailure(reason=f"{len(balls)} mapped ball(s), need 3 for a curve")
    c = np.array(fix.camera_xy)
    yaw = fix.yaw
    if motion is not None:
        dx, dy, dyaw = motion
        c = c + np.array(
            [dx * math.cos(yaw) - dy * math.sin(yaw), dx * math.sin(yaw) + dy * math.cos(yaw)]
        )
        yaw += dyaw
    x = curve.crossing(c, yaw)
    if x is None:
        return EstimationFailure(reason="the camera axis misses the mapped ring")
    cs, sn = math.cos(yaw), math.sin(yaw)
    rel = balls - c
    in_heading = np.c_[rel @ np.array([cs, sn]), rel @ np.array([-sn, cs])]
    target = float("nan") if target_distance_m is None else float(target_distance_m)
    return TrajectoryEstimate(
        heading_error=x.heading_error,
        distance_m=x.distance_m,
        distance_error_m=x.distance_m - target,
        heading_sigma=fix.yaw_sigma,
        distance_sigma_m=fix.position_sigma_m,
        curvature_per_m=max(x.curvature_per_m, 0.0),
        n_used=fix.registered,
        model="map",
        points_in_heading=in_heading,
    )


def start_distance(m: MarkerMap, params: MarkerMapParams) -> float | None:
    """The distance from the camera at the map's first frame (the sortie's start view, which
    starts the map) to the curve through the confirmed balls as they are mapped now (m,
    horizontal, to the curve's nearest point), when a ball beside that point was first mapped
    after the start view; None otherwise (the start view's own figure stands), and without a
    frame, a curve, or with the nearest point at an end of an open arc.

    The start view does not see the ring nearest the camera when it lies below the frame's
    bottom edge (a short standoff: the ball there is mapped later, seen from along the
    orbit), so the distance it measured spans the gap between the balls beyond; once the map
    holds a ball in that gap, this is the start pose's distance to the ring the orbit is flown
    around, on the same curve as the distance held.
    """
    if m.frames == 0:
        return None
    balls, centre = m.ring(params.confirm_sightings)
    curve = ring_curve(balls, centre, open_gap=params.open_gap)
    if curve is None:
        return None
    camera = m.frame_pose[0, :2] + m.frame_correction[0, :2]
    foot = curve.nearest(camera)
    if foot is None:
        return None
    distance, beside = foot
    rows = np.flatnonzero(m.confirmed(params.confirm_sightings))
    first = [
        m.first_frame[rows[int(np.argmin(np.linalg.norm(balls - curve.balls[b], axis=1)))]]
        for b in beside
    ]
    return distance if max(first) > 0 else None

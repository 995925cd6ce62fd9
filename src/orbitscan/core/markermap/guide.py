"""Guidance from the map: the camera's heading error and distance to the mapped ring's curve."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.guidance.results import EstimationFailure, TrajectoryEstimate
from orbitscan.core.markermap.curve import ring_curve
from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.core.markermap.update import FrameFix

__all__ = ["estimate_from_map"]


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

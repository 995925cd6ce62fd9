"""The marker map in the mission: each frame into the map, guidance and heading from the map.

With ``params.guidance.marker_map`` on, the servo loop steers on the mapped ring's curve
(:func:`~orbitscan.core.markermap.guide.estimate_from_map`) instead of one frame's balls, and
the heading the rounds and shots are counted on is the compass corrected by the map (the change
of the frame's yaw correction is added to ``heading_total``): a compass that drifts does not
move the round's end. The paper loop keeps its own per-frame measures (alpha, y_T).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Final

from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.guidance.results import EstimationFailure, TrajectoryEstimate
from orbitscan.core.markermap.guide import estimate_from_map, start_distance
from orbitscan.core.markermap.model import MarkerMap, empty_map
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.core.markermap.update import update_map
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.state import MissionState

__all__ = ["MAP_PARAMS", "map_frame"]

MAP_PARAMS: Final = MarkerMapParams()


def map_frame(
    s: MissionState,
    obs: Observation,
    params: MissionParams,
    geom: ViewGeometry,
    est: TrajectoryEstimate | EstimationFailure,
    motion: tuple[float, float, float] | None,
) -> tuple[MissionState, TrajectoryEstimate | EstimationFailure]:
    """The frame into the map; the map's estimate in place of ``est`` when it has one.

    ``motion`` is the odometry the frame's estimate was moved by (step's ``_odometry``).
    Without the drone's position (``obs.position_m`` None), the map or the servo off, this
    returns ``(s, est)`` unchanged.
    """
    if not params.guidance.marker_map or params.controller != "servo" or obs.position_m is None:
        return s, est
    if params.levels > 1 or params.framing.top_cap:
        # multi-level orbits keep the frame's own estimate on every level: with the map on
        # level 1 only, the shipped tower's level 2 (flown on odometry) lost its markers
        # (13 photos, "markers lost for 25 s"); without the map it closes both rounds
        return s, est
    at_decision = obs.motion is not None and params.odometry.latency_compensation
    frame_yaw = obs.yaw - obs.motion[2] if at_decision and obs.motion is not None else obs.yaw
    m = s.marker_map if isinstance(s.marker_map, MarkerMap) else empty_map()
    theta_before = m.correction[2]
    m, fix = update_map(
        m,
        obs.markers_uv,
        geom,
        position_xy=obs.position_m,
        yaw=frame_yaw,
        params=MAP_PARAMS,
        trust_new=len(m.info) == 0,  # the start view starts the map
    )
    # rounds and shots by the map: the compass plus the change of its correction
    s = replace(s, marker_map=m, heading_total=s.heading_total + m.correction[2] - theta_before)
    target = s.baseline.target_distance_m
    if math.isfinite(target) and not s.baseline.planned:
        # the distance held is the start pose's, measured again on the map as it grows: the
        # start view's own estimate spans the ring below the frame when the standoff is short
        # (a planned standoff is held as planned: the start pose was only where it began)
        start = start_distance(m, MAP_PARAMS)
        if start is not None:
            target = start
            s = replace(s, baseline=replace(s.baseline, target_distance_m=start))
    mest = estimate_from_map(
        m,
        fix,
        MAP_PARAMS,
        target_distance_m=target if math.isfinite(target) else None,
        motion=motion,
    )
    if not mest:
        return s, est
    return s, mest

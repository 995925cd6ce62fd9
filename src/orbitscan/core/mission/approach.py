"""The move to a planned standoff before the first photo (``StandoffParams.standoff_m``).

The start pose is reached on the vehicle's own position estimate: in the simulator a few
centimetres off, on a real drone the GNSS's metres. Without a planned standoff the orbit holds
the distance the markers measure at the start; with one, the drone first moves along its camera
axis, the ring kept centred, until the markers put the ring at the planned distance, and the
round is shot there.
"""

from __future__ import annotations

import math
from dataclasses import replace

from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.mission.commands import Command, Velocity
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams, StandoffParams
from orbitscan.core.mission.rounds import land
from orbitscan.core.mission.servo import clip, held_distance_m, loop_gain_per_s
from orbitscan.core.mission.state import MissionState

__all__ = ["approach_standoff", "guidance_pitch", "ring_ahead_in_view", "usable_standoff"]


def approach_standoff(
    s: MissionState, obs: Observation, params: MissionParams, est: TrajectoryEstimate
) -> tuple[MissionState, list[Command]] | None:
    """One step of the move to the planned standoff at the start, or None: the first photo may
    be taken (no standoff planned, a resumed sortie's distance already set, or within
    ``standoff_tolerance_frac`` of it).

    Farther off than ``standoff_max_move_frac`` of the standoff, or not there after
    ``approach_timeout_s``, the drone holds and lands: the plan and the ring disagree.
    """
    p = params.standoff
    standoff = usable_standoff(obs, params)
    if standoff is None or math.isfinite(s.baseline.target_distance_m):
        return None
    # the distance to the ring's nearest point, as the orbit will hold it (the start pose faces
    # the object's centre on the compass, not the ring's normal)
    distance = held_distance_m(est)
    err = distance - standoff
    if not math.isfinite(err):
        return None
    if abs(err) > p.standoff_max_move_frac * standoff:
        return land(
            s,
            f"the markers put the ring {distance:.2f} m away, the planned standoff is "
            f"{standoff:.2f} m (more than {p.standoff_max_move_frac:.0%} off): check the standoff and "
            "the ring",
        )
    if abs(err) <= p.standoff_tolerance_frac * standoff:
        return None
    since = s.approach_since_s if s.approach_since_s is not None else obs.t_s
    if obs.t_s - since > p.approach_timeout_s:
        return land(
            s,
            f"the standoff {standoff:.2f} m not reached in {p.approach_timeout_s:.0f} s "
            f"(the markers say {distance:.2f} m)",
        )
    k = loop_gain_per_s(params)
    forward = clip(p.approach_gain_per_s * err, min(p.approach_max_m_s, params.max_speed_m_s))
    yaw_rate = clip(k * est.heading_error, params.servo.max_correction_rate)
    decision = f"approach: the ring {distance:.2f} m away, the planned standoff {standoff:.2f} m"
    s = replace(s, approach_since_s=since, decision=decision)
    return s, [Velocity(forward_m_s=forward, yaw_rate_rad_s=yaw_rate)]


def usable_standoff(obs: Observation, params: MissionParams) -> float | None:
    """The planned standoff (m), or None: none planned, or the ring straight ahead would lie
    below the frame's bottom edge there (within ``standoff_edge_margin``).

    There the start view cannot see the balls beside the ring's nearest point: its estimate spans
    the gap between the balls beyond them, the approach moved on it (ellipse9-magenta-windy:
    0.6 m from a ball after 4 photos; ellipse11-yellow-gusty: the estimate swung 1.4-2.6 m
    and the approach landed), and the orbit holds the start's distance instead, measured again
    on the map once those balls are mapped (core/mission/mapped.py). The pre-flight warns of it.
    """
    standoff = params.standoff.standoff_m
    if standoff is None:
        return None
    in_view = ring_ahead_in_view(
        obs.height_m - params.marker_radius_m,
        obs.gimbal_pitch,
        obs.intrinsics.vfov,
        standoff,
        params.standoff.standoff_edge_margin,
    )
    return standoff if in_view else None


def ring_ahead_in_view(
    height_m: float, gimbal_pitch: float, vfov: float, distance_m: float, margin: float
) -> bool:
    """Whether the ground ``distance_m`` straight ahead lies at least ``margin`` (rad) above the
    frame's bottom edge, for a camera ``height_m`` above the balls' centres pitched by
    ``gimbal_pitch`` (rad, < 0 down) with the vertical field ``vfov`` (rad)."""
    ahead = math.atan2(height_m, distance_m)  # the ray to it, below level
    bottom = -gimbal_pitch + 0.5 * vfov  # the frame's bottom edge, below level
    return ahead <= bottom - margin


def guidance_pitch(
    height_m: float, gimbal_pitch: float, vfov: float, params: StandoffParams
) -> float | None:
    """The gimbal pitch (rad, < 0 down) to fly the guidance at, for a camera ``height_m`` above
    the balls' centres given the pitch ``gimbal_pitch`` and the vertical field ``vfov`` (rad).

    ``gimbal_pitch`` itself where no standoff is planned or the planned ring straight ahead is
    in its view (:func:`usable_standoff`'s test). Nearer, the pitch that puts that ring
    ``guidance_tilt_margin`` inside the frame's bottom edge, so that the start view sees the
    balls beside it and the map sees a tight end's ball as the orbit passes it; None where that
    tilts more than ``max_guidance_tilt`` down from ``gimbal_pitch``.

    >>> p = StandoffParams(standoff_m=1.31)
    >>> round(math.degrees(guidance_pitch(3.9, math.radians(-34), math.radians(64), p)), 1)
    -44.4
    >>> p = StandoffParams(standoff_m=1.9)  # in view: the pitch given
    >>> round(math.degrees(guidance_pitch(3.9, math.radians(-34), math.radians(64), p)), 1)
    -34.0
    """
    standoff = params.standoff_m
    if standoff is None:
        return gimbal_pitch
    if ring_ahead_in_view(height_m, gimbal_pitch, vfov, standoff, params.standoff_edge_margin):
        return gimbal_pitch
    ahead = math.atan2(height_m, standoff)  # the ray to it, below level
    pitch = -(ahead - 0.5 * vfov + params.guidance_tilt_margin)
    return pitch if gimbal_pitch - pitch <= params.max_guidance_tilt + 1e-9 else None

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
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.rounds import land
from orbitscan.core.mission.servo import held_distance_m
from orbitscan.core.mission.state import MissionState

__all__ = ["approach_standoff", "planned_or"]


def _clip(x: float, lim: float) -> float:
    return max(-lim, min(lim, x))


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
    standoff = p.standoff_m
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
    servo = params.servo
    k = min(servo.loop_gain / params.control_period_s, 1.0 / servo.min_time_constant_s)
    forward = _clip(p.approach_gain_per_s * err, min(p.approach_max_m_s, params.max_speed_m_s))
    yaw_rate = _clip(k * est.heading_error, servo.max_correction_rate)
    decision = f"approach: the ring {distance:.2f} m away, the planned standoff {standoff:.2f} m"
    s = replace(s, approach_since_s=since, decision=decision)
    return s, [Velocity(forward_m_s=forward, yaw_rate_rad_s=yaw_rate)]


def planned_or(params: MissionParams, measured_m: float) -> float:
    """The distance the orbit holds from its first photo on: the planned standoff, else what
    the markers measured at the start (m)."""
    standoff = params.standoff.standoff_m
    return measured_m if standoff is None else standoff

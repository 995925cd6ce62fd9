"""The mission's progress: photos, rounds and levels by the compass, rounds by the balls crossing
a counting line, the climb to the next level, and the landing that ends it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.mission.commands import Command, Hover, Land, SetGimbal, Stick, Velocity
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.state import CrossingState, MissionState

__all__ = [
    "COUNT_LINE",
    "climb",
    "count_crossings",
    "finish_round",
    "land",
    "near_pair",
    "take_photo",
]

COUNT_LINE = math.radians(-30.0)  # where balls are counted: 30 deg right of the nearest point


def land(s: MissionState, reason: str) -> tuple[MissionState, list[Command]]:
    """Hover, then land; the mission is done."""
    return replace(s, phase="landing", land_reason=reason, decision=f"land: {reason}"), [
        Hover(),
        Land(reason=reason),
    ]


def take_photo(
    s: MissionState, scheduled: float | None = None, delay_s: float = 0.0
) -> MissionState:
    """Count a photo taken ``delay_s`` from now; ``scheduled`` is the heading it was planned at
    (keeps the spacing even)."""
    return replace(
        s,
        images=s.images + 1,
        t_last_photo_s=s.t_s + delay_s,
        heading_at_shot=s.heading_total if scheduled is None else scheduled,
        phase_corrections=0,
    )


def finish_round(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]] | None:
    """After one round (plus overlap) of heading on this level: climb to the next, or land
    when it was the last; None while the round goes on."""
    if not s.heading_total - s.level_start_heading >= params.round_angle:
        return None
    s = replace(s, rounds_done=s.rounds_done + 1)
    if s.level < params.levels:
        return _start_climb(s, obs, params)
    return land(s, "round complete")


def near_pair(est: TrajectoryEstimate) -> tuple[float, float]:
    """Angles (rad, around the trajectory's local centre, counter-clockwise) of the balls
    nearest the counting line on either side of it: the smallest above, the largest below.

    The angle of a ball is 0 at the trajectory point nearest the camera, negative to its right.
    The counting line is ``COUNT_LINE`` (30 deg to the right), not the camera axis: the ball on
    the axis is often at or below the image's bottom edge, and one not seen on both sides of the
    line is not counted. Balls beyond 120 deg (the far arc) are ignored. NaN where none is.
    """
    p = est.points_in_heading
    # balls the fit rejected count too: on a hand-laid ring the leave-one-out drops a real ball
    # now and then, and a false one rarely sits where the crossing rule matches
    p = p[np.isfinite(p).all(axis=1)]
    if est.curvature_per_m <= 0 or len(p) == 0:
        return float("nan"), float("nan")
    psi = np.arctan2(p[:, 1], est.path_radius_m - p[:, 0])  # 0 towards the camera; left > 0
    rel = psi[np.abs(psi) < math.radians(120.0)] - COUNT_LINE
    above = rel[rel > 0]
    below = rel[rel <= 0]
    return (
        float(above.min()) + COUNT_LINE if len(above) else float("nan"),
        float(below.max()) + COUNT_LINE if len(below) else float("nan"),
    )


def count_crossings(s: MissionState, est: TrajectoryEstimate) -> MissionState:
    """Count a ball crossing the counting line between the previous estimate and this one.

    A crossing the way the orbit goes (the balls turn counter-clockwise in the view) makes the
    ball nearest above the line the one that was nearest below it: its angle is where the old
    one below was (within a quarter of the gap between the old pair) and the old one above has
    moved out of first place. The mirrored change counts -1 (pushed back, or a search sweep).
    A missed or a false ball changes the pair without that match, and does not count.
    """
    above, below = near_pair(est)
    crossings = s.marker_crossings
    was_above, was_below = s.crossing.near_above, s.crossing.near_below
    if math.isfinite(was_above) and math.isfinite(was_below):
        tol = 0.25 * (was_above - was_below)
        if math.isfinite(above) and abs(above - was_below) < tol and was_above - above > tol:
            crossings += 1
        elif math.isfinite(below) and abs(below - was_above) < tol and below - was_below > tol:
            crossings -= 1
    return replace(
        s,
        marker_crossings=crossings,
        crossing=CrossingState(near_above=above, near_below=below),
    )


def _layer_step(s: MissionState, obs: Observation, params: MissionParams) -> float:
    if params.climb.layer_step_m is not None:
        return params.climb.layer_step_m
    # vertical footprint of the view at the object (trajectory + curvature radius ~ orbit radius)
    b = s.baseline
    distance = b.orbit_radius_m if math.isfinite(b.orbit_radius_m) else 2.0 * b.target_distance_m
    vfov = obs.intrinsics.vfov
    return 2.0 * distance * math.tan(vfov / 2.0) * (1.0 - params.climb.vertical_overlap)


def _start_climb(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    dz = _layer_step(s, obs, params)
    s = replace(
        s,
        phase="climb",
        level=s.level + 1,
        baseline=replace(s.baseline, climb_target_m=obs.height_m + dz),
        paper=replace(s.paper, after_shift=False),
    )
    return climb(s, obs, params)


_CLIMB_APPROACH_S = 1.0  # the last metre of a frame-by-frame climb slows as dz / this


def _climb_on_odometry(obs: Observation, params: MissionParams) -> bool:
    """Climb on velocity commands: the level above flies on the runner's integral of the
    vehicle's velocity (odometry_orbit.py)."""
    return params.framing.upper_guidance == "odometry" and obs.odometry_m is not None


def climb(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    """Climb to the next level's height, then point the gimbal so that P_T stays on its row."""
    dz = s.baseline.climb_target_m - obs.height_m
    if abs(dz) > params.climb.climb_tolerance_m:
        speed = params.climb.climb_speed_m_s
        cmd: Command
        if _climb_on_odometry(obs, params):
            # frame by frame, so that the runner's integral of the velocity sees the whole
            # climb (a stick hides its seconds of braking from the orbit and the climb from it)
            up = max(-speed, min(speed, dz / _CLIMB_APPROACH_S))
            cmd = Velocity(forward_m_s=0.0, left_m_s=0.0, up_m_s=up, yaw_rate_rad_s=0.0)
        else:
            dur = min(abs(dz) / speed, params.climb.max_climb_stick_s)
            cmd = Stick(throttle=math.copysign(speed, dz), duration_s=dur)
        return replace(s, decision=f"climb to level {s.level}: {dz:+.2f} m"), [cmd]
    # keep P_T on the same image row: same ray angle below the axis at the new height
    h = obs.height_m - params.marker_radius_m
    depression = math.atan2(h, s.baseline.target_distance_m)
    pitch = max(-math.pi / 2 + 1e-3, min(-1e-3, -(depression - s.baseline.phi)))
    s = replace(s, phase="start", decision=f"level {s.level}: gimbal {math.degrees(pitch):.1f} deg")
    return s, [Hover(), SetGimbal(pitch=pitch)]

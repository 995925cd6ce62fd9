"""An upper level flown on the vehicle's own reckoning: the circle the first level flew on the
markers, fitted to its photo positions, flown again higher with the gimbal at the photo pitch
the whole round (no marker in view needed).

Up there the balls are a few pixels across in the video (0.15 m balls at 19 m are ~3 px in a
640 px frame) and the guidance's estimate jumps or is lost. The reckoning is the runner's
integral of the vehicle's velocity (``Observation.odometry_m``, app/loop.py) when it has one,
else the position estimate, which wanders by its bias (0.15 m over ~40 s in the simulator);
neither depends on height. docs/mission.md compares the two ways on the tower.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from orbitscan.core.frames import wrap_angle
from orbitscan.core.mission.commands import Capture, Command, SetGimbal, Velocity
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.servo import hold_height, loop_gain_per_s, servo_speed_m_s, shot_due
from orbitscan.core.mission.state import MissionState

__all__ = [
    "fit_circle",
    "fly_odometry",
    "level_radius",
    "odometry_level_start",
    "record_orbit_point",
]

_TRANSFER_M = 0.5  # farther than this from the level's circle: fly to it before shooting


def fit_circle(xy: np.ndarray) -> tuple[float, float, float] | None:
    """Least-squares circle (Kasa) through points (N, 2): (centre x, centre y, radius), or
    None for fewer than 3 points or a degenerate fit.

    >>> a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    >>> [round(v, 6) for v in fit_circle(np.c_[3 + 5 * np.cos(a), -1 + 5 * np.sin(a)])]
    [3.0, -1.0, 5.0]
    """
    p = np.asarray(xy, float).reshape(-1, 2)
    if len(p) < 3:
        return None
    a = np.c_[2 * p, np.ones(len(p))]
    b = (p**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy, c = (float(v) for v in sol)
    r2 = c + cx * cx + cy * cy
    if not (math.isfinite(r2) and r2 > 0):
        return None
    return cx, cy, math.sqrt(r2)


def _where(obs: Observation) -> tuple[float, float] | None:
    """Where the vehicle is by its own reckoning: the integral of its velocity when the runner
    gives one (no bias wanders in it), else its position estimate."""
    return obs.odometry_m if obs.odometry_m is not None else obs.position_m


def record_orbit_point(s: MissionState, obs: Observation, params: MissionParams) -> MissionState:
    """Remember where a first-level photo was taken (the vehicle's own reckoning)."""
    where = _where(obs)
    if s.level != 1 or where is None or params.framing.upper_guidance != "odometry":
        return s
    sh = s.shoot
    east, north = where
    return replace(s, shoot=replace(sh, orbit_xy=(*sh.orbit_xy, (float(east), float(north)))))


def _circle(s: MissionState) -> tuple[float, float, float] | None:
    sh = s.shoot
    if len(sh.orbit_xy) < 6:
        return None
    return fit_circle(np.array(sh.orbit_xy))


def level_radius(s: MissionState, params: MissionParams, fitted: float) -> float:
    """The first level's radius, or the cap's circle on the cap level."""
    fr = params.framing
    if not (fr.top_cap and s.level > params.levels):
        return fitted
    if fr.cap_radius_m is not None:
        return fr.cap_radius_m
    return fr.object_half_width_m + 0.5 * fr.cap_clearance_m


def odometry_level_start(
    s: MissionState, obs: Observation, params: MissionParams, pitch: float | None
) -> tuple[MissionState, list[Command]] | None:
    """Start an upper level on odometry (the first level's circle known), the gimbal at the
    photo pitch; None: fly it on the markers."""
    if s.level < 2 or params.framing.upper_guidance != "odometry" or _where(obs) is None:
        return None
    if _circle(s) is None:
        return None
    s = replace(
        s,
        phase="orbit",
        baseline=replace(s.baseline, level_height_m=obs.height_m),
        # a resumed sortie's level counts the heading its earlier sorties flew (shoot.py)
        level_start_heading=s.heading_total - s.shoot.resume_heading,
        shoot=replace(
            s.shoot, odometry_level=s.level, resume_heading=0.0, odometry_ramp_t_s=obs.t_s
        ),
        decision=f"level {s.level} on odometry",
    )
    cmds: list[Command] = [SetGimbal(pitch=pitch)] if pitch is not None else []
    s, more = fly_odometry(s, obs, params)
    return s, cmds + more


def _ramp(t_s: float, ramp_s: float) -> float:
    """The share of the orbit's speed ``t_s`` after the start of a ramp of ``ramp_s``.

    >>> _ramp(0.0, 3.0), _ramp(1.5, 3.0), _ramp(9.0, 3.0), _ramp(0.0, 0.0)
    (0.0, 0.5, 1.0, 1.0)
    """
    if ramp_s <= 0:
        return 1.0
    return min(max(t_s / ramp_s, 0.0), 1.0)


def fly_odometry(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    """One step of the orbit on the position estimate: the tangential speed of the servo, a
    radial correction to the first level's radius and a yaw that faces the circle's centre."""
    circle, where = _circle(s), _where(obs)
    assert circle is not None and where is not None
    cx, cy, fitted = circle
    radius = level_radius(s, params, fitted)
    px, py = where
    r = math.hypot(px - cx, py - cy)
    to_centre = math.atan2(cy - py, cx - px)
    heading_error = wrap_angle(to_centre - obs.yaw)
    servo = params.servo
    k = loop_gain_per_s(params)
    b = s.baseline
    near = b.target_distance_m if math.isfinite(b.target_distance_m) else radius
    v_t = servo_speed_m_s(params, radius, obs.height_m, near)
    ramp_t = s.shoot.odometry_ramp_t_s
    if abs(r - radius) > _TRANSFER_M or not math.isfinite(ramp_t):
        ramp_t = obs.t_s  # to the level's circle first (the cap's is smaller), no photo on the way
        s = replace(s, shoot=replace(s.shoot, odometry_ramp_t_s=ramp_t))
    v_t *= _ramp(obs.t_s - ramp_t, params.framing.odometry_ramp_s)
    feedforward = v_t / radius
    correction = max(-servo.max_correction_rate, min(servo.max_correction_rate, k * heading_error))
    yaw_rate = max(-servo.max_yaw_rate, min(servo.max_yaw_rate, feedforward + correction))
    lim = min(servo.max_correction_m_s, params.max_speed_m_s)
    forward = max(-lim, min(lim, k * (r - radius)))
    cmds: list[Command] = [
        Velocity(
            forward_m_s=forward,
            left_m_s=-v_t,
            up_m_s=hold_height(s, obs, params),
            yaw_rate_rad_s=yaw_rate,
        )
    ]
    decision = (
        f"odometry: heading {math.degrees(heading_error):+.1f} deg, radius {r - radius:+.3f} m"
    )
    aimed = v_t > 0 and abs(heading_error) <= params.framing.odometry_shot_heading
    s, wait = shot_due(s, obs, params, yaw_rate) if aimed else (s, None)
    if wait is not None:
        cmds.append(Capture(delay_s=wait))
        decision += f"; capture #{s.images}"
    return replace(s, decision=decision), cmds

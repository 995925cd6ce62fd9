"""The servo controller: a continuous closed loop at the video frame rate on the metric estimate,
photos taken while moving, each timed to the moment it is due (docs/mission.md)."""

from __future__ import annotations

import math
from dataclasses import replace

from orbitscan.core.guidance.drift import DRIFT_PARAMS, update_drift
from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.mission.commands import Capture, Command, Velocity
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams, ServoParams
from orbitscan.core.mission.rounds import take_photo
from orbitscan.core.mission.shoot import fill_shot
from orbitscan.core.mission.state import MissionState
from orbitscan.core.mission.velocity_frame import TURN_PARAMS, body_command, update_turn
from orbitscan.core.photogrammetry import max_speed_for_blur

__all__ = [
    "clip",
    "feedforward_velocity",
    "fly_servo",
    "guided_speed_limit_m_s",
    "held_distance_m",
    "hold_height",
    "loop_gain_per_s",
    "servo_speed_m_s",
    "shot_due",
    "shot_owed",
    "station_heading",
]


_MAX_AXIS_TURN = math.radians(30.0)  # the camera axis's error that the commands are turned by


def clip(x: float, lim: float) -> float:
    """``x`` within [-lim, lim]."""
    return max(-lim, min(lim, x))


def loop_gain_per_s(params: MissionParams) -> float:
    """The servo loop's proportional gain (1/s): ``loop_gain`` per control period, at most
    1 / ``min_time_constant_s``."""
    servo = params.servo
    return min(servo.loop_gain / params.control_period_s, 1.0 / servo.min_time_constant_s)


def servo_speed_m_s(
    params: MissionParams,
    orbit_radius_m: float,
    height_m: float,
    distance_m: float,
    step_angle: float | None = None,
    slack: float = 0.0,
) -> float:
    """Lateral speed: one heading step (``step_angle``, default the params') on a path of
    radius ``orbit_radius_m`` per photo interval (plus margin and ``slack``, fractions of the
    interval), within the blur bound."""
    camera = params.camera
    spacing = (params.step_angle if step_angle is None else step_angle) * orbit_radius_m
    # shots are timed between frames (see fly_servo), so a step takes one photo interval plus
    # margin
    shot_period = camera.min_photo_interval_s * (1.0 + params.servo.interval_margin + slack)
    v = spacing / (shot_period + 1e-9)
    # blur_px = v * t_exp / GSD, GSD at the nearest viewed point (the trajectory)
    gsd = math.hypot(height_m, distance_m) / camera.still_fx_px
    v_blur = max_speed_for_blur(gsd, camera.exposure_s, camera.blur_max_px)
    return min(v, v_blur, params.max_speed_m_s)


def guided_speed_limit_m_s(params: MissionParams, distance_m: float) -> float:
    """The fastest the orbit flies on the markers (m/s): ``servo.max_frame_travel_frac`` of
    the held distance ``distance_m`` per control period, the frames the guidance sees. Planned
    from the photo interval alone, a 0.7 s camera (mavic3e) flew 2 m/s 2 m from the ring: the
    view moved 0.5 m between two frames and the markers were lost after 2 photos."""
    limit = params.servo.max_frame_travel_frac * distance_m / params.control_period_s
    return limit if math.isfinite(limit) and limit > 0 else math.inf


def _gusty(s: MissionState) -> bool:
    """Whether the air is measured gusty (the drift memory's switch, from the odometry): photos
    are then taken on station (``station_heading``) on a slower orbit."""
    return s.drift is not None and s.drift.active


def _slack(s: MissionState, params: MissionParams) -> float:
    """The shot period's slack (a fraction of the photo interval) for the waits on station."""
    return params.servo.station_slack if _gusty(s) else 0.0


def _servo_step(params: MissionParams, s: MissionState) -> float:
    """Heading between servo shots (rad): the angular step, or a given L on the orbit radius."""
    if params.lateral_step_m is not None and math.isfinite(s.baseline.orbit_radius_m):
        return params.lateral_step_m / s.baseline.orbit_radius_m
    return params.step_angle


def hold_height(s: MissionState, obs: Observation, params: MissionParams) -> float:
    """Climb rate (m/s) that keeps the level's height."""
    target = s.baseline.level_height_m
    if not math.isfinite(target):
        return 0.0
    return clip(
        (target - obs.height_m) / params.servo.height_time_constant_s, params.servo.max_up_m_s
    )


def feedforward_velocity(s: MissionState, obs: Observation, params: MissionParams) -> Velocity:
    """The orbit on the start's radius without corrections (coasting through a dropout)."""
    b = s.baseline
    v_t = min(
        servo_speed_m_s(
            params,
            b.orbit_radius_m,
            obs.height_m,
            b.target_distance_m,
            _servo_step(params, s),
            _slack(s, params),
        ),
        guided_speed_limit_m_s(params, b.target_distance_m),
    )
    radius = b.orbit_radius_m
    yaw_rate = v_t / radius if math.isfinite(radius) and radius > 0 else 0.0
    return Velocity(left_m_s=-v_t, up_m_s=hold_height(s, obs, params), yaw_rate_rad_s=yaw_rate)


def fly_servo(
    s: MissionState, obs: Observation, params: MissionParams, est: TrajectoryEstimate
) -> tuple[MissionState, list[Command]]:
    """One servo step: the velocity setpoint, and a photo when one is due before the next
    frame."""
    servo = params.servo
    k = loop_gain_per_s(params)
    b = s.baseline
    radius = b.orbit_radius_m
    if est.curvature_per_m > 0:
        # local radius of the camera path: trajectory radius plus the held distance
        local = 1.0 / est.curvature_per_m + b.target_distance_m
        radius = local if local < servo.local_radius_max_frac * b.orbit_radius_m else radius
    # shots are due by heading: plan the speed on the local radius, so that the feed-forward
    # yaw rate turns one step per shot period wherever the curvature differs from the start's
    # (on the start radius an 8-ball circle ran 6 % slow, an ellipse's tight ends fast)
    step = _servo_step(params, s)
    v_t = min(
        servo_speed_m_s(params, radius, obs.height_m, b.target_distance_m, step, _slack(s, params)),
        guided_speed_limit_m_s(params, b.target_distance_m),
    )
    feedforward = v_t / radius if math.isfinite(radius) and radius > 0 else 0.0
    correction = clip(k * est.heading_error, servo.max_correction_rate)
    yaw_rate = clip(feedforward + correction, servo.max_yaw_rate)
    err = est.distance_error_m if math.isfinite(est.distance_error_m) else 0.0
    s, turn = _command_turn(s, obs, est)
    drift = update_drift(  # gusts; the odometry's forward is the one flown
        s.drift,
        est.distance_error_m,
        obs.t_s,
        DRIFT_PARAMS,
        position_m=obs.position_m,
        yaw=obs.yaw - turn,
    )
    forward = clip(
        k * err - drift.feedback_m_s(DRIFT_PARAMS),
        min(servo.max_correction_m_s, params.max_speed_m_s),
    )
    s = replace(s, drift=drift.commanded(forward))
    up = hold_height(s, obs, params)
    # flown along the ring's normal and tangent, not the camera's axis and its left (at the
    # start the camera can look 19 deg off the normal with a 10 deg compass bias)
    fwd_sent, left_sent = body_command(forward, -v_t, turn - clip(_off_radial(est), _MAX_AXIS_TURN))
    cmds: list[Command] = [
        Velocity(forward_m_s=fwd_sent, left_m_s=left_sent, up_m_s=up, yaw_rate_rad_s=yaw_rate)
    ]
    decision = f"servo: heading {math.degrees(est.heading_error):+.1f} deg, distance {err:+.3f} m"
    first = _first_of_job(s)
    # photos on station; early on it only in gusty air, whose orbit has the slack for it
    station = est.distance_error_m
    if _aimed(s, params, est):
        s, wait = shot_due(s, obs, params, yaw_rate, station, early=drift.active)
    else:
        wait = None
    if _off_station(station, servo):
        decision += "; off station"  # a photo due waits (station_heading)
    if wait is not None and first:
        # the round counts from its first photo, however long that photo waited to be aimed
        s = replace(s, level_start_heading=s.heading_at_shot)
    if wait is not None:
        cmds.append(Capture(delay_s=wait))
        decision += f"; capture #{s.images}" + (f" in {wait:.2f} s" if wait > 0 else "")
    return replace(s, decision=decision), cmds


def _command_turn(
    s: MissionState, obs: Observation, est: TrajectoryEstimate
) -> tuple[MissionState, float]:
    """The state with the frame's map pose in the velocity-frame fit, and the turn (rad) the
    autopilot gives a body command now (core/mission/velocity_frame.py): the map frame's angle
    from the position estimate less the frame's yaw correction. 0 without the map: a constant
    compass bias then turns the tangential speed (at 10 deg a steady ~5 cm distance error)."""
    m = s.marker_map
    if not isinstance(m, MarkerMap) or obs.position_m is None:
        return s, 0.0
    fit = s.velocity_turn
    if est.model == "map":
        fit = update_turn(fit, obs.position_m, m.correction, TURN_PARAMS)
        s = replace(s, velocity_turn=fit)
    if fit is None:
        return s, 0.0
    return s, fit.angle(TURN_PARAMS) - m.correction[2]


def _off_radial(est: TrajectoryEstimate) -> float:
    """The camera axis's angle (rad, counter-clockwise) to the direction of the centre of the
    ring's local circle: the heading error at the crossing, which is ``1 + kappa x`` times as
    large (the crossing slides along the ring as the camera turns)."""
    kappa = max(est.curvature_per_m, 0.0)
    h = est.heading_error
    return math.atan2(math.sin(h), math.cos(h) + kappa * est.distance_m)


def held_distance_m(est: TrajectoryEstimate) -> float:
    """The distance (m) a servo orbit holds, from its start frame: the distance along the camera
    axis to the ring turned into the distance to the ring's nearest point, on a local circle of
    the estimate's curvature (a straight ring for 0). The servo holds the along-axis distance
    while it faces the ring (0.1 deg RMS), but the start pose is flown on the compass: with a
    10 deg bias the start frame looked 19 deg off the ring's normal and read 7 cm too far, an
    orbit 7 cm out all round.

    >>> est = TrajectoryEstimate(heading_error=math.radians(60.0), distance_m=2.0,
    ...     distance_error_m=0.0, heading_sigma=0.0, distance_sigma_m=0.0,
    ...     curvature_per_m=0.0, n_used=3, model="map")
    >>> round(held_distance_m(est), 6)  # a straight ring: the axis's distance times cos 60
    1.0
    """
    x, kappa = est.distance_m, max(est.curvature_per_m, 0.0)
    cos_h = math.cos(est.heading_error)
    # camera to the local circle's centre, minus its radius, written without 1/kappa
    return (kappa * x * x + 2.0 * x * cos_h) / (
        math.sqrt(max(kappa * kappa * x * x + 2.0 * kappa * x * cos_h + 1.0, 0.0)) + 1.0
    )


def shot_owed(s: MissionState, params: MissionParams) -> bool:
    """Whether a servo photo due within the round's heading is still to be taken: the round
    then goes on until it is, at most half a step past its due heading. Without this the
    round's end and a photo due at it (an overlap of a whole number of steps, or 0) raced
    within one frame, and a resumed sortie lost its level's last photo when the end won."""
    if params.controller != "servo" or s.images == 0:
        return False
    step = _servo_step(params, s)
    due = s.heading_at_shot + step - s.level_start_heading
    turned = s.heading_total - s.level_start_heading
    return due <= params.round_angle + 1e-9 and turned < due + 0.5 * step


def _first_of_job(s: MissionState) -> bool:
    """Whether the next photo is the job's first of the round: none taken in this sortie and
    none by an earlier one on this level (a resumed level is under way)."""
    return s.images == 0 and not any(s.shoot.covered)


def _aimed(s: MissionState, params: MissionParams, est: TrajectoryEstimate) -> bool:
    """False while the round's first photo waits for the camera to face the markers within
    ``servo.first_shot_heading``, at most until half a step has turned, and to be on station
    (``station_heading``), at most ``servo.station_first_steps``. The start pose is flown
    on the drifting position estimate and compass: the first photo, shot at once, was 0.7 deg
    off in-process and 2.1 deg over the SITL while the others were 0.11-0.12 deg RMS. While the
    camera is more than ``first_shot_max_heading`` off, the turn is its aim, not the orbit's
    progress, and the photo waits on (up to ``first_shot_max_turn``)."""
    if not _first_of_job(s):
        return True
    servo, step = params.servo, _servo_step(params, s)
    turned = s.heading_total - s.level_start_heading
    off = abs(est.heading_error)
    aimed = (
        off <= servo.first_shot_heading
        or turned >= servo.first_shot_max_turn
        or (turned >= 0.5 * step and off <= servo.first_shot_max_heading)
    )
    # and on station, at most station_first_steps: a gust at the start held seed 0's
    # circle10-magenta-gusty and ellipse14-red-gusty 10-14 cm in for 1.2 steps (the first
    # photo 13 and 11 cm off); the calm circles' first frames were within 1.4 cm
    near = (
        not _off_station(est.distance_error_m, servo) or turned >= servo.station_first_steps * step
    )
    return aimed and near


def station_heading(
    error_m: float | None, step: float, servo: ServoParams, early: bool = True
) -> float:
    """How far past its due heading (rad; < 0: before it) a servo photo is taken, for the
    camera's distance: ``station_window`` of a ``step`` (rad) before it when the frame's distance
    error ``error_m`` (m, estimated minus held) is within ``station_tolerance_m`` (on station;
    0 unless ``early``), as far after it when it is not (the photo waits for the gust's swing to
    bring the camera back, at most that long); 0 without an error (no estimate).

    In 6 m/s gusts the camera swings ~7 cm RMS about the held distance (correlated over ~1 s),
    and the frame's estimate follows the truth within 0.9 cm RMS (correlation 0.99 on
    circle10-magenta-gusty and ellipse13-blue-gusty, seed 0).

    >>> from orbitscan.core.mission.params import ServoParams
    >>> p = ServoParams(station_tolerance_m=0.05, station_window=0.4)
    >>> station_heading(0.02, 1.0, p), station_heading(-0.08, 1.0, p), station_heading(None, 1.0, p)
    (-0.4, 0.4, 0.0)
    >>> station_heading(0.02, 1.0, p, early=False)
    0.0
    """
    if error_m is None or not math.isfinite(error_m):
        return 0.0
    window = servo.station_window * step
    if _off_station(error_m, servo):
        return window
    return -window if early else 0.0


def _off_station(error_m: float | None, servo: ServoParams) -> bool:
    """Whether a distance error (m; None or NaN: unknown, not off) is beyond the tolerance,
    with the station window on (``station_window`` > 0)."""
    if error_m is None or not math.isfinite(error_m) or servo.station_window <= 0:
        return False
    return abs(error_m) > servo.station_tolerance_m


def shot_due(
    s: MissionState,
    obs: Observation,
    params: MissionParams,
    yaw_rate: float,
    station_error_m: float | None = None,
    early: bool = True,
) -> tuple[MissionState, float | None]:
    """The photo due before the next frame, counted, and its delay (s); None when none is.

    The next shot is due one step after this one's schedule (not after where it fired, so a
    late shot does not stretch the spacing round after round) and one photo interval after the
    last photo. Waiting for the first frame after that made every shot up to a period late
    (2.25 s for a 2 s camera at 4 Hz): a shot due before the next frame is timed, from the yaw
    rate just commanded, to the moment it is due. With ``station_error_m`` (m, the frame's
    distance error) a photo after the first is taken on station: its due heading moves by
    ``station_heading`` (later off station; earlier on it if ``early``: gusty air).
    """
    step_angle = _servo_step(params, s)
    if s.shoot.filling and s.shoot.level == s.level:
        # the round is over: shoot only at the sectors still without a good photo
        fill = fill_shot(s.shoot, obs.yaw, yaw_rate, obs.t_s - s.t_last_photo_s, params)
        if fill is None:
            return s, None
        s = replace(s, shoot=replace(s.shoot, fill_shots=s.shoot.fill_shots + 1))
        return take_photo(s, None, delay_s=fill), fill
    if s.images == 0:
        wait = 0.0
    else:
        to_go = s.heading_at_shot + step_angle - s.heading_total
        to_go += station_heading(station_error_m, step_angle, params.servo, early)
        wait_heading = 0.0 if to_go <= 0 else (to_go / yaw_rate if yaw_rate > 1e-6 else math.inf)
        interval = params.camera.min_photo_interval_s
        wait = max(wait_heading, s.t_last_photo_s + interval - obs.t_s, 0.0)
    # video_period_s <= control_period_s (checked in MissionParams)
    period = params.control_period_s
    timed = params.video_period_s if params.video_period_s is not None else period
    if not wait < timed:
        return s, None
    late = s.heading_total - (s.heading_at_shot + step_angle)
    scheduled = None if s.images == 0 or late > step_angle else s.heading_at_shot + step_angle
    return take_photo(s, scheduled, delay_s=wait), wait

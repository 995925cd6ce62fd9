"""One step of the mission: ``step(state, observation, params) -> (state, commands)``.

The order of a step: heading bookkeeping, safety (abort, battery, wind), the climb, the frame's
estimates (lost markers when none is usable), the baseline at a level's start, the end of a
round, then the controller (``servo`` or ``paper``).
"""

from __future__ import annotations

import math
from dataclasses import replace

from orbitscan.core.frames import wrap_angle
from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.guidance.results import (
    AlphaEstimate,
    EstimationFailure,
    TrajectoryEstimate,
    YtEstimate,
)
from orbitscan.core.guidance.segment import estimate_alpha, estimate_yt
from orbitscan.core.guidance.tangent import distance_gain_m_per_px, tangent_alpha, tangent_yt
from orbitscan.core.guidance.trajectory import estimate_trajectory
from orbitscan.core.mission.approach import approach_standoff, usable_standoff
from orbitscan.core.mission.commands import Capture, Command
from orbitscan.core.mission.mapped import map_frame
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.odometry_orbit import (
    fly_odometry,
    level_radius,
    odometry_level_start,
    record_orbit_point,
)
from orbitscan.core.mission.paper import fly_paper, view_alpha_gain
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.recovery import (
    check_safety,
    estimate_jumped,
    lost_markers,
    markers_found,
)
from orbitscan.core.mission.rounds import climb, count_crossings, finish_round
from orbitscan.core.mission.servo import fly_servo, held_distance_m, shot_owed
from orbitscan.core.mission.shoot import (
    band_in_view,
    coverage_pending,
    level_params,
    photo_pitch,
)
from orbitscan.core.mission.state import MissionState

__all__ = ["step"]

_SAME_PITCH = math.radians(0.5)  # a photo this near its pitch is taken without a tilt


def step(
    state: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    """Advance the mission by one analysed frame.

    Parameters
    ----------
    state : MissionState
        From :func:`~orbitscan.core.mission.state.initial_state` or the previous call.
    obs : Observation
        The frame's marker centres (pixels, in ``obs.intrinsics``) and the vehicle's report.
    params : MissionParams

    Returns
    -------
    (MissionState, list of Command)
        Commands to execute in order before the next frame. ``state.decision`` says why.
    """
    if state.phase in ("landing", "done"):
        return replace(state, t_s=obs.t_s, decision="landed"), []
    s = _advance(state, obs)
    dt_s = max(0.0, obs.t_s - state.t_s) if state.yaw_prev is not None else 0.0
    s, cmds = check_safety(s, obs, params, dt_s)
    if cmds is not None:
        return s, cmds
    if s.phase == "climb":
        return climb(s, obs, params)
    if s.level >= 2 and s.phase in ("start", "orbit"):
        odometry = _odometry_level(s, obs, params)
        if odometry is not None:
            return odometry

    geom = _geometry(obs, params)
    if isinstance(geom, EstimationFailure):
        return lost_markers(s, obs, params, geom.reason)
    s, unusable = _read_frame(s, obs, params, geom)
    if unusable is not None:
        return lost_markers(s, obs, params, unusable)
    est = s.estimate
    if isinstance(est, TrajectoryEstimate):
        jumped = estimate_jumped(s, obs, params, est)
        if jumped is not None:
            return lost_markers(s, obs, params, jumped)
    s = markers_found(s, obs, est)
    if isinstance(est, TrajectoryEstimate):
        s = count_crossings(s, est)

    if s.phase == "start":
        assert isinstance(est, TrajectoryEstimate)
        approached = approach_standoff(s, obs, params, est)
        if approached is not None:
            return approached
        return _framed(*_baseline(s, obs, params, est, geom, s.y_t), obs, params)
    s, finished = _round_end(s, obs, params)
    if finished is not None:
        return finished
    if params.controller == "servo":
        assert isinstance(est, TrajectoryEstimate)
        return _framed(*fly_servo(s, obs, params, est), obs, params)
    return _framed(*fly_paper(s, obs, params, geom), obs, params)


def _round_end(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, tuple[MissionState, list[Command]] | None]:
    """The level's end: climb or land once its round is flown and every sector has a good
    photo; while one is missing after the round's heading, the round goes on (filling)."""
    if coverage_pending(s.shoot, s.level, s.heading_total - s.level_start_heading, params):
        # the round's heading is done but a sector has no good photo: fly on to it
        if not s.shoot.filling:
            s = replace(s, shoot=replace(s.shoot, filling=True))
        return s, None
    if shot_owed(s, params):
        return s, None  # the round's last photo first
    return s, finish_round(s, obs, level_params(s.shoot, params))


def _odometry_level(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]] | None:
    """An upper level on the vehicle's odometry (odometry_orbit.py), or None: on the markers."""
    if s.phase == "start":
        return odometry_level_start(s, obs, params, _photo_pitch(s, obs, params))
    if s.shoot.odometry_level != s.level:
        return None
    s, finished = _round_end(s, obs, params)
    if finished is not None:
        return finished
    return fly_odometry(s, obs, params)


def _photo_pitch(s: MissionState, obs: Observation, params: MissionParams) -> float | None:
    # the level's height measured at its start, not this frame's noisy telemetry
    height = s.baseline.level_height_m if s.phase != "start" else obs.height_m
    height = height if math.isfinite(height) else obs.height_m
    distance = s.baseline.orbit_radius_m
    if params.framing.upper_guidance == "odometry" and s.level >= 2:
        distance = level_radius(s, params, distance)  # the cap's own circle
    return photo_pitch(s.level, height, distance, params)


def _framed(
    s: MissionState, cmds: list[Command], obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    """The photos of a multi-level orbit at their level's band pitch (shoot.photo_pitch), and
    where the first level's were taken (the circle upper levels may fly on odometry)."""
    if not any(isinstance(c, Capture) for c in cmds):
        return s, cmds
    s = record_orbit_point(s, obs, params)
    pitch = _photo_pitch(s, obs, params)
    if pitch is None:
        return s, _at_fixed_pitch(cmds, obs, params)
    # without the still's field of view, the video's (a crop of the still: what is in its
    # view is in the photo's too)
    height = s.baseline.level_height_m if math.isfinite(s.baseline.level_height_m) else obs.height_m
    radius = s.baseline.orbit_radius_m
    vfov = params.framing.photo_vfov or obs.intrinsics.vfov
    if band_in_view(s.level, height, radius, obs.gimbal_pitch, vfov, params):
        return s, cmds  # no tilt needed
    return s, [replace(c, gimbal_pitch=pitch) if isinstance(c, Capture) else c for c in cmds]


def _at_fixed_pitch(cmds: list[Command], obs: Observation, params: MissionParams) -> list[Command]:
    """The photos at ``framing.photo_pitch_fixed`` where the guidance flies at another pitch
    (a start near the ring, app/preflight.py: the guidance looks lower, the photos do not)."""
    fixed = params.framing.photo_pitch_fixed
    if fixed is None or abs(obs.gimbal_pitch - fixed) < _SAME_PITCH:
        return cmds
    return [replace(c, gimbal_pitch=fixed) if isinstance(c, Capture) else c for c in cmds]


def _advance(state: MissionState, obs: Observation) -> MissionState:
    """Heading bookkeeping from the compass; what was commanded at the last step moves back."""
    heading_total = state.heading_total
    if state.yaw_prev is not None:
        heading_total += wrap_angle(obs.yaw - state.yaw_prev)
    ps = state.paper
    return replace(
        state,
        t_s=obs.t_s,
        yaw_prev=obs.yaw,
        heading_total=heading_total,
        estimate=None,
        paper=replace(
            ps,
            predicted_prev=ps.predicted_pending,
            alpha_prev=ps.alpha_pending,
            predicted_pending=float("nan"),
            alpha_pending=float("nan"),
            distance_prev=ps.distance_pending,
            distance_pending=False,
        ),
    )


def _geometry(obs: Observation, params: MissionParams) -> ViewGeometry | EstimationFailure:
    try:
        return ViewGeometry(
            intrinsics=obs.intrinsics,
            height_m=obs.height_m,
            gimbal_pitch=obs.gimbal_pitch,
            marker_radius_m=params.marker_radius_m,
        )
    except ValueError as exc:
        return EstimationFailure(reason=f"camera geometry unusable: {exc}")


def _odometry(obs: Observation, params: MissionParams) -> tuple[float, float, float] | None:
    """The motion to move this frame's estimate by: the vehicle's odometry, each part (the
    displacement, the yaw) of size m shrunk by max(0, 1 - (2 sigma / m)^2) against its noise
    sigma (None: no compensation); over a link, the predicted lead to the commands' action
    instead (``obs.lead``, core/mission/latency.py: from velocities, not shrunk)."""
    odometry = params.odometry
    if odometry.latency_compensation and obs.lead is not None:
        return obs.lead
    if not odometry.latency_compensation or obs.motion is None:
        return None
    dx, dy, dyaw = obs.motion

    def shrink(m2: float, sigma: float) -> float:
        return max(0.0, 1.0 - 4.0 * sigma**2 / m2) if m2 > 0 else 0.0

    k = shrink(dx * dx + dy * dy, odometry.odometry_sigma_m)
    ky = shrink(dyaw * dyaw, odometry.odometry_sigma_yaw)
    return (k * dx, k * dy, ky * dyaw)


def _read_frame(
    s: MissionState, obs: Observation, params: MissionParams, geom: ViewGeometry
) -> tuple[MissionState, str | None]:
    """The frame's estimates into the state (metric, alpha, y_T), and why it is unusable for
    this controller and phase (None: usable)."""
    target = s.baseline.target_distance_m
    est = estimate_trajectory(
        obs.markers_uv,
        geom,
        target_distance_m=target if math.isfinite(target) else None,
        params=params.guidance,
        motion=_odometry(obs, params),
    )
    s, est = map_frame(s, obs, params, geom, est, _odometry(obs, params))  # M2: marker map
    alpha = estimate_alpha(obs.markers_uv, obs.intrinsics)
    yt = estimate_yt(obs.markers_uv, obs.intrinsics)
    alpha_value = alpha.alpha if isinstance(alpha, AlphaEstimate) else float("nan")
    yt_value = yt.y_t if isinstance(yt, YtEstimate) else float("nan")
    if (
        params.paper.alpha_model == "tangent"
        and isinstance(est, TrajectoryEstimate)
        and est.model == "circle"
    ):
        # the paper's definitions (§3.3-3.4) on the smooth imaged trajectory through all
        # visible markers, not on whichever two balls the detector found nearest the mid-line
        alpha_value = tangent_alpha(est, geom)
        yt_value = tangent_yt(est, geom)
        alpha = AlphaEstimate(alpha=alpha_value, left_uv=(0.0, 0.0), right_uv=(0.0, 0.0))
        yt = YtEstimate(y_t=yt_value, left_uv=(0.0, 0.0), right_uv=(0.0, 0.0))
    s = replace(s, estimate=est, alpha=alpha_value, y_t=yt_value)
    metric = params.controller == "servo" or s.phase == "start"
    usable = bool(est) if metric else bool(alpha and yt)
    if not usable:
        reason = est.reason if isinstance(est, EstimationFailure) else "no near segment"
        if not alpha:
            reason = getattr(alpha, "reason", reason)
        return s, reason
    if isinstance(est, TrajectoryEstimate) and est.model == "chord" and not params.allow_chord:
        # two balls give a chord whose slope is off by up to half the angle between them, and
        # a missed ball in between makes it a chord to a far one: wait for three
        return s, "only two markers (chord)"
    return s, None


def _baseline(
    s: MissionState,
    obs: Observation,
    params: MissionParams,
    est: TrajectoryEstimate,
    geom: ViewGeometry,
    y_t0: float,
) -> tuple[MissionState, list[Command]]:
    """Record the start pose's distance (and y_T0), then take the first photo."""
    pp = params.paper
    b = s.baseline
    radius = est.path_radius_m
    k_s = pp.k_s_m_per_px
    if k_s is None:
        k_s = distance_gain_m_per_px(geom, y_t0) if math.isfinite(y_t0) else float("nan")
    h = obs.height_m - params.marker_radius_m
    depression = math.atan2(h, est.distance_m)
    level_radius = radius if math.isfinite(radius) else b.orbit_radius_m
    # yawing by psi also slides the crossing point along the curved trajectory, turning its
    # tangent by D * kappa * psi: alpha moves (1 + D kappa) times as much as the yaw
    gain = view_alpha_gain(geom, est) if pp.scale_k_p else 1.0
    gain = gain if math.isfinite(gain) and gain > pp.min_alpha_gain else 1.0
    # a resumed or upper level keeps the distance set; else the plan where it is usable, else
    # what the markers measured here
    target, planned = b.target_distance_m, b.planned
    if not math.isfinite(target):
        plan = usable_standoff(obs, params)
        measured = held_distance_m(est) if params.controller == "servo" else est.distance_m
        target, planned = (measured, False) if plan is None else (plan, True)
    baseline = replace(
        b,
        alpha_gain=gain,
        target_distance_m=target,
        orbit_radius_m=level_radius if math.isfinite(level_radius) else 10.0 * est.distance_m,
        y_t0=y_t0,
        k_s_m_per_px=k_s,
        depression=depression if s.level == 1 else b.depression,
        phi=depression + obs.gimbal_pitch if s.level == 1 else b.phi,
        level_height_m=obs.height_m,
        planned=planned,
    )
    if s.level == 1:
        s = replace(s, shoot=replace(s.shoot, first_height_m=obs.height_m))
    paper = replace(
        s.paper,
        yaw_fit_num=pp.yaw_prior_weight * gain**2,
        yaw_fit_den=pp.yaw_prior_weight * gain**2,
        level_first_heading=float("nan"),
        level_shift_sum=0.0,
        # what corrections leave is in this level's pixels and alpha gain: start again
        correction_scatter_sq=float("nan"),
        distance_scatter_sq=float("nan"),
    )
    s = replace(
        s,
        baseline=baseline,
        paper=paper,
        # a resumed sortie's level counts the heading its earlier sorties flew (shoot.py)
        level_start_heading=s.heading_total - s.shoot.resume_heading,
        shoot=replace(s.shoot, resume_heading=0.0),
        phase="orbit" if params.controller == "servo" else "attitude",
        decision=f"baseline: distance {est.distance_m:.2f} m, y_T0 {y_t0:.1f} px",
    )
    if params.controller == "servo":
        return fly_servo(s, obs, params, replace(est, distance_error_m=0.0))
    # the paper starts with an attitude/distance check like every other shot
    return fly_paper(s, obs, params, geom)

"""The paper's stop-and-go controller (Mentasti & Pedersini 2019, Fig. 2) and what it learns.

Each analysed frame: learn from what the last moves left (the rise of alpha over the move to the
next viewpoint, the scatter corrections leave, the yaw the attitude primitive really turns), then
correct the attitude while alpha is outside its band, then the distance while dy_T is, then take
the photo and move to the next viewpoint. docs/mission.md explains each choice and its measured
effect.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.guidance.tangent import alpha_gain
from orbitscan.core.mission.commands import Capture, Command, Hover, Stick
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams, PaperParams
from orbitscan.core.mission.rounds import take_photo
from orbitscan.core.mission.state import MissionState

__all__ = ["fly_paper", "paper_target_alpha", "paper_yaw_response", "view_alpha_gain"]


def fly_paper(
    s: MissionState, obs: Observation, params: MissionParams, geom: ViewGeometry
) -> tuple[MissionState, list[Command]]:
    """One analysed frame of the stop-and-go loop: learn, then correct or capture and move on."""
    pp = params.paper
    alpha = s.alpha
    gain = _local_alpha_gain(s, geom, pp)
    response = paper_yaw_response(s, pp, gain)
    s = _learn_shift_yaw(s, params, alpha, response)
    s = _sample_shift_scatter(s, obs, pp, alpha)
    s = _sample_correction_scatter(s, pp, alpha, response, gain)
    s, response = _fit_yaw_response(s, pp, alpha, gain, response)
    band = _alpha_band(s, pp, gain)
    confirm = (
        s.phase == "attitude"
        and pp.paper_confirm > 0
        and abs(alpha) > max(pp.paper_confirm, band)
        and not s.paper.confirming
    )
    s = _with_paper(s, confirming=confirm)
    if confirm:
        # far beyond what a shift or a correction leaves: most often the estimate of a sparse
        # ring jumping (an ellipse's ends, 8 balls); look again before turning the drone
        return replace(
            s, decision=f"attitude: alpha {math.degrees(alpha):+.1f} deg: confirm on the next frame"
        ), [Hover()]
    if s.phase == "attitude":
        s, cmds = _correct_attitude(s, pp, alpha, band, response, gain)
        if cmds is not None:
            return s, cmds
        s = replace(s, phase="distance", phase_corrections=0)
    # distance analysis on the same frame (paper §3.1.2)
    dy = s.y_t - s.baseline.y_t0
    s, cmds = _correct_distance(s, obs, pp, dy)
    if cmds is not None:
        return s, cmds
    return _capture_and_move_on(s, params, alpha, dy)


def paper_target_alpha(params: PaperParams, shift_alpha: float) -> float:
    """Where a paper attitude correction aims alpha (rad): ``-min(rise / 2, cap)`` with lead.

    A lateral shift has no yaw (Table 1), so alpha rises by ``shift_alpha`` per shot. Aiming the
    correction at minus half that rise puts the next shot's alpha as far inside
    +-alpha_min as the band allows, so the following shift needs no correction either when the
    rise is below the band width; the cap keeps the aim point inside the band by a margin, so
    that noise does not push it out (another correction) on the negative side.
    """
    if not params.paper_lead or not math.isfinite(shift_alpha):
        return 0.0
    return -min(max(0.5 * shift_alpha, 0.0), params.paper_lead_cap * params.alpha_min)


def paper_yaw_response(s: MissionState, params: PaperParams, gain: float | None = None) -> float:
    """d(alpha)/d(commanded yaw) the paper loop uses: the geometry's ``gain`` (default the start
    view's) times the measured factor, which is kept within yaw_response_min..max."""
    g = s.baseline.alpha_gain if gain is None else gain
    fit = s.paper
    if not (math.isfinite(fit.yaw_fit_num) and fit.yaw_fit_den > 0):
        return g
    factor = fit.yaw_fit_num / fit.yaw_fit_den
    return g * min(max(factor, params.yaw_response_min), params.yaw_response_max)


def view_alpha_gain(geom: ViewGeometry, est: TrajectoryEstimate) -> float:
    """d(alpha)/d(yaw) of a view: the image slope's gain at the estimate's distance, times
    (1 + D kappa), since yawing by psi also slides the crossing point along the curved
    trajectory and turns its tangent by D * kappa * psi."""
    return alpha_gain(geom, est.distance_m) * (1.0 + est.distance_m * est.curvature_per_m)


def _with_paper(s: MissionState, **changes: Any) -> MissionState:
    return replace(s, paper=replace(s.paper, **changes))


def _spacing(params: MissionParams, s: MissionState) -> float:
    """The lateral shift L (m): given, or one angular step on the estimated orbit radius."""
    return params.lateral_step_m or params.step_angle * s.baseline.orbit_radius_m


def _local_alpha_gain(s: MissionState, geom: ViewGeometry, params: PaperParams) -> float:
    """d(alpha)/d(yaw) of this frame's view: the local curvature of the trajectory (an
    ellipse's end turns alpha up to ~1.4 x as fast as its sides), else the start view's."""
    est = s.estimate
    start = s.baseline.alpha_gain
    if not (
        params.scale_k_p
        and isinstance(est, TrajectoryEstimate)
        and est.model == "circle"
        and est.curvature_per_m > 0
    ):
        return start
    g = view_alpha_gain(geom, est)
    lo, hi = params.local_gain_min_frac, params.local_gain_max_frac
    return g if math.isfinite(g) and lo * start < g < hi * start else start


def _scatter_cap(params: PaperParams) -> float:
    """Widest alpha band the scatter makes (rad): paper_confirm, at least a few alpha_min."""
    return max(params.paper_confirm, params.scatter_cap_alpha_min * params.alpha_min)


def _alpha_prior(params: PaperParams) -> float:
    """Prior of alpha's scatter (rad^2): the paper's band is 1.5 of its rms."""
    return (params.alpha_min / params.paper_scatter_band) ** 2 if params.paper_scatter_band else 0.0


def _dy_limit(params: PaperParams, obs: Observation) -> float:
    """The paper's distance band (px): 5 % of the image height."""
    return params.dy_min_frac * obs.intrinsics.height_px


def _dy_prior(params: PaperParams, obs: Observation) -> float:
    """Prior of dy_T's scatter (px^2): the paper's 5 % is 1.5 of its rms."""
    limit = _dy_limit(params, obs)
    return (limit / params.paper_scatter_band) ** 2 if params.paper_scatter_band else 0.0


def _scatter_mean(old: float, sample: float, prior: float, params: PaperParams) -> float:
    """Exponential mean of a squared residual (weight ``scatter_rate``), starting from
    ``prior``; one sample is clipped at scatter_clip_sq x the mean so far."""
    mean = prior if not math.isfinite(old) else old
    if mean > 0:
        sample = min(sample, params.scatter_clip_sq * mean)
    return (1.0 - params.scatter_rate) * mean + params.scatter_rate * sample


def _learn_shift_yaw(
    s: MissionState, params: MissionParams, alpha: float, response: float
) -> MissionState:
    """The frame after a move to the next viewpoint: learn how much such a move turns alpha."""
    pp, ps = params.paper, s.paper
    if not (
        ps.after_shift
        and math.isfinite(ps.alpha_at_shot)
        and math.isfinite(alpha)
        and (pp.shift_yaw == "none" or ps.shift_yaw_base > 0)
    ):
        return s
    # how much one move to the next viewpoint turns alpha; without its yaw (Table 1) the
    # prior is the geometry's: a shift L needs a yaw of L / R, which alpha shows
    # alpha_gain times. With the yaw the rise left over says how much more it needs
    rise = alpha - ps.alpha_at_shot
    prior = s.baseline.alpha_gain * _spacing(params, s) / s.baseline.orbit_radius_m
    if not abs(rise) <= pp.shift_rise_max * prior:
        return s  # far more than any shift turns (a gust, a glitch): not learnt from
    if pp.shift_yaw == "none":
        mean = prior if not math.isfinite(ps.shift_alpha) else ps.shift_alpha
        w = pp.shift_alpha_rate
        return _with_paper(s, shift_alpha=(1.0 - w) * mean + w * rise)
    # the yaw the last shift needed, as a multiple of the geometric L / R it was based on
    need = (ps.shift_yaw_used + rise / response) / ps.shift_yaw_base
    w = pp.shift_yaw_rate
    scale = (1.0 - w) * ps.shift_yaw_scale + w * need
    return _with_paper(s, shift_yaw_scale=min(max(scale, 0.0), pp.max_shift_yaw_scale))


def _sample_shift_scatter(
    s: MissionState, obs: Observation, params: PaperParams, alpha: float
) -> MissionState:
    """The frame after the move to the next viewpoint: what it left of alpha beyond the rise
    expected of it (none once its yaw is learnt; the learnt rise of a bare shift), and of dy_T
    (a move along the orbit keeps the distance); a sample every shot, so a band that stopped
    corrections still follows the conditions."""
    ps = s.paper
    if ps.after_shift and math.isfinite(alpha) and abs(alpha) <= _scatter_cap(params):
        expected = ps.shift_alpha if params.shift_yaw == "none" else 0.0
        rise = alpha - ps.alpha_at_shot - (expected if math.isfinite(expected) else 0.0)
        if math.isfinite(rise):
            ps = replace(
                ps,
                correction_scatter_sq=_scatter_mean(
                    ps.correction_scatter_sq, rise**2, _alpha_prior(params), params
                ),
            )
        d_dy = s.y_t - s.baseline.y_t0 - ps.dy_at_shot
        if math.isfinite(d_dy):
            ps = replace(
                ps,
                distance_scatter_sq=_scatter_mean(
                    ps.distance_scatter_sq, d_dy**2, _dy_prior(params, obs), params
                ),
            )
    return replace(s, paper=replace(ps, after_shift=False))


def _sample_correction_scatter(
    s: MissionState, params: PaperParams, alpha: float, response: float, gain: float
) -> MissionState:
    """The frame after a correction: what it left unexplained (alpha now against the alpha the
    fitted response predicted), for the band; an alpha beyond paper_confirm is most often an
    estimate glitch and is looked at again instead."""
    ps = s.paper
    if not (
        math.isfinite(ps.predicted_prev)
        and math.isfinite(alpha)
        and abs(alpha) <= _scatter_cap(params)
    ):
        return s
    left = (ps.alpha_prev - alpha - ps.predicted_prev * response / gain) ** 2
    return _with_paper(
        s,
        correction_scatter_sq=_scatter_mean(
            ps.correction_scatter_sq, left, _alpha_prior(params), params
        ),
    )


def _fit_yaw_response(
    s: MissionState, params: PaperParams, alpha: float, gain: float, response: float
) -> tuple[MissionState, float]:
    """The frame after a correction: how much alpha the commanded yaw turned, against what the
    geometry predicted, into the fit of the response; with the response it now gives."""
    ps = s.paper
    if not (
        params.learn_yaw_response and math.isfinite(ps.predicted_prev) and math.isfinite(alpha)
    ):
        return s, response
    # a pair that disagrees by more than its own size (or yaw_fit_tolerance) holds an estimate
    # glitch on one side (one such pair had pushed the fit to its bound)
    d_alpha = ps.alpha_prev - alpha
    u = ps.predicted_prev
    if not abs(d_alpha - u) <= max(abs(u), params.yaw_fit_tolerance):
        return s, response
    s = _with_paper(s, yaw_fit_num=ps.yaw_fit_num + u * d_alpha, yaw_fit_den=ps.yaw_fit_den + u**2)
    return s, paper_yaw_response(s, params, gain)


def _alpha_band(s: MissionState, params: PaperParams, gain: float) -> float:
    """The band alpha must leave before it is corrected (rad).

    alpha_min (the paper's), widened to two sigmas of this estimate where it is less certain
    than that (a sparse ring whose local fit over far balls leaves a large residual: on the
    8-ball ellipse those fits read alpha ~5-10 deg off and every correction on them overshot),
    and to the scatter corrections leave: a correction leaves alpha within about its scatter
    of zero (the position hold's wander over a frame period; measured ~1 deg in calm air,
    ~3.5 deg in 6 m/s gusts), and correcting an alpha inside that chases noise at another
    analysis each. Never wider than paper_confirm (beyond it an alpha is looked at again, then
    corrected), and an alpha beyond that is not taken as a sample of the scatter.
    """
    est = s.estimate
    sigma = est.heading_sigma * gain if isinstance(est, TrajectoryEstimate) else 0.0
    band = max(params.alpha_min, params.paper_sigma_band * sigma)
    scatter_sq = s.paper.correction_scatter_sq
    if math.isfinite(scatter_sq):
        wide = params.paper_scatter_band * math.sqrt(scatter_sq)
        band = max(band, min(wide, _scatter_cap(params)))
    return band


def _correct_attitude(
    s: MissionState,
    params: PaperParams,
    alpha: float,
    band: float,
    response: float,
    gain: float,
) -> tuple[MissionState, list[Command] | None]:
    """The paper's law psi = k_P * alpha (§3.3, eq. 2) as a yaw primitive; no commands (None)
    when alpha is inside its band or this shot's corrections are used up.

    Triggered by |alpha| beyond the band on the image slope; k_P acts on the yaw error alpha
    implies in this view (alpha divided by d alpha / d psi, as k_S is scaled by the geometry),
    and with lead the correction aims at paper_target_alpha instead of zero.
    """
    # a shift that turns by the orbit's yaw leaves no rise to lead (its mean is learnt)
    rise = s.paper.shift_alpha if params.shift_yaw == "none" else 0.0
    target = paper_target_alpha(params, rise)
    psi = 0.0
    if abs(alpha) > band:
        psi = params.k_p / response * (alpha - target)
    if not (psi != 0.0 and s.phase_corrections < params.max_corrections):
        return s, None
    stick = Stick(yaw=-math.copysign(params.yaw_opt, psi), duration_s=abs(psi) / params.yaw_opt)
    s = replace(
        s,
        corrections=s.corrections + 1,
        phase_corrections=s.phase_corrections + 1,
        paper=replace(s.paper, predicted_pending=psi * gain, alpha_pending=alpha),
        decision=f"attitude: alpha {math.degrees(alpha):+.1f} deg -> yaw {math.degrees(psi):+.1f} deg",
    )
    return s, [stick]


def _correct_distance(
    s: MissionState, obs: Observation, params: PaperParams, dy: float
) -> tuple[MissionState, list[Command] | None]:
    """The paper's distance move k_S * dy_T (§3.4) as a pitch primitive; no commands (None)
    when dy_T is inside its band (5 % of the image, widened to the scatter distance moves
    leave, at most twice that) or this shot's corrections are used up."""
    limit = _dy_limit(params, obs)
    ps = s.paper
    if ps.distance_prev and math.isfinite(dy):
        # the frame after a distance move, which aimed dy_T at zero: what it left
        ps = replace(
            ps,
            distance_scatter_sq=_scatter_mean(
                ps.distance_scatter_sq, dy**2, _dy_prior(params, obs), params
            ),
        )
        s = replace(s, paper=ps)
    if math.isfinite(ps.distance_scatter_sq):
        wide = params.paper_scatter_band * math.sqrt(ps.distance_scatter_sq)
        limit = max(limit, min(wide, params.distance_band_cap * limit))
    if not (abs(dy) > limit and s.phase_corrections < params.max_corrections):
        return s, None
    move = -s.baseline.k_s_m_per_px * dy  # row grows downwards: a lower P_T is nearer -> back off
    stick = Stick(
        pitch=math.copysign(params.pitch_opt, move), duration_s=abs(move) / params.pitch_opt
    )
    s = replace(
        s,
        corrections=s.corrections + 1,
        phase_corrections=s.phase_corrections + 1,
        paper=replace(ps, distance_pending=True),
        decision=f"distance: dy_T {dy:+.1f} px -> move {move:+.2f} m",
    )
    return s, [stick]


def _learn_shift_duration(s: MissionState, params: MissionParams) -> tuple[MissionState, float]:
    """The stick duration factor of the next shift, and the state counting it.

    Table 1's shift is roll_OPT for L / roll_OPT s; when the vehicle executes less than that
    (lag, brake, wander of its position hold), the round takes more shots than planned. The
    compass says how far the shots so far went per commanded shift: scale the duration so one
    shift advances one step (the yaw corrections keep the heading on the position).
    """
    pp, ps = params.paper, s.paper
    first = ps.level_first_heading if math.isfinite(ps.level_first_heading) else s.heading_total
    if pp.learn_shift and ps.level_shift_sum >= pp.shift_learn_shots:
        done = (s.heading_total - first) / (params.step_angle * ps.level_shift_sum)
        if done > 0:
            ps = replace(
                ps, shift_scale=min(max(1.0 / done, pp.min_shift_scale), pp.max_shift_scale)
            )
    scale = ps.shift_scale
    ps = replace(ps, level_first_heading=first, level_shift_sum=ps.level_shift_sum + scale)
    return replace(s, paper=ps), scale


def _capture_and_move_on(
    s: MissionState, params: MissionParams, alpha: float, dy: float
) -> tuple[MissionState, list[Command]]:
    """Take the photo, then the move to the next viewpoint: the lateral shift L and the yaw the
    orbit turns per shot (after it, in one arc, or none as in Table 1)."""
    pp = params.paper
    s = take_photo(
        replace(
            s,
            phase="attitude",
            paper=replace(s.paper, after_shift=True, alpha_at_shot=alpha, dy_at_shot=dy),
        )
    )
    spacing = _spacing(params, s)
    s, scale = _learn_shift_duration(s, params)
    duration = scale * spacing / pp.roll_opt + pp.shift_lag_s
    decision = f"capture #{s.images} (alpha {math.degrees(alpha):+.1f} deg, dy_T {dy:+.1f} px); shift {spacing:.2f} m"
    if pp.shift_yaw == "none":
        return replace(s, decision=decision), [
            Capture(),
            Stick(roll=pp.roll_opt, duration_s=duration),
        ]
    # the viewpoint after a shift L on the orbit faces the centre again after a yaw of L / R
    # (counter-clockwise for a shift to the right); the rise it leaves corrects that (above)
    # on the local radius of the path (an ellipse turns faster at its ends than at its sides)
    orbit = s.baseline.orbit_radius_m
    radius = orbit
    est = s.estimate
    if isinstance(est, TrajectoryEstimate) and est.model == "circle" and est.curvature_per_m > 0:
        local = est.path_radius_m
        lo, hi = pp.shift_radius_min_frac, pp.shift_radius_max_frac
        radius = local if lo * orbit < local < hi * orbit else radius
    base = spacing / radius
    yaw = s.paper.shift_yaw_scale * base
    s = _with_paper(s, shift_yaw_used=yaw, shift_yaw_base=base)
    decision += f", yaw {math.degrees(yaw):+.2f} deg"
    if pp.shift_yaw == "arc":
        arc = Stick(roll=pp.roll_opt, yaw=-yaw / duration, duration_s=duration)
        return replace(s, decision=decision), [Capture(), arc]
    # the next viewpoint is on the orbit: along the chord to it, half the turn inside the
    # tangent (Table 1's pure tangent shift moves out by L^2 / 2R per shot, ~0.4 m a round)
    shift = Stick(pitch=pp.roll_opt * math.tan(0.5 * yaw), roll=pp.roll_opt, duration_s=duration)
    if yaw <= 0.0:
        return replace(s, decision=decision), [Capture(), shift]
    turn = Stick(yaw=-pp.yaw_opt, duration_s=yaw / pp.yaw_opt)
    return replace(s, decision=decision), [Capture(), shift, turn]

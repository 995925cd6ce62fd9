"""Safety: operator abort and battery reserve (land), wind above the limit (hold, land if it
persists), the drone inside its standoff from the mapped balls (hold, land), estimate glitches
(coasted through) and lost markers (coast, hover, a yaw search sweep around where they were last
seen, land on timeout)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from orbitscan.core.frames import wrap_angle
from orbitscan.core.guidance.results import TrajectoryEstimate
from orbitscan.core.mission.commands import Command, Hover, Stick, Velocity, Warn
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.mission.rounds import land
from orbitscan.core.mission.servo import feedforward_velocity
from orbitscan.core.mission.state import MissionState, WindState
from orbitscan.core.mission.velocity_frame import TURN_PARAMS, in_map

__all__ = ["check_safety", "estimate_jumped", "keep_out", "lost_markers", "markers_found"]


def check_safety(
    s: MissionState, obs: Observation, params: MissionParams, dt_s: float
) -> tuple[MissionState, list[Command] | None]:
    """Abort, battery and wind, judged before the frame is analysed; commands (None: go on).

    ``dt_s`` is the time since the previous frame (0 at the first).
    """
    safety = params.safety
    if obs.abort:
        return land(s, "operator abort")
    if obs.battery_frac < safety.battery_reserve:
        return land(
            s, f"battery {obs.battery_frac:.0%} below the reserve {safety.battery_reserve:.0%}"
        )
    s, span = _mean_wind(s, obs, params, dt_s)
    wind = s.wind.mean_m_s
    # the start phase records the baseline where the drone was put: never hold before it
    judged = span >= safety.wind_average_s and s.phase != "start"
    if judged and wind > safety.wind_limit_m_s:
        since = s.wind.since_s if s.wind.since_s is not None else obs.t_s
        if obs.t_s - since > safety.wind_hold_timeout_s:
            return land(s, f"wind {wind:.1f} m/s above the limit for too long")
        resume = s.resume_phase if s.phase in ("wind_hold", "lost") else s.phase
        s = replace(s, phase="wind_hold", resume_phase=resume, wind=replace(s.wind, since_s=since))
        msg = f"wind {wind:.1f} m/s > limit {safety.wind_limit_m_s:.1f} m/s: holding"
        return replace(s, decision="hold: wind"), [Hover(), Warn(message=msg)]
    if s.phase == "wind_hold":
        s = replace(s, phase=s.resume_phase, wind=replace(s.wind, since_s=None))
    inside = keep_out(s, obs, params)
    if inside is not None:
        return land(s, inside)
    return s, None


def keep_out(s: MissionState, obs: Observation, params: MissionParams) -> str | None:
    """Why the drone is too near the ring to go on (None: it is not), on a single-level orbit
    on the marker map.

    The drone's own position estimate (not the map's corrected pose: with 2-3 balls in view the
    frame's registration can follow the drone inward while the guidance reads the planned
    distance) against the balls seen at least ``keep_out_sightings`` times, in the map's frame
    (the position estimate's at the start, off by the estimate's bias only). Nearer a ball than
    ``keep_out_frac`` of the standoff means the orbit has gone inside its own path.
    """
    safety = params.safety
    m, standoff = s.marker_map, s.baseline.target_distance_m
    if (
        safety.keep_out_frac <= 0
        or m is None
        or obs.position_m is None
        or s.level != 1
        or s.phase in ("start", "climb")
        or not math.isfinite(standoff)
    ):
        return None
    balls = m.positions[m.confirmed(safety.keep_out_sightings)]
    if len(balls) == 0:
        return None
    # in the map's frame: a compass bias turns that frame about the start (velocity_frame.py)
    here = in_map(s.velocity_turn, obs.position_m, TURN_PARAMS)
    nearest = float(np.min(np.hypot(*(balls - np.asarray(here, float)).T)))
    if not nearest < safety.keep_out_frac * standoff:
        return None
    return (
        f"{nearest:.1f} m from a mapped ball, inside {safety.keep_out_frac:.0%} of the "
        f"{standoff:.1f} m standoff: the guidance has lost the ring"
    )


def _mean_wind(
    s: MissionState, obs: Observation, params: MissionParams, dt_s: float
) -> tuple[MissionState, float]:
    """The wind's mean with this sample, and the time its samples span (s).

    Judged on its mean over a few seconds, gusts alone do not stop the mission. The mean is a
    running average over the samples so far until it spans wind_average_s, then an exponential
    one; it is judged only once it spans that window (one gust at the first frame once held the
    drone at the start until it drifted, and the orbit was baselined there).
    """
    w = s.wind
    wind_t0 = obs.t_s if w.t0_s is None else w.t0_s
    span = obs.t_s - wind_t0
    average_s = params.safety.wind_average_s
    a = min(1.0, dt_s / max(min(span, average_s), 1e-9)) if span > 0 else 1.0
    wind = (
        obs.wind_m_s
        if not math.isfinite(w.mean_m_s)
        else w.mean_m_s + a * (obs.wind_m_s - w.mean_m_s)
    )
    return replace(s, wind=WindState(mean_m_s=wind, t0_s=wind_t0, since_s=w.since_s)), span


def estimate_jumped(
    s: MissionState, obs: Observation, params: MissionParams, est: TrajectoryEstimate
) -> str | None:
    """Why the servo's estimate is a detection glitch (None: it is not): it jumped further than
    the drone can have moved; the gate widens with the time since the last good estimate."""
    r = s.recovery
    if not (params.controller == "servo" and s.phase in ("orbit", "lost")):
        return None
    if r.last_good_t_s is None:
        return None
    servo = params.servo
    dt = min(max(0.0, obs.t_s - r.last_good_t_s), servo.gate_horizon_s)
    jump_m = abs(est.distance_m - r.last_distance_m)
    jump = abs(wrap_angle(est.heading_error - r.last_heading_error))
    gate_m = servo.gate_m + servo.gate_rate_m_s * dt + 2.0 * est.distance_sigma_m
    gate = servo.gate + servo.gate_rate * dt + 2.0 * est.heading_sigma
    if jump_m > gate_m or jump > gate:
        return f"estimate jumped {jump_m:.2f} m / {math.degrees(jump):.1f} deg"
    return None


def markers_found(s: MissionState, obs: Observation, est: object) -> MissionState:
    """A usable frame: remember a metric estimate as the last good one, and end a search."""
    if isinstance(est, TrajectoryEstimate):
        s = replace(
            s,
            recovery=replace(
                s.recovery,
                last_good_t_s=obs.t_s,
                last_good_yaw=obs.yaw,
                last_distance_m=est.distance_m,
                last_heading_error=est.heading_error,
            ),
        )
    if s.phase == "lost":
        s = replace(s, phase=s.resume_phase, recovery=replace(s.recovery, lost_since_s=None))
    return s


def lost_markers(
    s: MissionState, obs: Observation, params: MissionParams, reason: str
) -> tuple[MissionState, list[Command]]:
    """No usable estimate in this frame: coast (servo, briefly), hover, search, or land."""
    safety = params.safety
    if s.phase != "lost":
        s = _start_search(s, obs)
    since = s.recovery.lost_since_s if s.recovery.lost_since_s is not None else obs.t_s
    elapsed = obs.t_s - since
    if s.resume_phase == "orbit" and elapsed < safety.coast_s:
        # a few frames without a usable estimate (a ball at the image edge, glare): keep
        # orbiting on the feed-forward alone, without corrections
        return replace(s, decision=f"coast ({reason})"), [feedforward_velocity(s, obs, params)]
    if not s.recovery.lost_counted:
        s = replace(
            s, lost_events=s.lost_events + 1, recovery=replace(s.recovery, lost_counted=True)
        )
    if elapsed > safety.lost_timeout_s:
        return land(s, f"markers lost for {elapsed:.0f} s ({reason})")
    coast = safety.coast_s if s.resume_phase == "orbit" else 0.0
    if elapsed < coast + safety.lost_hover_s:
        return replace(s, decision=f"lost ({reason}): hover"), [Hover()]
    return _search_sweep(s, obs, params, reason)


def _start_search(s: MissionState, obs: Observation) -> MissionState:
    r = s.recovery
    return replace(
        s,
        resume_phase=s.phase if s.phase not in ("wind_hold", "lost") else s.resume_phase,
        phase="lost",
        recovery=replace(
            r,
            lost_since_s=obs.t_s,
            # sweep around where the markers were last seen well, not where a bad correction
            # may have turned the camera since
            search_origin_yaw=r.last_good_yaw if r.last_good_yaw is not None else obs.yaw,
            search_dir=1.0,
            search_steps=0,
            lost_counted=False,
        ),
        # the search turns the drone: the next alpha is no shift's rise
        paper=replace(s.paper, after_shift=False),
    )


def _search_sweep(
    s: MissionState, obs: Observation, params: MissionParams, reason: str
) -> tuple[MissionState, list[Command]]:
    """Sweep the yaw back and forth around where the markers were last seen."""
    safety = params.safety
    r = s.recovery
    off = wrap_angle(obs.yaw - r.search_origin_yaw)
    direction = r.search_dir
    if r.search_steps == 0 and abs(off) > safety.search_back_beyond:
        direction = -math.copysign(1.0, off)  # first back towards the last good heading
    elif off * direction >= safety.search_amplitude:
        direction = -direction
    s = replace(s, recovery=replace(r, search_steps=r.search_steps + 1, search_dir=direction))
    cmd: Command = Velocity(yaw_rate_rad_s=direction * safety.search_rate)
    if params.controller == "paper":
        # stop and go: a fixed yaw step per analysed frame (DJI sign: clockwise > 0)
        step_angle = safety.search_rate * params.control_period_s
        step_angle = min(step_angle, safety.search_step_max)
        cmd = Stick(yaw=-direction * safety.search_rate, duration_s=step_angle / safety.search_rate)
    return replace(s, decision=f"lost ({reason}): search sweep {math.degrees(off):+.0f} deg"), [cmd]

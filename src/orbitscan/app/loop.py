"""The frame loop: newest frame -> (analysis latency) -> detection -> mission step -> commands;
every photo judged as it comes, and shot again at once when it fails (app/shoot.py)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.camera_height import flight_camera_height_m
from orbitscan.app.detector import Detector
from orbitscan.app.execute import execute_command, run_cpu
from orbitscan.app.odometry import odometry_since, travel_during
from orbitscan.app.params import RunnerParams
from orbitscan.app.record import FlightRecord
from orbitscan.app.shoot import PhotoShooter
from orbitscan.core.coverage import coverage_map
from orbitscan.core.mission import (
    Capture,
    Command,
    Land,
    MissionParams,
    Observation,
    SetGimbal,
    Stick,
    step,
)
from orbitscan.core.mission.latency import Motion, lead_motion, rates_in_heading
from orbitscan.core.telemetry import Frame, Telemetry

__all__ = ["ProgressFn", "fly_loop"]

ProgressFn = Callable[[dict[str, Any]], None]


_MAX_GAP_S = 1.0  # over a longer gap between frames the velocity's trapezoid is not the motion


@dataclass(slots=True)
class VelocityOdometry:
    """The vehicle's horizontal position integrated from its reported velocity (trapezoids
    between frames, m, world), started at its position estimate at the first frame.

    The estimate wanders by its bias (GNSS: 0.15 m, ~40 s in the simulator); the velocity is
    unbiased, so the integral drifts only by its noise (0.02 m/s white noise sampled at the
    frame rate: ~0.05 m over a 4-minute tower flight). A gap between frames longer than
    ``_MAX_GAP_S`` (a stick command, a go-to) takes the estimate's displacement over it. An
    upper level flies on it (core/mission/odometry_orbit.py).
    """

    xy: tuple[float, float] | None = None
    t_s: float = math.nan
    velocity: tuple[float, float] = (0.0, 0.0)
    estimate: tuple[float, float] = (math.nan, math.nan)

    def update(self, tel: Telemetry) -> tuple[float, float] | None:
        """The integrated position at ``tel``'s time; None until a finite start."""
        vx, vy = (float(v) for v in tel.velocity_in_world[:2])
        px, py = (float(p) for p in tel.position_in_world[:2])
        if not all(math.isfinite(x) for x in (vx, vy, px, py)):
            return self.xy
        dt = tel.t_s - self.t_s
        if self.xy is None:
            self.xy = (px, py)
        elif dt > _MAX_GAP_S:
            ex, ey = self.estimate
            self.xy = (self.xy[0] + px - ex, self.xy[1] + py - ey)
        elif dt > 0:
            ux, uy = self.velocity
            self.xy = (self.xy[0] + 0.5 * (ux + vx) * dt, self.xy[1] + 0.5 * (uy + vy) * dt)
        else:
            return self.xy
        self.t_s, self.velocity, self.estimate = tel.t_s, (vx, vy), (px, py)
        return self.xy


async def fly_loop(
    rec: FlightRecord,
    first: Frame,
    detector: Detector,
    runner: RunnerParams,
    *,
    progress: ProgressFn | None,
    abort: Callable[[], bool] | None,
) -> None:
    """Analyse frames and execute the mission's commands until the mission is done."""
    params = rec.params = _framed(rec)
    assert params is not None, "the pre-flight sets the mission's parameters"
    veh = rec.vehicle
    period = 1.0 / rec.cfg.video_rate_hz
    pitch = rec.guidance_pitch
    shooter = PhotoShooter(
        rec=rec,
        guidance_pitch=pitch if math.isfinite(pitch) else float(rec.scene.start.gimbal_pitch),
    )
    frame = first
    odometry = VelocityOdometry()
    while True:
        obs, markers_uv, wind = await _observe(rec, frame, detector, runner, params, abort)
        obs = replace(obs, odometry_m=odometry.update(frame.telemetry))
        rec.battery_last = obs.battery_frac
        if obs.t_s - rec.t_takeoff > rec.cfg.max_duration_s:
            obs = replace(obs, abort=True)
        rec.state, cmds = step(rec.state, obs, params)
        rec.log_frame(frame, obs, markers_uv, wind)
        shooter.markers_last = len(markers_uv)
        shooter.frame_last = frame.image
        for cmd in cmds:
            rec.log_command(obs.t_s, cmd)
            if isinstance(cmd, Capture):
                await shooter.capture(cmd)
            else:
                await execute_command(veh, cmd, rec.on_photo)
            if isinstance(cmd, SetGimbal):
                shooter.guidance_pitch = cmd.pitch
            if isinstance(cmd, Land):
                rec.landed = True
        if progress is not None:
            progress(_status(rec, obs, params))
        if rec.state.done:
            break
        await _pace(rec, cmds, params, period, spent=obs.t_s - frame.t_s)
        frame = await veh.frame()
    _log_coverage(rec, shooter)


def _log_coverage(rec: FlightRecord, shooter: PhotoShooter) -> None:
    """The photo checks' counts and the coverage map of the photos kept, as one event."""
    params = rec.params
    assert params is not None
    rows = shooter.verdicts
    kept = [r["action"] == "keep" for r in rows]
    levels = params.levels + (1 if params.framing.top_cap else 0)
    cover = coverage_map(
        [float(r["yaw"]) for r in rows],  # type: ignore[arg-type]
        [int(r["level"]) for r in rows],  # type: ignore[call-overload]
        sectors=params.shots_per_round,
        levels_total=max([levels, *[int(r["level"]) for r in rows]]),  # type: ignore[call-overload]
        kept=kept,
        tolerance=params.coverage.sector_tolerance,
    )
    rec.log.write(
        "event",
        float("nan"),
        message="coverage",
        photos_judged=len(rows),
        photos_kept=sum(kept),
        reshots=shooter.reshots,
        marked=shooter.marked,
        put_aside=shooter.put_aside_count,
        sectors=params.shots_per_round,
        levels=levels,
        tolerance=params.coverage.sector_tolerance,
        covered_fraction=cover.covered_fraction,
        missing=[list(m) for m in cover.missing],
        reshot_sectors=[[int(a) + 1, int(b)] for a, b in np.argwhere(cover.reshot)],
        origin_yaw=cover.origin_yaw,
    )


def _framed(rec: FlightRecord) -> MissionParams | None:
    """The mission's parameters with the object's height from the scene, so that the photos of
    a multi-level orbit frame its bands (core/mission/shoot.py); logged as an event."""
    params = rec.params
    obj = getattr(rec.scene, "object", None)
    if params is None or params.framing.object_height_m is not None or obj is None:
        return params
    height = float(getattr(obj, "height_m", float("nan")))
    if not (params.levels > 1 or params.framing.top_cap) or not height > 0:
        return params
    framing = replace(
        params.framing,
        object_height_m=height,
        object_half_width_m=0.5 * float(getattr(obj, "width_m", 0.0)),
        photo_vfov=float(rec.camera.intrinsics.vfov),
    )
    rec.log.write("event", float("nan"), message="framing", object_height_m=height,
                  top_cap=framing.top_cap, photo_pitch=framing.photo_pitch)  # fmt: skip
    return replace(params, framing=framing)


async def _observe(
    rec: FlightRecord,
    frame: Frame,
    detector: Detector,
    runner: RunnerParams,
    params: MissionParams,
    abort: Callable[[], bool] | None,
) -> tuple[Observation, NDArray[np.float64], float]:
    """The mission's observation of ``frame`` (after the analysis time), its markers, the wind."""
    cfg, veh = rec.cfg, rec.vehicle
    tel = frame.telemetry
    travelled = None
    if cfg.analysis_latency_s > 0:
        # the tablet's analysis time (paper §4.2), during which the vehicle's velocity
        # is integrated: its position estimate drifts by centimetres in seconds
        travelled = await travel_during(veh, tel, cfg.analysis_latency_s, runner.travel_step_s)
    markers_uv = await run_cpu(veh, detector, frame)  # off the loop on a real drone (S1)
    now = await veh.telemetry()
    wind = float(np.linalg.norm(np.asarray(tel.wind_in_world, float)[:2]))
    motion = odometry_since(
        tel,
        now,
        runner.odometry_speed_factor * params.max_speed_m_s,
        travelled,
        slack_m=runner.odometry_slack_m,
    )
    # the compass at the decision when the estimate is moved there, else at the frame
    at_decision = motion is not None and params.odometry.latency_compensation
    obs = Observation(
        t_s=now.t_s,
        motion=motion,
        markers_uv=markers_uv,
        intrinsics=frame.intrinsics,
        height_m=flight_camera_height_m(rec, tel),
        gimbal_pitch=float(tel.gimbal_pitch),
        yaw=float(now.yaw if at_decision else tel.yaw),
        battery_frac=float(tel.battery_frac),
        wind_m_s=wind,
        abort=bool(abort()) if abort is not None else False,
        position_m=(float(tel.position_in_world[0]), float(tel.position_in_world[1])),  # M2 map
        lead=_lead(veh, tel, now),
    )
    return obs, markers_uv, wind


def _lead(veh: Any, then: Telemetry, now: Telemetry) -> Motion | None:
    """Over a link whose commands act late (a vehicle with ``command_lead_s``: MAVLink), the
    predicted motion from the frame to the instant the step's commands act; None in-process
    or without finite rates (core/mission/latency.py)."""
    delay_of = getattr(veh, "command_lead_s", None)
    delay = delay_of() if callable(delay_of) else None
    if delay is None:
        return None
    try:
        rates = [
            rates_in_heading(
                float(t.velocity_in_world[0]), float(t.velocity_in_world[1]), t.yaw, t.yaw_rate
            )
            for t in (then, now)
        ]
        return lead_motion(rates[0], rates[1], max(now.t_s - then.t_s, 0.0), delay)
    except ValueError:
        return None


def _status(rec: FlightRecord, obs: Observation, params: MissionParams) -> dict[str, Any]:
    """The small status dict ``progress`` gets after each frame."""
    state = rec.state
    levels = params.levels + (1 if params.framing.top_cap else 0)  # the cap is a level too
    return {
        "images": state.images,
        # rounds done plus the fraction of the current one, never past the plan
        "rounds": min(
            float(levels),
            state.rounds_done
            + min(
                1.0,
                max(
                    0.0,
                    (state.heading_total - state.level_start_heading) / params.round_angle,
                ),
            ),
        ),
        "levels": levels,
        "battery": obs.battery_frac,
        "phase": state.phase,
    }


async def _pace(
    rec: FlightRecord,
    cmds: list[Command],
    params: MissionParams,
    period: float,
    *,
    spent: float = 0.0,
) -> None:
    """Wait out the video period unless a stick or photo already spent the time (paper loop).

    ``spent`` (s, vehicle clock) is the frame's age at the decision: its transport and the
    analysis (0 in-process without ``analysis_latency_s``). The period counts from the frame,
    so that the loop keeps its rate: a full period after the analysis made it 0.35 s instead of
    0.25 s over the SITL, and in-process 0.1 s of analysis latency gave radial 1.15 % against
    0.52 % with the period kept (12 shots; 0.42 % without latency).
    """
    if not any(isinstance(c, Stick | Capture) for c in cmds) or params.controller == "servo":
        # a timed photo already spent part of the frame period
        waited = sum(c.delay_s for c in cmds if isinstance(c, Capture))
        await rec.vehicle.sleep(max(period - waited - max(spent, 0.0), 0.0))

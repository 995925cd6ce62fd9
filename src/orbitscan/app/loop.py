"""The frame loop: newest frame -> (analysis latency) -> detection -> mission step -> commands."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.detector import Detector
from orbitscan.app.execute import execute_command
from orbitscan.app.odometry import odometry_since, travel_during
from orbitscan.app.params import RunnerParams
from orbitscan.app.record import FlightRecord
from orbitscan.core.mission import Capture, Command, Land, MissionParams, Observation, Stick, step
from orbitscan.core.telemetry import Frame

__all__ = ["ProgressFn", "fly_loop"]

ProgressFn = Callable[[dict[str, Any]], None]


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
    params = rec.params
    assert params is not None, "the pre-flight sets the mission's parameters"
    veh = rec.vehicle
    period = 1.0 / rec.cfg.video_rate_hz
    frame = first
    while True:
        obs, markers_uv, wind = await _observe(rec, frame, detector, runner, params, abort)
        rec.battery_last = obs.battery_frac
        if obs.t_s - rec.t_takeoff > rec.cfg.max_duration_s:
            obs = replace(obs, abort=True)
        rec.state, cmds = step(rec.state, obs, params)
        rec.log_frame(frame, obs, markers_uv, wind)
        for cmd in cmds:
            rec.log_command(obs.t_s, cmd)
            await execute_command(veh, cmd, rec.on_photo)
            if isinstance(cmd, Land):
                rec.landed = True
        if progress is not None:
            progress(_status(rec, obs, params))
        if rec.state.done:
            break
        await _pace(rec, cmds, params, period)
        frame = await veh.frame()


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
    markers_uv = detector(frame)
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
        height_m=float(tel.height_agl_m),
        gimbal_pitch=float(tel.gimbal_pitch),
        yaw=float(now.yaw if at_decision else tel.yaw),
        battery_frac=float(tel.battery_frac),
        wind_m_s=wind,
        abort=bool(abort()) if abort is not None else False,
    )
    return obs, markers_uv, wind


def _status(rec: FlightRecord, obs: Observation, params: MissionParams) -> dict[str, Any]:
    """The small status dict ``progress`` gets after each frame."""
    state = rec.state
    return {
        "images": state.images,
        # rounds done plus the fraction of the current one, never past the plan
        "rounds": min(
            float(params.levels),
            state.rounds_done
            + min(
                1.0,
                max(
                    0.0,
                    (state.heading_total - state.level_start_heading) / params.round_angle,
                ),
            ),
        ),
        "levels": params.levels,
        "battery": obs.battery_frac,
        "phase": state.phase,
    }


async def _pace(
    rec: FlightRecord, cmds: list[Command], params: MissionParams, period: float
) -> None:
    """Wait out the video period unless a stick or photo already spent the time (paper loop)."""
    if not any(isinstance(c, Stick | Capture) for c in cmds) or params.controller == "servo":
        # a timed photo already spent part of the frame period
        waited = sum(c.delay_s for c in cmds if isinstance(c, Capture))
        await rec.vehicle.sleep(max(period - waited, 0.0))

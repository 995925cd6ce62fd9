"""From the ground to the start pose, and what the start pose tells the mission before the loop.

Take-off and return above the take-off spot; with ``--side-overlap`` the photos per round from
the start view; for the paper loop the stick lag, measured once; then the mission's parameters,
written to the run's config.toml.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from orbitscan.app.camera_height import camera_height_known, flight_camera_height_m
from orbitscan.app.config import flat_mission_fields, mission_params, write_config
from orbitscan.app.detector import Detector
from orbitscan.app.execute import go_to, measure_shift_lag
from orbitscan.app.params import RunnerParams
from orbitscan.app.prepare import plan_at_takeoff
from orbitscan.app.record import FlightRecord
from orbitscan.core.guidance import (
    EstimationFailure,
    TrajectoryEstimate,
    ViewGeometry,
    estimate_trajectory,
)
from orbitscan.core.mission import MissionParams
from orbitscan.core.mission.approach import guidance_pitch
from orbitscan.core.photogrammetry import orbit_shots_for_side_overlap
from orbitscan.core.telemetry import Frame, Telemetry

__all__ = ["preflight", "shots_for_side_overlap"]

log = logging.getLogger(__name__)


async def preflight(rec: FlightRecord, detector: Detector, runner: RunnerParams) -> Frame:
    """Take off to the start pose and set ``rec.params``; returns the loop's first frame."""
    await _take_off_to_start(rec, runner)
    await _look_for_the_ring(rec, detector, runner)
    if rec.cfg.side_overlap is not None:
        await _resolve_side_overlap(rec, detector, runner)
    shift_lag_s = 0.0
    if rec.cfg.controller == "paper":
        shift_lag_s = await _probe_shift_lag(rec, runner)
    first = await rec.vehicle.frame()
    rec.params = _mission_setup(rec, first, shift_lag_s)
    return first


def _guidance_pitch(rec: FlightRecord, tel: Telemetry) -> float:
    """The pitch the guidance flies at (rad): the start's, or lower where a planned standoff
    (fly --standoff) puts the ring straight ahead below the video's bottom edge. There the
    start view could not see the balls beside it, nor the map a tight end's ball as the orbit
    passes it (ellipse9-magenta-windy: 1.31 m at 4 m and -34 deg, the near edge at 1.68 m);
    the photos stay at the start's pitch (``FramingParams.photo_pitch_fixed``). Where that
    needs more than ``max_guidance_tilt``, the start's pitch, with a warning: the plan is then
    not flown (core/mission/approach.usable_standoff)."""
    given = float(rec.scene.start.gimbal_pitch)
    p = mission_params(rec.cfg).standoff
    if p.standoff_m is None or not -math.pi / 2 < given < 0.0:
        return given
    h = flight_camera_height_m(rec, tel) - float(rec.scene.marker_radius_m)
    vfov = rec.camera.intrinsics.scaled(*rec.cfg.video_size).vfov
    pitch = guidance_pitch(h, given, vfov, p)
    if pitch is not None and pitch != given:
        _log_tilt(rec, tel.t_s, f"the planned standoff {p.standoff_m:.2f} m", given, pitch)
        return pitch
    if pitch is None:
        _warn_blind_standoff(rec, tel, h, vfov)
    return given


async def _look_for_the_ring(rec: FlightRecord, detector: Detector, runner: RunnerParams) -> None:
    """Without a planned standoff: where the start view puts the ring straight ahead below the
    frame's bottom edge (:func:`orbitscan.core.mission.approach.guidance_pitch` on the
    distance it measures), the guidance looks lower, and looks again from there (a ring cut by
    the edge reads farther than it is: its estimate spans the gap between the balls beyond
    it). The photos stay at the start's pitch, and the tilt is at most ``max_guidance_tilt``."""
    given = float(rec.scene.start.gimbal_pitch)
    p = mission_params(rec.cfg).standoff
    if p.standoff_m is not None or not -math.pi / 2 < given < 0.0:
        return
    veh = rec.vehicle
    vfov = rec.camera.intrinsics.scaled(*rec.cfg.video_size).vfov
    for _ in range(runner.ring_looks):
        frame = await veh.frame()
        tel = frame.telemetry
        est = _start_estimate(rec, detector, frame)
        if isinstance(est, EstimationFailure) or not est.distance_m > 0:
            return  # nothing to judge it on: the mission's own checks hold
        ring = replace(p, standoff_m=min(max(est.distance_m, 0.2), 200.0))
        h_ring = flight_camera_height_m(rec, tel) - float(rec.scene.marker_radius_m)
        pitch = guidance_pitch(h_ring, given, vfov, ring)
        if pitch is None or not pitch < rec.guidance_pitch - math.radians(0.5):
            return
        rec.guidance_pitch = pitch
        cause = f"the start view puts the ring {est.distance_m:.2f} m ahead"
        _log_tilt(rec, tel.t_s, cause, given, pitch, ring_distance_m=est.distance_m)
        await veh.set_gimbal(pitch)
        await veh.sleep(runner.gimbal_settle_s)


def _start_estimate(
    rec: FlightRecord, detector: Detector, frame: Frame
) -> TrajectoryEstimate | EstimationFailure:
    """The one-frame geometric estimate of the ring from ``frame`` (no map, no truth): what the
    pre-flight judges the start view on."""
    tel = frame.telemetry
    return estimate_trajectory(
        detector(frame),
        ViewGeometry(
            intrinsics=frame.intrinsics,
            height_m=flight_camera_height_m(rec, tel),
            gimbal_pitch=float(tel.gimbal_pitch),
            marker_radius_m=float(rec.scene.marker_radius_m),
        ),
    )


def _log_tilt(
    rec: FlightRecord, t_s: float, cause: str, given: float, pitch: float, **extra: float
) -> None:
    """Log and record the guidance tilted from ``given`` to ``pitch`` (rad) for ``cause``."""
    message = (
        f"{cause}: the ring straight ahead is below the frame at {math.degrees(given):.0f} deg; "
        f"the guidance looks down at {math.degrees(pitch):.1f} deg, the photos stay at "
        f"{math.degrees(given):.0f} deg"
    )
    log.info("%s", message)
    rec.log.write(
        "event",
        t_s,
        message="guidance tilted for the ring",
        detail=message,
        guidance_pitch_deg=math.degrees(pitch),
        photo_pitch_deg=math.degrees(given),
        **extra,
    )


def _warn_blind_standoff(rec: FlightRecord, tel: Telemetry, h: float, vfov: float) -> None:
    """Warn that the planned standoff is not flown: the ring straight ahead is below the frame
    and the guidance may not tilt far enough down to see it."""
    planned = float(rec.cfg.mission["standoff_m"])
    pitch = -float(rec.scene.start.gimbal_pitch)
    half = 0.5 * vfov
    ahead = math.atan2(h, planned)  # the ray to the ring straight ahead, below level
    near_m = h / math.tan(min(pitch + half, math.radians(89.0)))
    message = (
        f"the planned standoff {planned:.2f} m is inside the {near_m:.2f} m the camera "
        f"sees in front of it at {h:.1f} m and {-math.degrees(pitch):.0f} deg, farther than the "
        f"guidance may tilt: the plan is not flown, the orbit holds the distance measured "
        f"at the start; tilt the camera to about {-math.degrees(ahead - half) - 5.0:.0f} deg, "
        "fly lower or plan a longer standoff"
    )
    log.warning("%s", message)
    rec.log.write("event", tel.t_s, message="standoff below the frame", warning=message)


async def _take_off_to_start(rec: FlightRecord, runner: RunnerParams) -> None:
    veh, start = rec.vehicle, rec.scene.start
    tel = await veh.telemetry()
    rec.t_takeoff = tel.t_s
    plan_at_takeoff(rec, float(tel.battery_frac), tel.t_s)  # the battery as it reports now
    if not camera_height_known(veh, rec.cfg.camera_height_landed_m):
        message = (
            "the vehicle does not report its camera's height above the ground when landed, and "
            "the fly config gives none (camera_height_landed, m): it counts as 0, and every "
            "marker distance reads short by its share (3 cm at 4 m: 0.8 %)"
        )
        log.warning("%s", message)
        rec.log.write("event", tel.t_s, message="camera height unknown", warning=message)
    rec.log.write("event", tel.t_s, message="takeoff", height_m=start.height_m)
    await veh.takeoff(start.height_m)
    rec.guidance_pitch = _guidance_pitch(rec, await veh.telemetry())
    await veh.set_gimbal(rec.guidance_pitch)
    await veh.sleep(runner.gimbal_settle_s)
    # the climb drifts (wind): return above the take-off spot, where the operator put the
    # drone, measured on its own position estimate (relative: its absolute bias cancels)
    moved = await go_to(veh, np.asarray(tel.position_in_world, float)[:2], start.yaw, runner.go_to)
    rec.log.write("event", (await veh.telemetry()).t_s, message="at start", **moved)


async def _resolve_side_overlap(
    rec: FlightRecord, detector: Detector, runner: RunnerParams
) -> None:
    cfg = rec.cfg
    rec.cfg = cfg = replace(
        cfg, shots_per_round=await shots_for_side_overlap(rec, detector, runner)
    )
    rec.log.write(
        "event",
        (await rec.vehicle.telemetry()).t_s,
        message="shots from side overlap",
        side_overlap=cfg.side_overlap,
        shots_per_round=cfg.shots_per_round,
    )


async def shots_for_side_overlap(
    rec: FlightRecord, detector: Detector, runner: RunnerParams = RunnerParams()
) -> int:
    """Photos per round for ``rec.cfg.side_overlap``, from one frame at the start pose.

    The distance to the marker trajectory and its curvature come from the geometric estimate
    of that frame (no map, no truth); the overlap is taken at that distance on the stills
    (:func:`orbitscan.core.photogrammetry.orbit_shots_for_side_overlap`).
    """
    cfg = rec.cfg
    assert cfg.side_overlap is not None
    frame = await rec.vehicle.frame()
    tel = frame.telemetry
    est = _start_estimate(rec, detector, frame)
    if isinstance(est, EstimationFailure):
        raise ValueError(
            f"side overlap {cfg.side_overlap:g}: no trajectory estimate at the start pose "
            f"({est.reason}); give --shots or --step-deg instead"
        )
    if not est.curvature_per_m > 0:
        raise ValueError(
            f"side overlap {cfg.side_overlap:g}: the markers at the start pose do not curve "
            "(no orbit radius); give --shots or --step-deg instead"
        )
    # a planned standoff (fly --standoff) is where the round is flown: the overlap is taken there
    planned = cfg.mission.get("standoff_m")
    distance = float(planned) if planned is not None else est.distance_m
    radius = est.path_radius_m + (distance - est.distance_m)
    still = rec.camera.intrinsics.scaled(*cfg.still_size)
    # the nearest the object can be is the marker trajectory, D away horizontally: where the
    # optical axis meets a surface there it is D / cos(pitch) deep, the width the overlap is on
    depth = distance / max(math.cos(float(tel.gimbal_pitch)), runner.min_cos_pitch)
    wanted = orbit_shots_for_side_overlap(still, depth, radius, cfg.side_overlap)
    shots = min(max(wanted, runner.min_shots), runner.max_shots)
    log.info(
        "side overlap %.2f at %.2f m deep on a %.2f m orbit: %d shots per round",
        cfg.side_overlap,
        depth,
        radius,
        shots,
    )
    if shots != wanted:
        log.warning(
            "side overlap wants %d shots per round; flying %d (%d..%d)",
            wanted,
            shots,
            runner.min_shots,
            runner.max_shots,
        )
    return shots


async def _probe_shift_lag(rec: FlightRecord, runner: RunnerParams) -> float:
    # Table 1's lateral shift is roll_OPT for L / roll_OPT seconds; the vehicle's
    # response (acceleration limit, velocity lag, brake) makes it fall short, so measure
    # the lag once, right and back to the start pose, and hold the stick that much longer
    cfg, start, scene = rec.cfg, rec.scene.start, rec.scene
    standoff = float(
        np.linalg.norm(
            np.asarray(start.position_in_world, float)[:2]
            - np.asarray(scene.object_centre_in_world, float)[:2]
        )
    )
    spacing = cfg.mission.get("lateral_step_m") or 2 * math.pi * standoff / max(
        cfg.shots_per_round, 1
    )
    roll_opt = float(cfg.mission.get("roll_opt", MissionParams().paper.roll_opt))
    yaw_opt = float(cfg.mission.get("yaw_opt", MissionParams().paper.yaw_opt))
    shift_lag_s = await measure_shift_lag(
        rec.vehicle,
        roll_opt,
        spacing / roll_opt,
        yaw_step=spacing / standoff,
        yaw_rate=yaw_opt,
        arc=cfg.mission.get("shift_yaw", MissionParams().paper.shift_yaw) == "arc",
        p=runner.shift_probe,
    )
    rec.log.write(
        "event", (await rec.vehicle.telemetry()).t_s, message="shift lag", lag_s=shift_lag_s
    )
    return shift_lag_s


def _mission_setup(rec: FlightRecord, first: Frame, shift_lag_s: float) -> MissionParams:
    """The mission's parameters from the config, the camera and the first frame; config.toml."""
    cfg, camera, scene = rec.cfg, rec.camera, rec.scene
    period = 1.0 / cfg.video_rate_hz
    still = camera.intrinsics.scaled(*cfg.still_size)
    params = mission_params(
        cfg,
        marker_radius_m=scene.marker_radius_m,
        min_photo_interval_s=camera.min_photo_interval_s,
        exposure_s=camera.shutter_s,
        still_fx_px=still.fx,
        control_period_s=period + cfg.analysis_latency_s,
        video_period_s=period,
        shift_lag_s=shift_lag_s,
    )
    given = float(scene.start.gimbal_pitch)
    if math.isfinite(rec.guidance_pitch) and rec.guidance_pitch != given:
        # the guidance looks lower than the pitch given (a planned standoff near the ring)
        params = replace(params, framing=replace(params.framing, photo_pitch_fixed=given))
    write_config(
        cfg,
        rec.run_dir / "config.toml",
        camera=camera.key,
        scene_name=scene.name,
        video_fx_px=first.intrinsics.fx,
        still_fx_px=still.fx,
        control_period_s=params.control_period_s,
        min_photo_interval_s=params.camera.min_photo_interval_s,
        side_overlap=cfg.side_overlap,
        mission=flat_mission_fields(params),
    )
    return params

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

from orbitscan.app.camera_height import camera_height_landed_m, camera_height_m
from orbitscan.app.config import flat_mission_fields, mission_params, write_config
from orbitscan.app.detector import Detector
from orbitscan.app.execute import go_to, measure_shift_lag
from orbitscan.app.params import RunnerParams
from orbitscan.app.prepare import plan_at_takeoff
from orbitscan.app.record import FlightRecord
from orbitscan.core.guidance import EstimationFailure, ViewGeometry, estimate_trajectory
from orbitscan.core.mission import MissionParams
from orbitscan.core.mission.approach import ring_ahead_in_view
from orbitscan.core.mission.params import StandoffParams
from orbitscan.core.photogrammetry import orbit_shots_for_side_overlap
from orbitscan.core.telemetry import Frame

__all__ = ["preflight", "shots_for_side_overlap"]

log = logging.getLogger(__name__)


async def preflight(rec: FlightRecord, detector: Detector, runner: RunnerParams) -> Frame:
    """Take off to the start pose and set ``rec.params``; returns the loop's first frame."""
    await _take_off_to_start(rec, runner)
    if rec.cfg.side_overlap is not None:
        await _resolve_side_overlap(rec, detector, runner)
    shift_lag_s = 0.0
    if rec.cfg.controller == "paper":
        shift_lag_s = await _probe_shift_lag(rec, runner)
    first = await rec.vehicle.frame()
    _warn_blind_standoff(rec, first)
    rec.params = _mission_setup(rec, first, shift_lag_s)
    return first


def _warn_blind_standoff(rec: FlightRecord, frame: Frame) -> None:
    """Warn when a planned standoff (fly --standoff) puts the ring straight ahead below the
    video's bottom edge: the start view then cannot see the balls beside it, and the map learns
    them only from farther along the orbit (ellipse9-magenta-windy: 1.31 m at 4 m and -34 deg,
    the near edge at 1.68 m)."""
    planned = rec.cfg.mission.get("standoff_m")
    tel = frame.telemetry
    pitch = -float(tel.gimbal_pitch)
    if planned is None or not 0.0 < pitch < math.pi / 2:
        return
    h = camera_height_m(tel, camera_height_landed_m(rec.vehicle)) - float(rec.scene.marker_radius_m)
    half = 0.5 * frame.intrinsics.vfov
    margin = StandoffParams().standoff_edge_margin  # as core/mission/approach.usable_standoff
    if ring_ahead_in_view(h, -pitch, frame.intrinsics.vfov, float(planned), margin):
        return
    ahead = math.atan2(h, float(planned))  # the ray to the ring straight ahead, below level
    near_m = h / math.tan(min(pitch + half, math.radians(89.0)))
    message = (
        f"the planned standoff {float(planned):.2f} m is inside the {near_m:.2f} m the camera "
        f"sees in front of it at {h:.1f} m and {-math.degrees(pitch):.0f} deg: the ring straight "
        f"ahead is below the frame: the plan is not flown, the orbit holds the distance measured "
        f"at the start; tilt the camera to about {-math.degrees(ahead - half) - 3.0:.0f} deg, "
        "fly lower or plan a longer standoff"
    )
    log.warning("%s", message)
    rec.log.write("event", tel.t_s, message="standoff below the frame", warning=message)


async def _take_off_to_start(rec: FlightRecord, runner: RunnerParams) -> None:
    veh, start = rec.vehicle, rec.scene.start
    tel = await veh.telemetry()
    rec.t_takeoff = tel.t_s
    plan_at_takeoff(rec, float(tel.battery_frac), tel.t_s)  # the battery as it reports now
    rec.log.write("event", tel.t_s, message="takeoff", height_m=start.height_m)
    await veh.takeoff(start.height_m)
    await veh.set_gimbal(start.gimbal_pitch)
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
    est = estimate_trajectory(
        detector(frame),
        ViewGeometry(
            intrinsics=frame.intrinsics,
            height_m=camera_height_m(tel, camera_height_landed_m(rec.vehicle)),
            gimbal_pitch=float(tel.gimbal_pitch),
            marker_radius_m=float(rec.scene.marker_radius_m),
        ),
    )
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

"""`orbitscan track` as a library call: take off, find the target, track it, land, report.

Works on any Vehicle (only takeoff, set_gimbal, set_velocity, frames, capture_photo, hold,
land); without one it opens the simulator with the route's car in the scene. On any exception
the drone holds, then lands, and the log and photos written so far stay valid.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.track.config import TrackConfig
from orbitscan.app.track.loop import TrackLoopState, command, estimate, measure, send
from orbitscan.app.track.record import TrackRecord, clear_previous_run
from orbitscan.app.track.summary import summarise
from orbitscan.app.writer import make_writer
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.tracking.detection import ColourTargetDetector, DetectionFailure
from orbitscan.core.tracking.exposure import shutter_for_motion
from orbitscan.core.tracking.geometry import target_image_speeds_px_s
from orbitscan.core.tracking.gimbal import GimbalLawState
from orbitscan.core.tracking.route import DriveRoute
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import FlightLog
from orbitscan.io.jsonable import to_jsonable
from orbitscan.io.routes import load_route
from orbitscan.io.track_report import write_track_report
from orbitscan.vehicles.base import Vehicle

__all__ = ["TrackResult", "open_sim_vehicle", "run_track", "track"]

log = logging.getLogger(__name__)

ProgressFn = Callable[[dict[str, Any]], None]


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackResult:
    summary: dict[str, Any]
    run_dir: Path


def open_sim_vehicle(cfg: TrackConfig, scene: Any, route: DriveRoute) -> Vehicle:
    """The simulator with the route's car; the car departs about when the drone, climbing
    from the scene's start at 2 m/s, has reached the height and looked round once."""
    from orbitscan.sim.drone.params import GimbalParams
    from orbitscan.sim.target import CarTarget
    from orbitscan.vehicles.sim import SimVehicle

    climb_s = max(0.0, cfg.follow.height_m - scene.start.height_m) / 2.0
    length, width, height = cfg.target_size_m
    car = CarTarget(
        route=route,
        depart_s=climb_s + cfg.depart_after_s,
        length_m=length,
        width_m=width,
        height_m=height,
    )
    return SimVehicle(
        scene,
        seed=cfg.seed,
        video_size=cfg.video_size,
        still_size=cfg.still_size,
        video_fps=cfg.video_fps,
        target=car,
        gimbal=GimbalParams(yaw_hold=True),  # a 3-axis gimbal: the body's yaw wobble stays out
    )


async def run_track(
    cfg: TrackConfig,
    *,
    vehicle: Vehicle | None = None,
    progress: ProgressFn | None = None,
    abort: Callable[[], bool] | None = None,
) -> TrackResult:
    """Fly one tracking run and write its folder (images, flight.jsonl, report.html);
    ``abort`` (polled every frame) ends the run at once: hold, land, report."""
    from orbitscan.sim.scene import load_scene

    route = load_route(cfg.route)  # bad input fails here, on the ground
    scene = load_scene(cfg.scene)
    camera = find_camera(scene.camera)
    run_dir = Path(cfg.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    clear_previous_run(run_dir)
    veh = vehicle if vehicle is not None else open_sim_vehicle(cfg, scene, route)
    rec = TrackRecord(
        cfg=cfg,
        run_dir=run_dir,
        camera=camera,
        log=FlightLog(run_dir / "flight.jsonl"),
        writer=make_writer(run_dir, camera, scene.geodetic_origin),
    )
    wall0 = time.monotonic()
    landed, outcome, k = False, "done", None
    try:
        rec.log.write(
            "event",
            0.0,
            message="start",
            route=route.name,
            mode=cfg.follow.mode,
            height_m=cfg.follow.height_m,
            speed_m_s=cfg.follow.speed_m_s,
        )
        await veh.takeoff(cfg.follow.height_m)
        outcome, k = await _track(veh, rec, progress, abort)
        await veh.hold()
        await veh.land()
        landed = True
    except BaseException:
        log.exception("tracking failed: holding, then landing")
        await _hold_and_land(veh)
        raise
    finally:
        rec.writer.close()
        if vehicle is None:
            await veh.close()
    t_end = rec.rows[-1].t_s if rec.rows else 0.0
    duration = t_end - (rec.rows[0].t_s if rec.rows else 0.0)
    summary = summarise(
        rec, k or camera.intrinsics, landed=landed, duration_s=duration, outcome=outcome
    )
    summary["wall_s"] = round(time.monotonic() - wall0, 2)
    summary["run_dir"] = str(run_dir)
    rec.log.write("event", t_end, message="summary", **summary)
    rec.log.close()
    (run_dir / "summary.json").write_text(
        json.dumps(to_jsonable(summary), indent=2) + "\n", encoding="utf-8"
    )
    write_track_report(run_dir, summary=summary, route=route)
    return TrackResult(summary=summary, run_dir=run_dir)


async def _hold_and_land(veh: Vehicle) -> None:
    for step in (veh.hold, veh.land):
        try:
            await step()
        except Exception:  # the flight is already failing: report the first error only
            log.exception("%s failed after the error", step.__name__)


async def _track(
    veh: Vehicle,
    rec: TrackRecord,
    progress: ProgressFn | None,
    abort: Callable[[], bool] | None = None,
) -> tuple[str, CameraIntrinsics | None]:
    """The frame loop: acquire (sweep until found), track, search when lost; the outcome."""
    cfg, r = rec.cfg, rec.cfg.runner
    state = TrackLoopState(law=GimbalLawState(pitch=math.radians(-45.0)))
    detector = ColourTargetDetector(cfg.detector)
    await veh.set_gimbal(state.law.pitch, 0.0)
    t_start: float | None = None
    last_photo = -math.inf
    locked = False
    last_yaw_rate, last_vel, last_t = 0.0, np.zeros(2), -math.inf
    prev_blur = math.inf
    k = None
    async for frame in veh.frames():
        k = frame.intrinsics
        t_start = frame.t_s if t_start is None else t_start
        det, ground, std = measure(state, frame, detector, cfg)
        accepted = estimate(state, frame.t_s, ground, std, cfg)
        used = det if accepted else DetectionFailure(reason="gated")
        was_lost = state.lost
        cmd = command(state, frame, used, cfg)
        if state.lost and not was_lost:
            rec.lost_events += 1
            rec.log.write(
                "event", frame.t_s, message="target lost: holding, searching along the prediction"
            )
        locked = locked or _centred(used, frame.intrinsics, r.lock_radius_frac)
        if not locked:  # found but not yet brought to the centre: still acquiring
            cmd = replace(cmd, phase="acquire")
        await send(veh, cmd, frame.telemetry, state, cfg)
        shutter_s, expected_blur = _shutter(state, frame, cmd, rec)
        rec.log_frame(frame, used, state, cmd, expected_blur_px=expected_blur, shutter_s=shutter_s)
        tel = frame.telemetry
        vel = np.asarray(tel.velocity_in_world, float)[:2]
        accel = float(np.linalg.norm(vel - last_vel)) / max(frame.t_s - last_t, 1e-3)
        steady = abs(tel.yaw_rate - last_yaw_rate) < r.steady_yaw_rate and accel < r.steady_accel
        last_yaw_rate, last_vel, last_t = tel.yaw_rate, vel, frame.t_s
        due = cmd.phase == "track" and used and frame.t_s - last_photo >= r.photo_interval_s
        sharp = expected_blur <= r.photo_blur_px and prev_blur <= r.photo_blur_px
        prev_blur = expected_blur
        if due and steady and sharp:
            set_shutter = getattr(veh, "set_shutter", None)  # else the camera's own
            if set_shutter is not None:
                await set_shutter(shutter_s)
            rec.add_photo(await veh.capture_photo())
            last_photo = frame.t_s
        if progress is not None:
            progress(
                {
                    "t_s": frame.t_s - t_start,
                    "phase": cmd.phase,
                    "photos": len(rec.photos),
                    "frames": len(rec.rows),
                }
            )
        outcome = "aborted" if abort is not None and abort() else None
        outcome = outcome or _finished(state, frame.t_s, t_start, cfg)
        if outcome is not None:
            rec.log.write("event", frame.t_s, message=outcome)
            return outcome, k
    return "video ended", k


def _shutter(state: TrackLoopState, frame: Any, cmd: Any, rec: TrackRecord) -> tuple[float, float]:
    """Shutter priority for the moving target: the still's exposure (s) from the target's
    predicted image speed (filter, telemetry, the commanded gimbal rates), and the blur (px,
    full still resolution) it should then have (the shutter is released only when small)."""
    cam_spec = rec.camera
    est = state.estimate
    if est is None:
        return cam_spec.shutter_s, math.inf
    tel = frame.telemetry
    cam = np.array([tel.position_in_world[0], tel.position_in_world[1], tel.height_agl_m])
    tgt = np.array([est.mean[0], est.mean[1], rec.cfg.target_size_m[2] / 2])
    aim = cmd.aim
    residual, unpanned = target_image_speeds_px_s(
        cam,
        np.asarray(tel.velocity_in_world, float),
        tgt,
        est.velocity_in_world,
        cam_spec.intrinsics.fx,
        camera_yaw_rate=tel.yaw_rate + (aim.gimbal_yaw_rate if aim is not None else 0.0),
        camera_pitch_rate=aim.pitch_rate if aim is not None else 0.0,
    )
    if not math.isfinite(residual):
        return cam_spec.shutter_s, math.inf
    shutter = shutter_for_motion(
        residual,
        unpanned,
        longest_s=cam_spec.shutter_s,
        fastest_s=cam_spec.fastest_shutter_s,
        params=rec.cfg.shutter,
    )
    return shutter, residual * shutter


def _centred(det: Any, k: CameraIntrinsics, radius_frac: float) -> bool:
    """Whether a detection lies within ``radius_frac`` x the image width of the centre."""
    return bool(det) and math.hypot(det.u - k.cx, det.v - k.cy) <= radius_frac * k.width_px


def _finished(state: TrackLoopState, t_s: float, t_start: float, cfg: TrackConfig) -> str | None:
    r = cfg.runner
    if state.estimate is None:
        return "target not found" if t_s - t_start > r.acquire_timeout_s else None
    if t_s - max(state.last_seen_s, state.last_detected_s) > r.give_up_s:
        return "target lost"
    if state.stopped_since_s is not None and t_s - state.stopped_since_s > r.stopped_s:
        return "done"
    if t_s - t_start > cfg.max_duration_s:
        return "done (time limit)"
    return None


def track(cfg: TrackConfig, **kwargs: Any) -> TrackResult:
    """Synchronous wrapper of :func:`run_track`."""
    return asyncio.run(run_track(cfg, **kwargs))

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orbitscan.app.track.config import TrackConfig
from orbitscan.app.track.loop import TrackLoopState, command, estimate, measure, send
from orbitscan.app.track.record import TrackRecord, clear_previous_run
from orbitscan.app.track.summary import summarise
from orbitscan.app.writer import make_writer
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.tracking.detection import ColourTargetDetector, DetectionFailure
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
    from orbitscan.sim.target import CarTarget
    from orbitscan.vehicles.sim import SimVehicle

    climb_s = max(0.0, cfg.follow.height_m - scene.start.height_m) / 2.0
    length, width, height = cfg.target_size_m
    car = CarTarget(
        route=route, depart_s=climb_s + 16.0, length_m=length, width_m=width, height_m=height
    )
    return SimVehicle(
        scene,
        seed=cfg.seed,
        video_size=cfg.video_size,
        still_size=cfg.still_size,
        video_fps=cfg.video_fps,
        target=car,
    )


async def run_track(
    cfg: TrackConfig, *, vehicle: Vehicle | None = None, progress: ProgressFn | None = None
) -> TrackResult:
    """Fly one tracking run and write its folder (images, flight.jsonl, report.html)."""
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
        outcome, k = await _track(veh, rec, progress)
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
    veh: Vehicle, rec: TrackRecord, progress: ProgressFn | None
) -> tuple[str, CameraIntrinsics | None]:
    """The frame loop: acquire (sweep until found), track, search when lost; the outcome."""
    cfg, r = rec.cfg, rec.cfg.runner
    state = TrackLoopState(law=GimbalLawState(pitch=math.radians(-45.0)))
    detector = ColourTargetDetector(cfg.detector)
    await veh.set_gimbal(state.law.pitch, 0.0)
    t_start: float | None = None
    last_photo = -math.inf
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
        if state.estimate is None:
            cmd = _acquiring(cmd)
        await send(veh, cmd, frame.telemetry)
        rec.log_frame(frame, used, state, cmd)
        if cmd.phase == "track" and used and frame.t_s - last_photo >= r.photo_interval_s:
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
        outcome = _finished(state, frame.t_s, t_start, cfg)
        if outcome is not None:
            rec.log.write("event", frame.t_s, message=outcome)
            return outcome, k
    return "video ended", k


def _acquiring(cmd: Any) -> Any:
    from dataclasses import replace

    return replace(cmd, phase="acquire")


def _finished(state: TrackLoopState, t_s: float, t_start: float, cfg: TrackConfig) -> str | None:
    r = cfg.runner
    if state.estimate is None:
        return "target not found" if t_s - t_start > r.acquire_timeout_s else None
    if t_s - state.last_seen_s > r.give_up_s:
        return "target lost"
    if state.stopped_since_s is not None and t_s - state.stopped_since_s > r.stopped_s:
        return "done"
    if t_s - t_start > cfg.max_duration_s:
        return "done (time limit)"
    return None


def track(cfg: TrackConfig, **kwargs: Any) -> TrackResult:
    """Synchronous wrapper of :func:`run_track`."""
    return asyncio.run(run_track(cfg, **kwargs))

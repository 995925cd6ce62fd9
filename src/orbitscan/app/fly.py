"""The flight runner: wires a vehicle, the marker-orbit mission and the run folder together.

:func:`run_flight` calibrates the marker colour from a reference photo, takes off to the start
pose, then loops: newest video frame -> (modelled analysis latency) -> marker detection ->
:func:`orbitscan.core.mission.step` -> execute the commands; every frame and command goes to
flight.jsonl, every photo to the dataset writer. On any exception it holds, lands, and closes
what it wrote so the run folder stays valid.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.config import FlyConfig, mission_params, write_config
from orbitscan.core.camera import CameraSpec
from orbitscan.core.frames import wrap_angle
from orbitscan.core.guidance import EstimationFailure, ViewGeometry, estimate_trajectory
from orbitscan.core.mission import (
    Capture,
    Command,
    Hover,
    Land,
    MissionParams,
    MissionState,
    Observation,
    SetGimbal,
    Stick,
    Velocity,
    Warn,
    initial_state,
    step,
)
from orbitscan.core.orbit_metrics import reference_curve, spacing_cv, trajectory_metrics
from orbitscan.core.photogrammetry import orbit_shots_for_side_overlap
from orbitscan.core.telemetry import Frame, Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import FlightLog
from orbitscan.io.ply import write_ply
from orbitscan.vehicles.base import Vehicle

__all__ = [
    "FlightResult",
    "fly",
    "run_flight",
]

log = logging.getLogger(__name__)

ProgressFn = Callable[[dict[str, Any]], None]
Detector = Callable[[Frame], NDArray[np.float64]]


@dataclass(frozen=True, kw_only=True, slots=True)
class FlightResult:
    run_dir: Path
    summary: dict[str, Any]


# --- outputs ----------------------------------------------------------------------------------
class _PlainWriter:
    """Fallback when io/dataset.py is missing: plain JPEGs and a minimal poses.csv."""

    def __init__(self, run_dir: Path) -> None:
        self.dir = run_dir / "images"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.poses = run_dir / "poses.csv"
        self.poses.write_text("image,t_s,x,y,z,yaw,gimbal_pitch\n", encoding="utf-8")
        self.count = 0

    def add(self, photo: Photo) -> Path:
        from PIL import Image

        self.count += 1
        path = self.dir / f"IMG_{self.count:04d}.jpg"
        Image.fromarray(photo.image).save(path, quality=92)
        t = photo.telemetry
        p = t.position_in_world
        with self.poses.open("a", encoding="utf-8") as fh:
            fh.write(
                f"{path.name},{photo.t_s:.3f},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{t.yaw:.6f},{t.gimbal_pitch:.6f}\n"
            )
        return path

    def close(self) -> None:
        pass


def _make_writer(run_dir: Path, camera: CameraSpec, origin: Any) -> Any:
    try:
        from orbitscan.core.planning.route import GeodeticOrigin
        from orbitscan.io.dataset import DatasetWriter
    except ImportError:
        log.warning("io.dataset not available: writing plain JPEGs and a minimal poses.csv")
        return _PlainWriter(run_dir)
    geo = GeodeticOrigin(lat_deg=origin.lat_deg, lon_deg=origin.lon_deg, alt_m=origin.alt_m)
    return DatasetWriter(run_dir, camera=camera, origin=geo)


# --- the runner -------------------------------------------------------------------------------
def _truth_detector(frame: Frame) -> NDArray[np.float64]:
    if frame.truth is None:
        raise ValueError("detector 'truth' needs a backend that reports ground truth")
    uv = np.asarray(frame.truth.markers_uv, float).reshape(-1, 2)
    vis = np.asarray(frame.truth.markers_visible, bool)
    return uv[vis] if len(vis) == len(uv) else uv


async def _travel_during(
    veh: Vehicle, start: Telemetry, duration_s: float, step_s: float = 0.1
) -> NDArray[np.float64] | None:
    """Wait ``duration_s`` on the vehicle clock and return the horizontal displacement (m,
    world) its reported velocity integrates to (trapezoids at ``step_s``); None when a
    velocity is not finite. Velocity is unbiased where position drifts (the simulator's
    position bias wanders ~5 cm in 3 s, more than a hovering drone moves in calm air)."""
    v_prev = np.asarray(start.velocity_in_world, float)[:2]
    t_prev = start.t_s
    total = np.zeros(2)
    ok = bool(np.isfinite(v_prev).all())
    left = duration_s
    while left > 1e-9:
        dt = min(step_s, left)
        await veh.sleep(dt)
        left -= dt
        tel = await veh.telemetry()
        v = np.asarray(tel.velocity_in_world, float)[:2]
        ok = ok and bool(np.isfinite(v).all())
        if ok:
            total += 0.5 * (v + v_prev) * max(tel.t_s - t_prev, 0.0)
        v_prev, t_prev = v, tel.t_s
    return total if ok else None


def odometry_since(
    then: Telemetry,
    now: Telemetry,
    max_speed_m_s: float = 10.0,
    travelled: NDArray[np.float64] | None = None,
) -> tuple[float, float, float] | None:
    """The vehicle's own motion from ``then`` to ``now`` (m forward, m left in the heading
    frame of ``then``; yaw rad counter-clockwise), for :class:`Observation`'s ``motion``.

    The displacement is ``travelled`` (m, world: the integrated velocity) when given, else the
    difference of the two positions. None when no time passed (the analysis took none: the
    difference would be the telemetry's noise alone), when the vehicle does not report a
    finite displacement or yaw, or when it moved faster than ``max_speed_m_s`` (a reset of its
    estimator, not a motion).
    """
    dt = now.t_s - then.t_s
    if dt < 1e-3:
        return None
    d = (
        np.asarray(travelled, float)[:2]
        if travelled is not None
        else np.asarray(now.position_in_world, float)[:2]
        - np.asarray(then.position_in_world, float)[:2]
    )
    dyaw = wrap_angle(float(now.yaw) - float(then.yaw))
    if not (np.isfinite(d).all() and math.isfinite(dyaw)):
        return None
    if float(np.hypot(*d)) > max_speed_m_s * dt + 0.1:
        return None
    c, s = math.cos(then.yaw), math.sin(then.yaw)
    return (float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1]), float(dyaw))


def _camera_yaw_pos(frame_or_photo: Frame | Photo) -> tuple[NDArray[np.float64], float]:
    """True camera position and heading when known, else the telemetry's."""
    truth = frame_or_photo.truth
    if truth is not None:
        r = truth.world_from_camera[:3, :3]
        axis = r @ np.array([0.0, 0.0, 1.0])
        return truth.world_from_camera[:3, 3].copy(), math.atan2(axis[1], axis[0])
    t = frame_or_photo.telemetry
    return np.asarray(t.position_in_world, float), t.yaw


async def _execute(veh: Vehicle, cmd: Command, on_photo: Callable[[Photo], None]) -> None:
    if isinstance(cmd, Velocity):
        await veh.set_velocity(cmd.forward_m_s, cmd.left_m_s, cmd.up_m_s, cmd.yaw_rate_rad_s)
    elif isinstance(cmd, Stick):
        await veh.send_stick(cmd.pitch, cmd.roll, cmd.yaw, cmd.throttle, cmd.duration_s)
    elif isinstance(cmd, Hover):
        await veh.set_velocity(0.0, 0.0, 0.0, 0.0)
    elif isinstance(cmd, Capture):
        if cmd.delay_s > 0:
            await veh.sleep(cmd.delay_s)
        on_photo(await veh.capture_photo())
    elif isinstance(cmd, SetGimbal):
        await veh.set_gimbal(cmd.pitch)
    elif isinstance(cmd, Land):
        await veh.land()
    elif isinstance(cmd, Warn):
        log.warning("%s", cmd.message)


async def _go_to(
    veh: Vehicle,
    xy: NDArray[np.float64],
    yaw: float,
    *,
    tol_m: float = 0.05,
    tol_yaw: float = math.radians(1.0),
    timeout_s: float = 30.0,
) -> dict[str, float]:
    """Fly to a horizontal position and yaw on the vehicle's own telemetry, then hover."""
    t0 = (await veh.telemetry()).t_s
    first = float("nan")
    err_m = float("nan")
    while True:
        tel = await veh.telemetry()
        d = np.asarray(xy, float) - np.asarray(tel.position_in_world, float)[:2]
        dyaw = wrap_angle(yaw - tel.yaw)
        err_m = float(np.linalg.norm(d))
        if not math.isfinite(first):
            first = err_m
        if (err_m < tol_m and abs(dyaw) < tol_yaw) or tel.t_s - t0 > timeout_s:
            break
        c, s = math.cos(tel.yaw), math.sin(tel.yaw)
        forward, left = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        gain = 1.0  # 1/s, within the vehicle's velocity response
        v = min(0.5, gain * err_m) / max(err_m, 1e-9)
        await veh.set_velocity(forward * v, left * v, 0.0, max(-0.3, min(0.3, gain * dyaw)))
        await veh.sleep(0.2)
    await veh.set_velocity(0.0, 0.0, 0.0, 0.0)
    await veh.sleep(1.0)
    return {"offset_before_m": first, "offset_after_m": err_m}


async def _measure_shift_lag(
    veh: Vehicle,
    speed_m_s: float,
    duration_s: float,
    *,
    yaw_step: float = 0.0,
    yaw_rate: float = math.radians(20.0),
    arc: bool = False,
    shifts: int = 2,
    settle_s: float = 2.0,
) -> float:
    """Seconds by which a lateral stick of ``speed_m_s`` for ``duration_s`` falls short.

    The probe flies the loop's own cycle ``shifts`` times to the right: the shift, ``settle_s``
    of hover (the analysis), a yaw of ``yaw_step`` counter-clockwise (the heading the orbit
    turns per shot), hover again; then the mirrored cycle as often to the left (turn back
    first, then shift), which retraces the way out to the start pose. The lag is ``duration_s`` minus the mean displacement per cycle along the
    stick's axis over the speed, from the vehicle's own position telemetry after the hover.
    The first cycle of each direction is not counted (it starts from rest). With ``arc`` the
    yaw is turned during the shift, in the same stick, as the loop's ``shift_yaw = "arc"`` does.

    Measured in the simulator (0.14 m shifts at 0.3 m/s, wind 1 m/s): 0.143 m per cycle
    without the yaw, 0.125 m with it, and 0.142 m for alternating right/left shifts, which is
    why the probe repeats the loop's cycle instead of alternating single shifts.
    """

    async def position() -> NDArray[np.float64]:
        # telemetry positions carry a few centimetres of white noise: average half a second
        samples = []
        for _ in range(10):
            samples.append(np.asarray((await veh.telemetry()).position_in_world, float)[:2])
            await veh.sleep(0.05)
        return np.mean(samples, axis=0)

    moved = []
    yaw0 = (await veh.telemetry()).yaw

    async def turn(sign: float) -> None:
        # DJI yaw > 0 is clockwise: a right shift turns counter-clockwise
        if yaw_step > 0 and not arc:
            await veh.send_stick(0.0, 0.0, -sign * yaw_rate, 0.0, yaw_step / yaw_rate)
            await veh.sleep(settle_s)

    for sign in (1.0, -1.0):
        for k in range(shifts):
            p0 = await position()
            if sign < 0:  # the way back turns first, so that it retraces the way out
                await turn(sign)
            yaw = (await veh.telemetry()).yaw
            right = np.array([math.sin(yaw), -math.cos(yaw)])
            arc_rate = -sign * yaw_step / duration_s if arc and duration_s > 0 else 0.0
            await veh.send_stick(0.0, sign * speed_m_s, arc_rate, 0.0, duration_s)
            await veh.sleep(settle_s)
            if sign > 0:
                await turn(sign)
            p1 = await position()
            if k > 0:
                moved.append(float(sign * (p1 - p0) @ right))
    # back to the start heading (the yaw steps cancel up to their execution errors)
    dyaw = wrap_angle(yaw0 - (await veh.telemetry()).yaw)
    if abs(dyaw) > math.radians(0.2):
        await veh.send_stick(0.0, 0.0, -math.copysign(yaw_rate, dyaw), 0.0, abs(dyaw) / yaw_rate)
    lag = duration_s - float(np.mean(moved)) / speed_m_s
    log.info("shift probe: moved %s m per cycle, lag %.3f s", np.round(moved, 3), lag)
    return min(max(lag, 0.0), duration_s)


async def _shots_for_side_overlap(
    veh: Vehicle,
    detector: Callable[[Frame], NDArray[np.float64]],
    cfg: FlyConfig,
    camera: CameraSpec,
    scene: Any,
) -> int:
    """Photos per round for ``cfg.side_overlap``, from one frame at the start pose.

    The distance to the marker trajectory and its curvature come from the geometric estimate
    of that frame (no map, no truth); the overlap is taken at that distance on the stills
    (:func:`orbitscan.core.photogrammetry.orbit_shots_for_side_overlap`).
    """
    assert cfg.side_overlap is not None
    frame = await veh.frame()
    tel = frame.telemetry
    est = estimate_trajectory(
        detector(frame),
        ViewGeometry(
            intrinsics=frame.intrinsics,
            height_m=float(tel.height_agl_m),
            gimbal_pitch=float(tel.gimbal_pitch),
            marker_radius_m=float(scene.marker_radius_m),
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
    radius = est.path_radius_m
    still = camera.intrinsics.scaled(*cfg.still_size)
    # the nearest the object can be is the marker trajectory, D away horizontally: where the
    # optical axis meets a surface there it is D / cos(pitch) deep, the width the overlap is on
    depth = est.distance_m / max(math.cos(float(tel.gimbal_pitch)), 0.2)
    wanted = orbit_shots_for_side_overlap(still, depth, radius, cfg.side_overlap)
    shots = min(max(wanted, 4), 2000)
    log.info(
        "side overlap %.2f at %.2f m deep on a %.2f m orbit: %d shots per round",
        cfg.side_overlap,
        depth,
        radius,
        shots,
    )
    if shots != wanted:
        log.warning("side overlap wants %d shots per round; flying %d (4..2000)", wanted, shots)
    return shots


def open_sim_vehicle(cfg: FlyConfig, scene: Any) -> Vehicle:
    """The simulated drone a flight of ``cfg`` uses on ``scene`` when no vehicle is given."""
    from orbitscan.vehicles.sim import SimVehicle

    return SimVehicle(
        scene,
        seed=cfg.seed,
        realtime=cfg.realtime,
        video_size=cfg.video_size,
        still_size=cfg.still_size,
    )


async def run_flight(
    cfg: FlyConfig,
    *,
    vehicle: Vehicle | None = None,
    scene: Any = None,
    progress: ProgressFn | None = None,
    abort: Callable[[], bool] | None = None,
    calibration: str | Path | None = None,
) -> FlightResult:
    """Fly one marker-guided mission and write the run folder ``cfg.out``.

    ``vehicle`` defaults to the simulator on ``scene`` (default: ``cfg.scene`` or the shipped
    default scene). ``progress`` is called after each frame with a small status dict. ``abort``
    is polled every frame; when it returns True the mission lands. ``calibration`` is a marker
    calibration file (:func:`orbitscan.core.markers.save_calibration`) used instead of a
    reference photo: a MAVLink drone has none, so it needs one.
    """
    from orbitscan.sim.scene import load_scene

    scene = scene if scene is not None else load_scene(cfg.scene)
    camera = find_camera(scene.camera)
    preloaded = None
    if calibration is not None:  # a bad file fails here, before anything flies
        from orbitscan.core.markers import load_calibration

        preloaded = load_calibration(calibration)
    run_dir = Path(cfg.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    _clear_previous_run(run_dir)
    own_vehicle = vehicle is None
    veh: Vehicle = vehicle if vehicle is not None else open_sim_vehicle(cfg, scene)
    flog = FlightLog(run_dir / "flight.jsonl")
    writer = _make_writer(run_dir, camera, scene.geodetic_origin)
    wall0 = time.monotonic()
    photos_xy: list[NDArray[np.float64]] = []
    photos_heading: list[float] = []
    photos_t: list[float] = []
    photos_level: list[int] = []
    state: MissionState = initial_state()
    landed = False
    t_takeoff = float("nan")
    t_end = float("nan")
    error: str | None = None
    battery_last = float("nan")  # at the last analysed frame
    params: MissionParams | None = None

    def on_photo(photo: Photo) -> None:
        path = writer.add(photo)
        pos, heading = _camera_yaw_pos(photo)
        photos_xy.append(pos[:2])
        photos_heading.append(heading)
        photos_t.append(photo.t_s)
        photos_level.append(state.level)
        flog.write(
            "photo",
            photo.t_s,
            image=path.name,
            index=len(photos_t),
            position_in_world=pos,
            heading=heading,
            telemetry_position=photo.telemetry.position_in_world,
            telemetry_yaw=photo.telemetry.yaw,
        )

    try:
        # calibrate the marker colour from a photo of one ball (paper §3.2.1)
        detector: Detector
        if cfg.detector == "truth":
            detector = _truth_detector
        else:
            from orbitscan.core.markers import (
                DetectionParams,
                calibrate_markers,
                detect_markers,
                radius_limits_from_geometry,
                save_calibration,
            )

            if preloaded is not None:
                marker_cal = preloaded
            else:
                ref_photo = getattr(veh, "reference_photo", None)
                if ref_photo is None:
                    raise ValueError(
                        "this vehicle cannot take a reference photo: give a marker calibration "
                        "file (--calibration) or use detector 'truth'"
                    )
                ref = await ref_photo()
                # the operator frames one ball in the middle of the photo and taps it
                h_ref, w_ref = ref.image.shape[:2]
                marker_cal = calibrate_markers(ref.image, point=((w_ref - 1) / 2, (h_ref - 1) / 2))
            save_calibration(marker_cal, run_dir / "calibration.json")
            method: Literal["default", "paper"] = "paper" if cfg.detector == "paper" else "default"

            ball_radius_m = float(scene.marker_radius_m)

            def detector(frame: Frame) -> NDArray[np.float64]:
                # the ball's expected image size per row, from the height and gimbal pitch,
                # rejects red blobs of the wrong size (notes/markers.md: false discs)
                tel_f = frame.telemetry
                try:
                    limits = radius_limits_from_geometry(
                        frame.intrinsics,
                        height_m=float(tel_f.height_agl_m),
                        gimbal_pitch=float(tel_f.gimbal_pitch),
                        ball_radius_m=ball_radius_m,
                        tolerance=0.5,
                        height_tolerance_m=0.2,
                    )
                    det_params: DetectionParams | None = DetectionParams(radius_limits=limits)
                except ValueError:  # on the ground or looking up: no geometric bound
                    det_params = None
                found = detect_markers(frame.image, marker_cal, method=method, params=det_params)
                return np.array([[m.u, m.v] for m in found], float).reshape(-1, 2)

        start = scene.start
        tel = await veh.telemetry()
        t_takeoff = tel.t_s
        flog.write("event", tel.t_s, message="takeoff", height_m=start.height_m)
        await veh.takeoff(start.height_m)
        await veh.set_gimbal(start.gimbal_pitch)
        await veh.sleep(1.0)
        # the climb drifts (wind): return above the take-off spot, where the operator put the
        # drone, measured on its own position estimate (relative: its absolute bias cancels)
        moved = await _go_to(veh, np.asarray(tel.position_in_world, float)[:2], start.yaw)
        flog.write("event", (await veh.telemetry()).t_s, message="at start", **moved)
        if cfg.side_overlap is not None:
            cfg = replace(
                cfg,
                shots_per_round=await _shots_for_side_overlap(veh, detector, cfg, camera, scene),
            )
            flog.write(
                "event",
                (await veh.telemetry()).t_s,
                message="shots from side overlap",
                side_overlap=cfg.side_overlap,
                shots_per_round=cfg.shots_per_round,
            )
        shift_lag_s = 0.0
        if cfg.controller == "paper":
            # Table 1's lateral shift is roll_OPT for L / roll_OPT seconds; the vehicle's
            # response (acceleration limit, velocity lag, brake) makes it fall short, so measure
            # the lag once, right and back to the start pose, and hold the stick that much longer
            standoff = float(
                np.linalg.norm(
                    np.asarray(start.position_in_world, float)[:2]
                    - np.asarray(scene.object_centre_in_world, float)[:2]
                )
            )
            spacing = cfg.mission.get("lateral_step_m") or 2 * math.pi * standoff / max(
                cfg.shots_per_round, 1
            )
            roll_opt = float(cfg.mission.get("roll_opt", MissionParams().roll_opt))
            yaw_opt = float(cfg.mission.get("yaw_opt", MissionParams().yaw_opt))
            shift_lag_s = await _measure_shift_lag(
                veh,
                roll_opt,
                spacing / roll_opt,
                yaw_step=spacing / standoff,
                yaw_rate=yaw_opt,
                arc=cfg.mission.get("shift_yaw", MissionParams().shift_yaw) == "arc",
            )
            flog.write("event", (await veh.telemetry()).t_s, message="shift lag", lag_s=shift_lag_s)
        period = 1.0 / cfg.video_rate_hz
        first = await veh.frame()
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
            run_dir / "config.toml",
            camera=camera.key,
            scene_name=scene.name,
            video_fx_px=first.intrinsics.fx,
            still_fx_px=still.fx,
            control_period_s=params.control_period_s,
            min_photo_interval_s=params.min_photo_interval_s,
            side_overlap=cfg.side_overlap,
            mission={
                f.name: getattr(params, f.name)
                for f in dataclasses.fields(params)
                if f.name != "guidance"
            },
        )
        frame = first
        while True:
            tel = frame.telemetry
            travelled = None
            if cfg.analysis_latency_s > 0:
                # the tablet's analysis time (paper §4.2), during which the vehicle's velocity
                # is integrated: its position estimate drifts by centimetres in seconds
                travelled = await _travel_during(veh, tel, cfg.analysis_latency_s)
            markers_uv = detector(frame)
            now = await veh.telemetry()
            wind = float(np.linalg.norm(np.asarray(tel.wind_in_world, float)[:2]))
            motion = odometry_since(tel, now, 2.0 * params.max_speed_m_s, travelled)
            # the compass at the decision when the estimate is moved there, else at the frame
            at_decision = motion is not None and params.latency_compensation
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
            battery_last = obs.battery_frac
            if obs.t_s - t_takeoff > cfg.max_duration_s:
                obs = replace(obs, abort=True)
            state, cmds = step(state, obs, params)
            est = state.estimate
            pos, heading = _camera_yaw_pos(frame)
            flog.write(
                "frame",
                frame.t_s,
                phase=state.phase,
                markers_uv=markers_uv.round(2),
                alpha=state.alpha,
                y_t=state.y_t,
                heading_error=getattr(est, "heading_error", None),
                distance_m=getattr(est, "distance_m", None),
                distance_error_m=getattr(est, "distance_error_m", None),
                heading_sigma=getattr(est, "heading_sigma", None),
                distance_sigma_m=getattr(est, "distance_sigma_m", None),
                estimate_model=getattr(est, "model", None),
                rejected=list(getattr(est, "rejected", ())),
                failure=getattr(est, "reason", None),
                decision=state.decision,
                true_position=pos,
                true_heading=heading,
                battery=obs.battery_frac,
                wind_m_s=wind,
                heading_total=state.heading_total,
                level=state.level,
                motion=obs.motion,  # odometry over the analysis time (latency compensation)
            )
            for cmd in cmds:
                flog.write("command", obs.t_s, command=type(cmd).__name__, **_fields(cmd))
                await _execute(veh, cmd, on_photo)
                if isinstance(cmd, Land):
                    landed = True
            if progress is not None:
                progress(
                    {
                        "images": state.images,
                        # rounds done plus the fraction of the current one, never past the plan
                        "rounds": min(
                            float(params.levels),
                            state.rounds_done
                            + min(
                                1.0,
                                max(
                                    0.0,
                                    (state.heading_total - state.level_start_heading)
                                    / params.round_angle,
                                ),
                            ),
                        ),
                        "levels": params.levels,
                        "battery": obs.battery_frac,
                        "phase": state.phase,
                    }
                )
            if state.done:
                break
            if (
                not any(isinstance(c, Stick | Capture) for c in cmds)
                or params.controller == "servo"
            ):
                # a timed photo already spent part of the frame period
                waited = sum(c.delay_s for c in cmds if isinstance(c, Capture))
                await veh.sleep(max(period - waited, 0.0))
            frame = await veh.frame()
        t_end = (await veh.telemetry()).t_s
    except BaseException as exc:
        error = f"{type(exc).__name__}: {exc}"
        flog.write("event", float("nan"), message="error: hold and land", error=error)
        try:
            await veh.hold()
            if not landed:
                await veh.land()
                landed = True
            t_end = (await veh.telemetry()).t_s
        except Exception as exc2:
            log.error("could not land after %s: %s", error, exc2)
        raise
    finally:
        writer.close()
        summary = _summary(
            cfg,
            scene,
            state,
            params,
            run_dir,
            landed,
            t_takeoff,
            t_end,
            np.array(photos_xy).reshape(-1, 2),
            np.array(photos_heading),
            np.array(photos_t),
            np.array(photos_level),
            time.monotonic() - wall0,
            error,
        )
        summary["battery_last_frame"] = battery_last if math.isfinite(battery_last) else None
        flog.write("event", t_end, message="summary", **summary)
        flog.close()
        if own_vehicle:
            await veh.close()
        _finish_outputs(run_dir, scene, summary)
    return FlightResult(run_dir=run_dir, summary=summary)


_RUN_OUTPUTS = (
    "flight.jsonl",
    "poses.csv",
    "geo.txt",
    "reference.csv",
    "report.html",
    "config.toml",
    "calibration.json",
)
_RUN_FOLDERS = ("images", "colmap_priors", "plots", "truth")


def _clear_previous_run(run_dir: Path) -> None:
    """Flying into the folder of an earlier flight replaces that flight (never other files)."""
    if not (run_dir / "flight.jsonl").is_file():
        return
    import shutil

    for name in _RUN_OUTPUTS:
        (run_dir / name).unlink(missing_ok=True)
    for name in _RUN_FOLDERS:
        if (run_dir / name).is_dir():
            shutil.rmtree(run_dir / name)


def _fields(cmd: Command) -> dict[str, Any]:
    return {k: getattr(cmd, k) for k in getattr(cmd, "__slots__", ())}


def _summary(
    cfg: FlyConfig,
    scene: Any,
    state: MissionState,
    params: MissionParams | None,
    run_dir: Path,
    landed: bool,
    t0: float,
    t1: float,
    xy: NDArray[np.float64],
    heading: NDArray[np.float64],
    t: NDArray[np.float64],
    level: NDArray[np.int_],
    wall_s: float,
    error: str | None,
) -> dict[str, Any]:
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    markers = np.asarray(scene.markers_in_world(), float)
    out: dict[str, Any] = {
        "images": len(t),
        "rounds": state.rounds_done,
        "levels": state.level,
        "duration_s": float(t1 - t0),
        "capture_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "corrections": state.corrections,
        # balls that crossed the counting line (net, from the markers alone) and the rounds they
        # make with the scene's ball count: a check of the compass's round count
        "marker_crossings": state.marker_crossings,
        "rounds_from_markers": state.marker_crossings / len(markers) if len(markers) else None,
        "controller": cfg.controller,
        "shots_per_round": cfg.shots_per_round,
    }
    start_xy = np.asarray(scene.start.position_in_world, float)[:2]
    standoff = float(np.linalg.norm(start_xy - centre))
    if len(markers) >= 3:
        curve = reference_curve(markers[:, :2], centre)
        out.update(trajectory_metrics(curve, xy, heading, start_xy, standoff))
        if len(xy) >= 2:
            # the same radial error against the distance at the first photo: the drone reaches
            # the start pose only as well as its own position estimate (GNSS bias), and the
            # mission holds the distance it measured there
            d, _ = curve.signed_distance(xy)
            rms = float(np.sqrt(np.mean((d - d[0]) ** 2)))
            out["radial_error_rms_from_first_m"] = rms
            out["radial_error_rms_from_first_pct"] = 100.0 * rms / standoff
    cvs = [spacing_cv(xy[level == lv]) for lv in np.unique(level)] if len(level) else []
    cvs = [c for c in cvs if math.isfinite(c)]
    out["spacing_cv"] = float(np.mean(cvs)) if cvs else float("nan")
    interval = params.min_photo_interval_s if params is not None else float("nan")
    out["camera_floor_s"] = max(0, len(t) - 1) * interval
    out["seconds_per_image"] = out["capture_s"] / (len(t) - 1) if len(t) > 1 else float("nan")
    out["markers_lost_events"] = state.lost_events
    out["land_reason"] = state.land_reason or (error or "")
    out["landed"] = bool(landed)
    out["wall_s"] = round(wall_s, 1)
    out["run_dir"] = str(run_dir)
    return out


def _finish_outputs(run_dir: Path, scene: Any, summary: dict[str, Any]) -> None:
    """Truth mesh for reconstruction checks, and the report; failures here are logged only."""
    try:
        from orbitscan.sim.object_mesh import object_mesh_in_world

        v, f = object_mesh_in_world(scene)
        write_ply(run_dir / "truth" / "object.ply", v, faces=f, precision="<f8")
    except Exception as exc:
        log.warning("truth mesh not written: %s", exc)
    try:
        from orbitscan.io.report import write_report

        write_report(run_dir, scene=scene, summary=summary)
    except Exception as exc:
        log.warning("report not written: %s", exc)


def fly(cfg: FlyConfig, **kwargs: Any) -> FlightResult:
    """Synchronous wrapper of :func:`run_flight`."""
    return asyncio.run(run_flight(cfg, **kwargs))

"""One frame of the tracking loop on any Vehicle: detect, estimate, predict, aim, fly.

The per-frame work is split into steps: :func:`measure` (detection to a ground point),
:func:`estimate` (the CTRV filter and the eq. 6-1 motion kind), :func:`command` (the gimbal law
and the follow mode over the latency, or hold-and-search while the target is lost).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.track.config import TrackConfig
from orbitscan.core.frames import world_from_camera
from orbitscan.core.telemetry import Frame, Telemetry
from orbitscan.core.tracking.detection import DetectionHint, TargetDetection, TargetDetector
from orbitscan.core.tracking.filter import (
    TargetEstimate,
    init_filter,
    predict_filter,
    predict_target,
    update_filter,
)
from orbitscan.core.tracking.follow import follow_velocity, smooth_velocity
from orbitscan.core.tracking.geometry import (
    expected_target_area_px,
    ground_point_from_pixel,
    image_angles,
    measurement_std_m,
)
from orbitscan.core.tracking.gimbal import GimbalCommand, GimbalLawState, step_gimbal_law
from orbitscan.core.tracking.segmentation import latest_motion
from orbitscan.vehicles.base import Vehicle

__all__ = [
    "Commands",
    "TrackLoopState",
    "camera_pose",
    "command",
    "estimate",
    "measure",
    "predicted_uv",
]


@dataclass
class TrackLoopState:
    """What the loop remembers between frames (app-level, mutable)."""

    estimate: TargetEstimate | None = None
    law: GimbalLawState = field(default_factory=GimbalLawState)
    history: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=600))
    last_seen_s: float = -math.inf  # last measurement the filter accepted
    last_detected_s: float = -math.inf  # last frame the detector found the target in
    last_t_s: float | None = None
    turn_angle: float = 0.0
    moved: bool = False
    stopped_since_s: float | None = None
    lost_events: int = 0
    lost: bool = False
    pending: tuple[float, NDArray[np.float64]] | None = None  # first point of a (re)start
    rejects: int = 0  # measurements refused by the gate in a row
    velocity_cmd: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    accel_cmd: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    # when, and the setpoint sent: forward, left, up (m/s), yaw rate (rad/s)
    last_sent: tuple[float, tuple[float, float, float, float]] | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class Commands:
    """What the loop sends this frame (world velocity, climb, yaw rate, gimbal) and why."""

    velocity_in_world: NDArray[np.float64]
    up_m_s: float
    yaw_rate: float
    pitch: float
    gimbal_yaw: float
    phase: str  # track | search | sweep
    aim: GimbalCommand | None = None


def camera_pose(tel: Telemetry) -> NDArray[np.float64]:
    """The camera's pose from telemetry: position estimate at the height above ground."""
    p = np.array([tel.position_in_world[0], tel.position_in_world[1], tel.height_agl_m])
    return world_from_camera(p, tel.yaw, tel.gimbal_pitch, gimbal_yaw=tel.gimbal_yaw)


def predicted_uv(
    state: TrackLoopState, frame: Frame, cfg: TrackConfig, ahead_s: float = 0.0
) -> NDArray[np.float64] | None:
    """Where the filter puts the target's centre in ``frame`` (px), ``ahead_s`` after the
    frame's time, seen from the frame's telemetry camera pose; None without an estimate or
    behind the camera."""
    est = state.estimate
    if est is None:
        return None
    pose = camera_pose(frame.telemetry)
    p = predict_target(predict_filter(est, frame.t_s, cfg.filter), ahead_s)
    centre = np.array([p[0], p[1], cfg.target_size_m[2] / 2])
    inv = np.linalg.inv(pose)
    pc = inv[:3, :3] @ centre + inv[:3, 3]
    if pc[2] <= 0:
        return None
    return np.asarray(frame.intrinsics.project(pc.reshape(1, 3))[0], float)


def _hint(state: TrackLoopState, frame: Frame, cfg: TrackConfig) -> DetectionHint | None:
    est = state.estimate
    if est is None or frame.t_s - state.last_seen_s > cfg.runner.search_s:
        return None  # nothing to expect (never seen, or sweeping): any target-coloured blob
    uv = predicted_uv(state, frame, cfg)
    if uv is None:
        return None
    pose = camera_pose(frame.telemetry)
    p = predict_target(predict_filter(est, frame.t_s, cfg.filter), 0.0)
    centre = np.array([p[0], p[1], cfg.target_size_m[2] / 2])
    rng = float(np.linalg.norm(centre - pose[:3, 3]))
    dep = math.asin(min(1.0, (pose[2, 3] - centre[2]) / max(rng, 1e-6)))
    area = expected_target_area_px(rng, frame.intrinsics, *cfg.target_size_m, depression=dep)
    return DetectionHint(u=float(uv[0]), v=float(uv[1]), expected_area_px=area)


def measure(
    state: TrackLoopState, frame: Frame, detector: TargetDetector, cfg: TrackConfig
) -> tuple[TargetDetection | Any, NDArray[np.float64] | None, float]:
    """Detect the target; its ground point (2,) and that point's noise (m), if found."""
    hint = _hint(state, frame, cfg)
    det = detector.detect(frame.image, hint)
    if not isinstance(det, TargetDetection):
        return det, None, math.inf
    pose = camera_pose(frame.telemetry)
    plane_z = cfg.target_size_m[2] / 2
    g = ground_point_from_pixel([det.u, det.v], frame.intrinsics, pose, plane_z)
    if g is None:
        return det, None, math.inf
    d = np.array([g[0], g[1], plane_z]) - pose[:3, 3]
    rng = float(np.linalg.norm(d))
    std = measurement_std_m(rng, cfg.runner.pixel_std, frame.intrinsics, math.asin(-d[2] / rng))
    return det, g, std


def estimate(
    state: TrackLoopState,
    t_s: float,
    ground: NDArray[np.float64] | None,
    std_m: float,
    cfg: TrackConfig,
) -> bool:
    """Fuse the frame's ground point into the filter; classify the motion by eq. 6-1.
    Returns whether a measurement was accepted."""
    accepted = False
    if ground is not None:
        state.last_detected_s = t_s
        stale = state.estimate is not None and t_s - state.last_seen_s > cfg.runner.search_s
        if state.estimate is None or stale or state.rejects >= cfg.runner.max_rejects:
            accepted = _start_filter(state, t_s, ground, std_m, cfg)
        else:
            est = predict_filter(state.estimate, t_s, cfg.filter)
            state.estimate, accepted = update_filter(est, ground, std_m, cfg.filter)
            state.rejects = 0 if accepted else state.rejects + 1
            if accepted:
                state.pending = None
            elif state.pending is None:  # the first point of a restart, should one be needed
                state.pending = (t_s, ground.copy())
    if state.estimate is None:
        return False
    if not accepted:  # carried on to this frame along the prediction
        state.estimate = predict_filter(state.estimate, t_s, cfg.filter)
        return False
    est = state.estimate
    if accepted:
        state.last_seen_s = t_s
        state.history.append((t_s, float(est.mean[0]), float(est.mean[1])))
        while state.history and state.history[0][0] < t_s - cfg.runner.history_s:
            state.history.popleft()
        pts = np.array([(x, y) for _, x, y in state.history])
        kind, state.turn_angle = latest_motion(pts, cfg.segmentation)
        state.estimate = replace(est, turning=kind == "turn")
    speed = float(est.mean[2])
    if speed > cfg.runner.moving_speed_m_s and est.updates > cfg.runner.settled_updates:
        state.moved = True
        state.stopped_since_s = None
    elif state.moved and speed < cfg.runner.stopped_speed_m_s and state.stopped_since_s is None:
        state.stopped_since_s = t_s
    return accepted


def _start_filter(
    state: TrackLoopState,
    t_s: float,
    ground: NDArray[np.float64],
    std_m: float,
    cfg: TrackConfig,
) -> bool:
    """(Re)start the filter: from two measurements at least ``init_baseline_s`` apart, with the
    velocity between them (an EKF started with an unknown heading at speed 0 is slow to learn
    a moving car's heading and gates the car out); the first one only waits."""
    first = state.pending
    if first is None or t_s - first[0] > 3 * cfg.runner.init_baseline_s:
        state.pending = (t_s, ground.copy())
        return False
    dt = t_s - first[0]
    # a restart has a prior speed to go by and must be quick; a first start waits longer
    need = cfg.runner.init_baseline_s if state.estimate is None else cfg.runner.restart_baseline_s
    if dt < need:
        return False
    vel = (ground - first[1]) / dt
    est = init_filter(t_s, ground, std_m, cfg.filter, heading=math.atan2(vel[1], vel[0]))
    speed = float(np.hypot(*vel))
    est.mean[2] = speed
    # the heading of a car measured standing still is unknown; of a moving one, known to
    # within the two points' spread over the distance driven
    heading_std = min(math.pi, 2.0 * std_m / max(speed * dt, 1e-6))
    est.cov[2, 2] = (2.0 * std_m / dt) ** 2 + 1.0
    est.cov[3, 3] = heading_std**2
    state.estimate, state.pending, state.rejects = est, None, 0
    state.history.clear()
    return True


def _sweep(state: TrackLoopState, t_s: float, cfg: TrackConfig) -> Commands:
    """Hold position and turn round, one revolution at each sweep pitch in turn (near ground
    first, then far), until the detector finds the target."""
    r = cfg.runner
    rev = int(t_s * r.sweep_rate / (2 * math.pi))
    pitch = math.radians(r.sweep_pitches_deg[rev % len(r.sweep_pitches_deg)])
    state.law = replace(state.law, pitch=pitch, gimbal_yaw=0.0)
    state.velocity_cmd = np.zeros(2)
    state.accel_cmd = np.zeros(2)
    return Commands(
        velocity_in_world=np.zeros(2),
        up_m_s=0.0,
        yaw_rate=r.sweep_rate,
        pitch=pitch,
        gimbal_yaw=0.0,
        phase="sweep",
    )


def _world_to_body(v: NDArray[np.float64], yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return float(c * v[0] + s * v[1]), float(-s * v[0] + c * v[1])


def command(
    state: TrackLoopState, frame: Frame, det: TargetDetection | Any, cfg: TrackConfig
) -> Commands:
    """The frame's commands: aim and follow over the latency, or hold and search when lost."""
    tel = frame.telemetry
    r = cfg.runner
    dt = frame.t_s - state.last_t_s if state.last_t_s is not None else 1.0 / cfg.video_fps
    state.last_t_s = frame.t_s
    est = state.estimate
    pose = camera_pose(tel)
    if est is None:  # never seen: sweep
        return _sweep(state, frame.t_s, cfg)
    # lost: nothing detected (detections the filter refused do not count as lost: it restarts)
    unseen = frame.t_s - max(state.last_seen_s, state.last_detected_s)
    state.lost = lost = unseen > r.lost_hold_s
    if unseen > r.search_s:  # the prediction has not found it again: hold and sweep
        return _sweep(state, frame.t_s, cfg)
    # the estimate is carried to this frame already; lost, it runs on along the prediction
    target = predict_target(est, r.latency_s)
    cam_v = np.asarray(tel.velocity_in_world, float)
    cam_at = pose[:3, 3] + cam_v * r.latency_s
    tgt3 = np.array([target[0], target[1], cfg.target_size_m[2] / 2])
    err = image_angles([det.u, det.v], frame.intrinsics) if det else None
    tv = est.velocity_in_world if not lost else np.zeros(2)
    state.law, aim = step_gimbal_law(
        state.law,
        camera_in_world=cam_at,
        camera_velocity_in_world=cam_v,
        body_yaw=tel.yaw,
        target_in_world=tgt3,
        target_velocity_in_world=tv,
        image_error=err,
        dt_s=dt,
        params=cfg.gimbal,
    )
    if lost:
        state.velocity_cmd = np.zeros(2)
        state.accel_cmd = np.zeros(2)
        _, up = follow_velocity(pose[:3, 3], tel.height_agl_m, target, tv, cfg.follow)
        return Commands(
            velocity_in_world=np.zeros(2),
            up_m_s=up,
            yaw_rate=aim.body_yaw_rate,
            pitch=aim.pitch,
            gimbal_yaw=aim.gimbal_yaw,
            phase="search",
            aim=aim,
        )
    vel, up = follow_velocity(
        pose[:3, 3], tel.height_agl_m, target, est.velocity_in_world, cfg.follow
    )
    vel, state.accel_cmd = smooth_velocity(state.velocity_cmd, state.accel_cmd, vel, dt, cfg.follow)
    state.velocity_cmd = vel
    return Commands(
        velocity_in_world=vel,
        up_m_s=up,
        yaw_rate=aim.body_yaw_rate,
        pitch=aim.pitch,
        gimbal_yaw=aim.gimbal_yaw,
        phase="track",
        aim=aim,
    )


async def send(
    vehicle: Vehicle, cmd: Commands, tel: Telemetry, state: TrackLoopState, cfg: TrackConfig
) -> None:
    """Send the frame's commands: the gimbal every frame (with its feed-forward rates where
    the vehicle takes them, so it pans on with the target between frames and through the
    exposure); the body's velocity only when it has changed by more than the deadband, else
    the last setpoint again, unchanged, after ``resend_s`` (a link that wants a stream): every
    new setpoint is executed with a fresh error (a few degrees of direction at speed), and
    setpoints changed at the frame rate shake the body, whose yaw jitter smears the target."""
    set_rates = getattr(vehicle, "set_gimbal_rates", None)
    if set_rates is not None and cmd.aim is not None:
        await set_rates(cmd.aim.pitch_rate, cmd.aim.gimbal_yaw_rate)
    elif set_rates is not None:
        await set_rates(0.0, 0.0)
    await vehicle.set_gimbal(cmd.pitch, cmd.gimbal_yaw)
    r = cfg.runner
    fwd, left = _world_to_body(cmd.velocity_in_world, tel.yaw)
    new = (fwd, left, cmd.up_m_s, cmd.yaw_rate)
    if state.last_sent is not None:  # compared in the body's frame: as the body turns
        t0, sent = state.last_sent
        same = (
            math.dist(new[:3], sent[:3]) < r.velocity_deadband_m_s
            and abs(new[3] - sent[3]) < r.yaw_rate_deadband
        )
        if same:
            if tel.t_s - t0 >= r.resend_s:
                await vehicle.set_velocity(*sent)
                state.last_sent = (tel.t_s, sent)
            return
    await vehicle.set_velocity(*new)
    state.last_sent = (tel.t_s, new)

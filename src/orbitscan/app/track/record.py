"""What a tracking run writes and remembers: the open log, the photo writer, per-frame rows."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.track.config import TrackConfig
from orbitscan.app.track.loop import Commands, TrackLoopState, predicted_uv
from orbitscan.core.camera import CameraSpec
from orbitscan.core.telemetry import Frame, GroundTruth, Photo
from orbitscan.io.flightlog import FlightLog
from orbitscan.io.run_folder import clear_previous_run as clear_previous_run_files

__all__ = ["FrameRow", "TrackRecord", "clear_previous_run"]

RUN_OUTPUTS = (
    "flight.jsonl",
    "poses.csv",
    "geo.txt",
    "reference.csv",
    "report.html",
    "summary.json",
)
RUN_FOLDERS = ("images", "colmap_priors", "plots")


def clear_previous_run(run_dir: Path) -> None:
    """Flying into the folder of an earlier run replaces that run (never other files)."""
    clear_previous_run_files(run_dir, files=RUN_OUTPUTS, folders=RUN_FOLDERS)


@dataclass(frozen=True, kw_only=True, slots=True)
class FrameRow:
    """One tracking frame as the summary reads it (truth fields NaN without a simulator)."""

    t_s: float
    phase: str
    detected: bool
    det_uv: tuple[float, float]
    true_uv: tuple[float, float]
    true_visible: bool
    # the target's motion blur, at the camera's full still resolution, of a still taken now
    # with the shutter chosen for it
    blur_full_px: float
    shutter_s: float  # the shutter a still now would get (shutter priority)
    range_m: float


def blur_px(truth: GroundTruth | None, exposure_s: float, scale: float) -> float:
    """The target's blur (px) during an exposure from its true image velocity, x ``scale``."""
    if truth is None or truth.target_image_velocity_px_s is None:
        return math.nan
    return float(np.hypot(*truth.target_image_velocity_px_s)) * exposure_s * scale


@dataclass
class TrackRecord:
    cfg: TrackConfig
    run_dir: Path
    camera: CameraSpec
    log: FlightLog
    writer: Any
    rows: list[FrameRow] = field(default_factory=list)
    photos: list[dict[str, Any]] = field(default_factory=list)
    lost_events: int = 0
    events: list[str] = field(default_factory=list)

    def full_scale(self, frame: Frame | Photo) -> float:
        """Pixels of the full-resolution still per pixel of this image (by focal length)."""
        return float(self.camera.intrinsics.fx / frame.intrinsics.fx)

    def log_frame(
        self,
        frame: Frame,
        det: Any,
        state: TrackLoopState,
        cmd: Commands,
        *,
        expected_blur_px: float = math.nan,
        shutter_s: float | None = None,
    ) -> None:
        tel, truth, est = frame.telemetry, frame.truth, state.estimate
        true_uv = (math.nan, math.nan)
        visible, rng = False, math.nan
        if truth is not None and truth.target_uv is not None:
            true_uv = (float(truth.target_uv[0]), float(truth.target_uv[1]))
            visible = bool(truth.target_visible)
            if truth.target_in_world is not None:
                rng = float(np.linalg.norm(truth.target_in_world - truth.world_from_camera[:3, 3]))
        det_uv = (float(det.u), float(det.v)) if det else (math.nan, math.nan)
        shutter = self.camera.shutter_s if shutter_s is None else shutter_s
        row = FrameRow(
            t_s=frame.t_s,
            phase=cmd.phase,
            detected=bool(det),
            det_uv=det_uv,
            true_uv=true_uv,
            true_visible=visible,
            blur_full_px=blur_px(truth, shutter, self.full_scale(frame)),
            shutter_s=shutter,
            range_m=rng,
        )
        self.rows.append(row)
        self.log.write(
            "frame",
            frame.t_s,
            phase=cmd.phase,
            detection=_detection_fields(det),
            # where the gimbal law aims: the filter's target over the latency, in this image
            predicted_uv=predicted_uv(state, frame, self.cfg, self.cfg.runner.latency_s),
            estimate=None
            if est is None
            else {
                "position_m": est.mean[:2],
                "speed_m_s": est.mean[2],
                "heading": est.mean[3],
                "turn_rate": est.mean[4],
                "turning": est.turning,
                "turn_angle": state.turn_angle,
            },
            command={
                "pitch": cmd.pitch,
                "gimbal_yaw": cmd.gimbal_yaw,
                "yaw_rate": cmd.yaw_rate,
                "velocity_in_world": cmd.velocity_in_world,
                "up_m_s": cmd.up_m_s,
                "aim_yaw": cmd.aim.aim_yaw if cmd.aim else None,
                "aim_pitch": cmd.aim.aim_pitch if cmd.aim else None,
            },
            telemetry={
                "position_m": tel.position_in_world,
                "yaw": tel.yaw,
                "gimbal_pitch": tel.gimbal_pitch,
                "gimbal_yaw": tel.gimbal_yaw,
                "height_agl_m": tel.height_agl_m,
                "yaw_rate": tel.yaw_rate,
                "velocity_m_s": tel.velocity_in_world,
            },
            truth=None
            if truth is None
            else {
                "camera_m": truth.world_from_camera[:3, 3],
                "target_m": truth.target_in_world,
                "target_uv": truth.target_uv,
                "target_visible": truth.target_visible,
                "blur_full_px": row.blur_full_px,
                "target_image_velocity_px_s": truth.target_image_velocity_px_s,
            },
            expected_blur_px=expected_blur_px,
            shutter_s=shutter,
            image_width_px=frame.intrinsics.width_px,
            image_height_px=frame.intrinsics.height_px,
        )

    def add_photo(self, photo: Photo) -> None:
        path = self.writer.add(photo)
        truth = photo.truth
        blur = blur_px(truth, photo.exposure_s, self.full_scale(photo))
        gsd = math.nan
        if truth is not None and truth.target_in_world is not None:
            rng = float(np.linalg.norm(truth.target_in_world - truth.world_from_camera[:3, 3]))
            gsd = rng / self.camera.intrinsics.fx * 1000.0
        rec = {
            "image": Path(path).name,
            "blur_full_px": blur,
            "shutter_s": photo.exposure_s,
            "target_gsd_mm": gsd,
            "target_uv": None if truth is None else truth.target_uv,
            "target_visible": None if truth is None else truth.target_visible,
        }
        self.photos.append(rec)
        self.log.write("photo", photo.t_s, **rec)


def _detection_fields(det: Any) -> dict[str, Any]:
    if det:
        return {"u": det.u, "v": det.v, "box": det.box, "area_px": det.area_px, "score": det.score}
    return {"reason": getattr(det, "reason", "none")}

"""What one flight writes and remembers: the run folder's log and photos, the mission state."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.config import FlyConfig
from orbitscan.core.camera import CameraSpec
from orbitscan.core.mission import Command, MissionParams, MissionState, Observation, initial_state
from orbitscan.core.telemetry import Frame, Photo
from orbitscan.io.flightlog import FlightLog
from orbitscan.io.run_folder import write_mission_state
from orbitscan.vehicles.base import Vehicle

__all__ = ["FlightRecord", "camera_yaw_pos"]


def camera_yaw_pos(frame_or_photo: Frame | Photo) -> tuple[NDArray[np.float64], float]:
    """True camera position and heading when known, else the telemetry's."""
    truth = frame_or_photo.truth
    if truth is not None:
        r = truth.world_from_camera[:3, :3]
        axis = r @ np.array([0.0, 0.0, 1.0])
        return truth.world_from_camera[:3, 3].copy(), math.atan2(axis[1], axis[0])
    t = frame_or_photo.telemetry
    return np.asarray(t.position_in_world, float), t.yaw


def _fields(cmd: Command) -> dict[str, Any]:
    # an option left unset (None, e.g. Capture.gimbal_pitch) is not logged
    slots = getattr(cmd, "__slots__", ())
    return {k: getattr(cmd, k) for k in slots if getattr(cmd, k) is not None}


@dataclass(slots=True)
class FlightRecord:
    """One flight from preparation to summary: its setup, outputs and what happened so far.

    ``cfg`` is the configuration as flown (``--side-overlap`` resolves its shots per round
    before the loop); ``params`` is None until the pre-flight has built the mission's.
    """

    cfg: FlyConfig
    scene: Any
    camera: CameraSpec
    run_dir: Path
    vehicle: Vehicle
    own_vehicle: bool  # opened by the runner, closed by it
    log: FlightLog
    writer: Any
    calibration: Any = None  # a marker calibration given instead of a reference photo
    wall0: float = field(default_factory=time.monotonic)
    state: MissionState = field(default_factory=initial_state)
    params: MissionParams | None = None
    landed: bool = False
    t_takeoff: float = float("nan")
    t_end: float = float("nan")
    error: str | None = None
    battery_last: float = float("nan")  # at the last analysed frame
    # the gimbal pitch the guidance flies at (rad; app/preflight.py): the start's, or lower to
    # keep a planned standoff's ring in view; NaN until the take-off
    guidance_pitch: float = float("nan")
    photos_xy: list[NDArray[np.float64]] = field(default_factory=list)
    photos_heading: list[float] = field(default_factory=list)
    photos_t: list[float] = field(default_factory=list)
    photos_level: list[int] = field(default_factory=list)
    sortie: int = 1  # the job's sorties flown into this run folder (app/resume.py: > 1)
    images_before: int = 0  # photos the earlier sorties left in the dataset
    # a resumed sortie starts on the job's level resumed_level (0: not resumed), whose first
    # photo was level_first_image (of the dataset)
    resumed_level: int = 0
    level_first_image: int = 1
    # the earlier sorties' photo_check records: the coverage event counts the whole job
    earlier_checks: list[dict[str, Any]] = field(default_factory=list)
    battery_plan: Any = None  # core/planning/budget.py's SortiePlan, made before take-off

    def on_photo(self, photo: Photo) -> None:
        """Write a photo taken to the dataset and the log; remember where it was taken; the
        run's mission.json then says how far the job is."""
        path = self.writer.add(photo)
        pos, heading = camera_yaw_pos(photo)
        self.photos_xy.append(pos[:2])
        self.photos_heading.append(heading)
        self.photos_t.append(photo.t_s)
        self.photos_level.append(self.state.level)
        self.log.write(
            "photo",
            photo.t_s,
            image=path.name,
            index=self.images_before + len(self.photos_t),
            position_in_world=pos,
            heading=heading,
            telemetry_position=photo.telemetry.position_in_world,
            telemetry_yaw=photo.telemetry.yaw,
        )
        self.save_state("flying")

    def mission_state(self, status: str) -> dict[str, Any]:
        """Where the job stands: what mission.json holds (app/resume.py reads it back)."""
        state, params = self.state, self.params
        levels = params.levels if params is not None else self.cfg.levels
        cap = int(params.framing.top_cap) if params is not None else 0
        first = self.level_first_image
        if state.level != self.resumed_level:
            if state.level in self.photos_level:
                first = self.images_before + self.photos_level.index(state.level) + 1
            elif state.level > 1:
                first = self.images_before + len(self.photos_t) + 1  # none on it yet
        return {
            "status": status,
            "sortie": self.sortie,
            "images": self.images_before + len(self.photos_t),
            "images_sortie": len(self.photos_t),
            "last_image": getattr(self.writer, "count", None),
            "phase": state.phase,
            "level": state.level,
            "levels": levels,
            "level_first_image": first,
            "heading_progress_deg": math.degrees(state.heading_total - state.level_start_heading),
            "round_closed": state.rounds_done >= levels + cap,  # every ring and the cap
            # the distance to the markers' trajectory the orbit holds: a resumed sortie too
            "target_distance_m": state.baseline.target_distance_m,
            "land_reason": state.land_reason or (self.error or ""),
            "battery": self.battery_last,
            "t_s": self.photos_t[-1] + self.log.t_offset_s if self.photos_t else None,
            "error": self.error,
        }

    def save_state(self, status: str) -> None:
        """Write mission.json (atomically) with the job's state now."""
        write_mission_state(self.run_dir, self.mission_state(status))

    def log_frame(
        self, frame: Frame, obs: Observation, markers_uv: NDArray[np.float64], wind: float
    ) -> None:
        """The analysed frame's record: what the mission saw and decided, and the truth."""
        state = self.state
        est = state.estimate
        pos, heading = camera_yaw_pos(frame)
        self.log.write(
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

    def log_command(self, t_s: float, cmd: Command) -> None:
        self.log.write("command", t_s, command=type(cmd).__name__, **_fields(cmd))

"""Timeouts and options of the MAVLink backend."""

from __future__ import annotations

import math
from dataclasses import dataclass

from orbitscan.core.camera import CameraIntrinsics

__all__ = ["MavlinkParams"]


@dataclass(frozen=True, kw_only=True, slots=True)
class MavlinkParams:
    """Timeouts and options of the MAVLink backend."""

    connect_timeout_s: float = 15.0  # first autopilot heartbeat and first position
    command_timeout_s: float = 6.0  # MAVSDK retries a command ~3 times over ~2 s
    link_timeout_s: float = 2.0  # no position telemetry for this long = link lost
    takeoff_tolerance_m: float = 0.3
    settle_speed_m_s: float = 0.1  # send_stick returns when slower than this
    settle_timeout_s: float = 8.0
    gimbal_settle_s: float = 0.5  # no gimbal attitude feedback is read: wait this long
    video_url: str | None = None  # anything cv2.VideoCapture opens
    video_intrinsics: CameraIntrinsics | None = None  # default: `camera` scaled to the video
    camera: str = "phantom4pro"  # camera database name for default intrinsics
    stills_from_video: bool = False  # capture_photo grabs the newest video frame instead

    def __post_init__(self) -> None:
        for name in (
            "connect_timeout_s",
            "command_timeout_s",
            "link_timeout_s",
            "settle_timeout_s",
        ):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        if self.takeoff_tolerance_m <= 0 or self.settle_speed_m_s <= 0:
            raise ValueError("takeoff_tolerance_m and settle_speed_m_s must be > 0")
        if self.gimbal_settle_s < 0:
            raise ValueError(f"gimbal_settle_s must be >= 0, got {self.gimbal_settle_s}")

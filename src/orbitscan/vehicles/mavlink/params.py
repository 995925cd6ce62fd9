"""Timeouts and options of the MAVLink backend."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.geofence import Geofence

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
    # --- safety (issue 16) ---
    system_id: int | None = None  # the autopilot's MAVLink system id; None: the first that speaks
    geofence: Geofence = field(default_factory=Geofence)  # checked on every velocity setpoint
    setpoint_max_age_s: float = 1.0  # a setpoint older than this is replaced by zero (hover)
    photo_hold_s: float = 2.0  # a photo is taken flying on the setpoint, at most this long
    watchdog_period_s: float = 0.1  # how often the setpoint and link watchdog looks
    recovery_timeout_s: float = 3.0  # per hold/land/stop attempt when the link is in doubt
    camera_hosts: tuple[str, ...] = ()  # hosts a photo URL may name besides loopback
    # MAVLink 2 signing (signing.py): the 32-byte key; MAVSDK then talks through the relay
    signing_key: bytes | None = field(default=None, repr=False)
    photo_max_bytes: int = 64 * 2**20  # a bigger photo download is refused
    photo_timeout_s: float = 15.0  # whole photo download, thread included
    # --- latency (core/mission/latency.py) ---
    # the mission steers on where the drone will be when its command acts: the frame's age
    # plus this delay from the newest telemetry to the autopilot acting on a setpoint (the
    # SITL: see benchmarks/sitl_fly.py's command_delay lines); False steers on the frame
    latency_lead: bool = True
    command_delay_s: float = 0.05

    def __post_init__(self) -> None:
        for name in (
            "connect_timeout_s",
            "command_timeout_s",
            "link_timeout_s",
            "settle_timeout_s",
            "setpoint_max_age_s",
            "photo_hold_s",
            "watchdog_period_s",
            "recovery_timeout_s",
            "photo_timeout_s",
        ):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        if self.takeoff_tolerance_m <= 0 or self.settle_speed_m_s <= 0:
            raise ValueError("takeoff_tolerance_m and settle_speed_m_s must be > 0")
        if self.gimbal_settle_s < 0:
            raise ValueError(f"gimbal_settle_s must be >= 0, got {self.gimbal_settle_s}")
        if self.system_id is not None and not 1 <= self.system_id <= 255:
            raise ValueError(f"system_id must be in 1..255 (or None), got {self.system_id}")
        if not 0 <= self.command_delay_s <= 2:
            raise ValueError(f"command_delay_s must be in [0, 2] s, got {self.command_delay_s}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError(f"signing_key must be 32 bytes, got {len(self.signing_key)}")
        if not self.photo_max_bytes >= 1024:
            raise ValueError(f"photo_max_bytes must be >= 1024, got {self.photo_max_bytes}")

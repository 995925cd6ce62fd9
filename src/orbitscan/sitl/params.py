"""Where the SITL talks and how it behaves like PX4."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from orbitscan.sitl.dialect import AUTOPILOTS

__all__ = ["FAULT_KINDS", "Fault", "NavParams", "SitlParams", "parse_fault"]

FAULT_KINDS = ("drop-link", "drop-downlink", "arm-denied", "offboard-rejected", "mode-change")
_TIMED = ("drop-link", "drop-downlink", "mode-change")
DEFAULT_DROP_S = 5.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Fault:
    """A fault the SITL injects, for tests of the ground station's error paths.

    ``drop-link``: from ``at_s`` seconds after the first arming, for ``duration_s`` seconds,
    nothing is sent or read (both directions of the link down). ``drop-downlink``: the same,
    but commands are still read and acted on (only telemetry is lost). ``mode-change``: at
    ``at_s`` after the first arming the autopilot switches itself to ``mode`` (a pilot's mode
    switch or the autopilot's own RTL: PX4 POSCTL, RTL, LAND, HOLD; ArduPilot LOITER, RTL,
    LAND). ``arm-denied``: every arm command is denied with a STATUSTEXT reason.
    ``offboard-rejected``: every switch to offboard (PX4) or GUIDED (ArduPilot) is denied with
    a reason.
    """

    kind: str
    at_s: float = 0.0
    duration_s: float = DEFAULT_DROP_S
    mode: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault must be one of {', '.join(FAULT_KINDS)}, got {self.kind!r}")
        if not (math.isfinite(self.at_s) and 0 <= self.at_s <= 86400):
            raise ValueError(f"fault time must be within [0, 86400] s, got {self.at_s}")
        if not (0 < self.duration_s <= math.inf):  # inf: the link never comes back
            raise ValueError(f"fault duration must be > 0 s, got {self.duration_s}")
        modes = ("POSCTL", "RTL", "LAND", "HOLD", "LOITER")
        if self.kind == "mode-change" and self.mode not in modes:
            raise ValueError(f"mode-change needs a mode of {', '.join(modes)}, got {self.mode!r}")

    def __str__(self) -> str:
        if self.kind == "mode-change":
            return f"{self.kind}@{self.at_s:g}:{self.mode}"
        if self.kind in _TIMED:
            return f"{self.kind}@{self.at_s:g}+{self.duration_s:g}"
        return self.kind


def parse_fault(text: str) -> Fault:
    """``drop-link@T[+D]`` / ``drop-downlink@T[+D]`` (T seconds after arming, D seconds long,
    default 5, ``inf`` for ever), ``mode-change@T:MODE``, ``arm-denied``, ``offboard-rejected``.

    >>> str(parse_fault("drop-link@3+2")), str(parse_fault("mode-change@4:RTL"))
    ('drop-link@3+2', 'mode-change@4:RTL')
    """
    kind, _, when = text.strip().partition("@")
    if kind not in _TIMED:
        if when:
            raise ValueError(f"fault {kind!r} takes no time; got {text!r}")
        return Fault(kind=kind)
    if not when:
        raise ValueError(f"{kind} needs a time: {kind}@T..., got {text!r}")
    mode = ""
    if kind == "mode-change":
        when, _, mode = when.partition(":")
        mode = mode.upper()
    at, _, dur = when.partition("+")
    try:
        at_s = float(at)
        duration_s = float(dur) if dur else DEFAULT_DROP_S
    except ValueError:
        raise ValueError(f"{kind}@T+D needs numbers of seconds, got {text!r}") from None
    return Fault(kind=kind, at_s=at_s, duration_s=duration_s, mode=mode)


@dataclass(frozen=True, kw_only=True, slots=True)
class NavParams:
    """How the emulated PX4 flies by itself (take-off, return to launch, missions)."""

    takeoff_done_m: float = 0.1  # TAKEOFF mode ends within this of the height ...
    takeoff_done_m_s: float = 0.2  # ... and slower than this vertically
    mission_takeoff_done_m: float = 0.15  # a mission's NAV_TAKEOFF item: within this height
    min_takeoff_m: float = 0.5  # lowest take-off height a command or mission item gets
    max_takeoff_m: float = 500.0
    cruise_m_s: float = 5.0  # PX4 MPC_XY_CRUISE default: mission speed
    return_alt_m: float = 30.0  # PX4 RTL_RETURN_ALT default (reported, not flown)
    approach_gain: float = 0.8  # 1/s: speed at most this times the distance left
    rtl_arrive_m: float = 0.3  # return to launch lands within this of home
    rtl_setpoint_hz: int = 5  # each new setpoint draws a fresh execution error
    mission_setpoint_hz: int = 10
    climb_gain: float = 1.0  # 1/s: vertical speed per metre of height error ...
    max_climb_m_s: float = 2.0  # ... within this
    yaw_gain: float = 1.5  # 1/s: yaw rate per radian off the leg's bearing ...
    max_yaw_rate: float = 1.0  # ... within this (rad/s)
    nose_along_leg_m: float = 1.0  # turn the nose along the leg only farther than this
    acceptance_m: float = 1.0  # waypoint acceptance radius when the item gives none
    waypoint_dz_m: float = 0.5  # height tolerance of a reached waypoint

    def __post_init__(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.min_takeoff_m < self.max_takeoff_m:
            raise ValueError("need min_takeoff_m < max_takeoff_m")


@dataclass(frozen=True, kw_only=True, slots=True)
class SitlParams:
    """Where the simulated vehicle talks and how it behaves like PX4."""

    host: str = "127.0.0.1"  # the ground station's address
    port: int = 14540  # the ground station's port (PX4 SITL convention)
    system_id: int = 1
    component_id: int = 1  # MAV_COMP_ID_AUTOPILOT1
    tick_s: float = 0.02  # simulated time per loop turn (50 Hz)
    offboard_loss_s: float = 1.0  # PX4 COM_OF_LOSS_T default
    takeoff_alt_m: float = 2.5  # PX4 MIS_TAKEOFF_ALT default
    rtl_speed_m_s: float = 3.0
    seed: int = 0
    video_port: int | None = None  # HTTP MJPEG stream of the camera; 0 = any free port
    video_host: str = "127.0.0.1"
    video_size: tuple[int, int] = (640, 480)
    video_fps: float = 15.0
    autopilot: str = "px4"  # the dialect: "px4" or "ardupilot" (Copter)
    camera: bool = True  # a MAVLink camera component (camera protocol v2) and a gimbal
    camera_component_id: int = 100  # MAV_COMP_ID_CAMERA
    still_size: tuple[int, int] | None = None  # photos; None = the camera's full resolution
    http_port: int = 0  # stills (and video) over HTTP; 0 = any free port
    photo_urls: str = "http"  # the file_url of a still: "http" (/images/) or "mftp" (MAVLink FTP)
    gimbal_rate_deg_s: float | None = None  # None: the simulated gimbal's own rate
    faults: tuple[Fault, ...] = ()
    nav: NavParams = field(default_factory=NavParams)
    # MAVLink 2 signing: sign what is sent, reject what is not signed with this 32-byte key
    signing_key: bytes | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be in 1..65535, got {self.port}")
        if not 1 <= self.system_id <= 255:
            raise ValueError(f"system_id must be in 1..255, got {self.system_id}")
        if not 0.001 <= self.tick_s <= 0.2:
            raise ValueError(f"tick_s must be in [0.001, 0.2] s, got {self.tick_s}")
        if self.offboard_loss_s <= 0:
            raise ValueError(f"offboard_loss_s must be > 0, got {self.offboard_loss_s}")
        if not 0.5 <= self.takeoff_alt_m <= 500:
            raise ValueError(f"takeoff_alt_m must be in [0.5, 500] m, got {self.takeoff_alt_m}")
        if self.video_port is not None and not 0 <= self.video_port < 65536:
            raise ValueError(f"video_port must be in 0..65535, got {self.video_port}")
        w, h = self.video_size
        if not (16 <= w <= 4000 and 16 <= h <= 3000):
            raise ValueError(f"video_size must be within 16x16..4000x3000, got {self.video_size}")
        if not 0.5 <= self.video_fps <= 60:
            raise ValueError(f"video_fps must be in [0.5, 60], got {self.video_fps}")
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(
                f"autopilot must be one of {', '.join(AUTOPILOTS)}, got {self.autopilot!r}"
            )
        if not 1 <= self.camera_component_id <= 255 or self.camera_component_id == 1:
            raise ValueError(
                f"camera_component_id must be in 2..255, got {self.camera_component_id}"
            )
        if self.still_size is not None:
            w, h = self.still_size
            if not (16 <= w <= 8192 and 16 <= h <= 8192):
                raise ValueError(
                    f"still_size must be within 16x16..8192x8192, got {self.still_size}"
                )
        if not 0 <= self.http_port < 65536:
            raise ValueError(f"http_port must be in 0..65535, got {self.http_port}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError(f"signing_key must be 32 bytes, got {len(self.signing_key)}")
        if self.photo_urls not in ("http", "mftp"):
            raise ValueError(f"photo_urls must be 'http' or 'mftp', got {self.photo_urls!r}")

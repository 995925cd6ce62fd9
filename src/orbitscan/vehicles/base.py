"""The Vehicle protocol every backend implements, and the values it exchanges.

Images are ``uint8`` arrays of shape (H, W, 3) in **RGB** order (as MuJoCo renders and as JPEG
files hold them); convert at the edge when calling OpenCV functions that assume BGR.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from orbitscan.core.telemetry import Frame, Photo, Telemetry

__all__ = ["Readiness", "Vehicle", "VehicleError"]


class VehicleError(RuntimeError):
    """A backend could not do what it was asked; carries what was tried."""

    def __init__(self, message: str, *, action: str, params: dict[str, Any] | None = None) -> None:
        super().__init__(f"{action}: {message}")
        self.action = action
        self.params = dict(params or {})


@dataclass(frozen=True, kw_only=True, slots=True)
class Readiness:
    """What a real vehicle reports before arming, for the pre-flight checks (app/vehicle_checks).

    A backend that flies real aircraft offers ``async def readiness() -> Readiness``; the
    simulator does not (nothing to check). ``None`` means the vehicle did not report it.
    """

    link_age_s: float  # since the last position telemetry
    autopilot: str  # "px4", "ardupilot" or "unknown"
    system_id: int | None = None
    system_id_checked: bool = False  # the autopilot was picked by its expected system id
    autopilots_heard: tuple[int, ...] = ()  # system ids of every autopilot on the link
    gps_fix: str | None = None  # MAVSDK FixType name: NO_GPS, NO_FIX, FIX_2D, FIX_3D, ...
    satellites: int | None = None
    home_set: bool | None = None
    battery_frac: float | None = None  # 0..1
    failsafe_params: dict[str, float | None] = field(default_factory=dict)  # None: not readable
    camera: bool | None = None  # stills can be taken (a camera component, or stills from video)
    gimbal: bool | None = None
    armed: bool = False
    in_air: bool = False


@runtime_checkable
class Vehicle(Protocol):
    """What every backend offers (sim, mavlink, fake). All motion calls are async.

    ``send_stick`` is the DJI virtual-stick call of the seed paper (Table 1) in velocity mode:
    ``pitch`` m/s forward, ``roll`` m/s to the right, ``yaw`` rad/s clockwise seen from above
    (DJI sign), ``throttle`` m/s up; held for ``duration_s``, then hover; returns when done.

    ``set_velocity`` is a continuous body-frame setpoint in FLU: forward, left, up (m/s), and
    yaw rate counter-clockwise (rad/s); it holds until the next call. (A real drone holds it
    through ``sleep`` only: across any other slow await its watchdog zeroes it after
    ``MavlinkParams.setpoint_max_age_s``.)
    """

    async def takeoff(self, height_m: float) -> None: ...

    async def land(self) -> None: ...

    async def hold(self) -> None: ...

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None: ...

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None: ...

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None: ...

    async def capture_photo(self) -> Photo: ...

    async def frame(self) -> Frame:
        """The newest live-video frame."""
        ...

    def frames(self) -> AsyncIterator[Frame]:
        """Live video frames at the stream's rate."""
        ...

    async def telemetry(self) -> Telemetry: ...

    async def sleep(self, duration_s: float) -> None:
        """Wait on the vehicle's clock (simulated time in the simulator)."""
        ...

    async def close(self) -> None: ...

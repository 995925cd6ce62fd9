"""The Vehicle protocol every backend implements, and the values it exchanges.

Images are ``uint8`` arrays of shape (H, W, 3) in **RGB** order (as MuJoCo renders and as JPEG
files hold them); convert at the edge when calling OpenCV functions that assume BGR.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any, Protocol, runtime_checkable

from orbitscan.core.telemetry import Frame, Photo, Telemetry

__all__ = ["Vehicle", "VehicleError"]


class VehicleError(RuntimeError):
    """A backend could not do what it was asked; carries what was tried."""

    def __init__(self, message: str, *, action: str, params: dict[str, Any] | None = None) -> None:
        super().__init__(f"{action}: {message}")
        self.action = action
        self.params = dict(params or {})


@runtime_checkable
class Vehicle(Protocol):
    """What every backend offers (sim, mavlink, fake). All motion calls are async.

    ``send_stick`` is the DJI virtual-stick call of the seed paper (Table 1) in velocity mode:
    ``pitch`` m/s forward, ``roll`` m/s to the right, ``yaw`` rad/s clockwise seen from above
    (DJI sign), ``throttle`` m/s up; held for ``duration_s``, then hover; returns when done.

    ``set_velocity`` is a continuous body-frame setpoint in FLU: forward, left, up (m/s), and
    yaw rate counter-clockwise (rad/s); it holds until the next call.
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

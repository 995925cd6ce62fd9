"""A Vehicle wrapper that stops the caller at its next vehicle call once the operator aborts.

:class:`AbortGuard` delegates every protocol call to the vehicle it wraps; before each motion,
camera or sleep call it polls ``abort`` and raises :class:`FlightAborted` when it returns True.
``hold``, ``land``, ``telemetry`` and ``close`` are never stopped: they are what an abort does.
The runner wraps the vehicle in it for the phases before the mission's own loop (take-off, the
return above the take-off spot, the probes), where no mission step would see the abort.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from orbitscan.core.telemetry import Frame, Photo
from orbitscan.vehicles.base import Vehicle
from orbitscan.vehicles.wrapper import VehicleWrapper

__all__ = ["AbortGuard", "FlightAborted"]


class FlightAborted(Exception):
    """The operator aborted (the dashboard's abort, SIGTERM, SIGHUP): hold and land."""


class AbortGuard(VehicleWrapper):
    """Delegate to ``inner`` (implements ``Vehicle``); raise FlightAborted once ``abort()``."""

    def __init__(self, inner: Vehicle, abort: Callable[[], bool]) -> None:
        super().__init__(inner)
        self.abort = abort

    def _check(self, action: str) -> None:
        if self.abort():
            raise FlightAborted(f"operator abort before {action}")

    async def takeoff(self, height_m: float) -> None:
        self._check("take-off")
        await self.inner.takeoff(height_m)

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        self._check("set_gimbal")
        await self.inner.set_gimbal(pitch_rad, yaw_rad)

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        self._check("send_stick")
        await self.inner.send_stick(pitch, roll, yaw, throttle, duration_s)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        self._check("set_velocity")
        await self.inner.set_velocity(forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)

    async def capture_photo(self) -> Photo:
        self._check("capture_photo")
        return await self.inner.capture_photo()

    async def frame(self) -> Frame:
        self._check("frame")
        return await self.inner.frame()

    async def frames(self) -> AsyncIterator[Frame]:
        async for frame in self.inner.frames():
            self._check("frame")
            yield frame

    async def sleep(self, duration_s: float) -> None:
        self._check("sleep")
        await self.inner.sleep(duration_s)

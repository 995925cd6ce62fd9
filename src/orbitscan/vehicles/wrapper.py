"""The base of the Vehicle wrappers: every protocol call passed to the vehicle it wraps.

A wrapper (:class:`~orbitscan.vehicles.guarded.AbortGuard`,
:class:`~orbitscan.vehicles.observed.ObservedVehicle`, ...) subclasses :class:`VehicleWrapper`
and overrides only the calls it changes; the rest, and the backend's extras (``reference_photo``,
``realtime``, ``scene`` ...), reach ``inner`` unchanged.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

from orbitscan.core.telemetry import Frame, Photo, Telemetry
from orbitscan.vehicles.base import Vehicle

__all__ = ["VehicleWrapper"]


class VehicleWrapper:
    """Delegate every ``Vehicle`` call to ``inner``.

    Examples
    --------
    >>> class Backend:  # a backend with an extra beyond the protocol
    ...     realtime = False
    >>> VehicleWrapper(Backend()).realtime
    False
    """

    def __init__(self, inner: Vehicle) -> None:
        self.inner = inner

    async def takeoff(self, height_m: float) -> None:
        await self.inner.takeoff(height_m)

    async def land(self) -> None:
        await self.inner.land()

    async def hold(self) -> None:
        await self.inner.hold()

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        await self.inner.set_gimbal(pitch_rad, yaw_rad)

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        await self.inner.send_stick(pitch, roll, yaw, throttle, duration_s)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        await self.inner.set_velocity(forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)

    async def capture_photo(self) -> Photo:
        return await self.inner.capture_photo()

    async def frame(self) -> Frame:
        return await self.inner.frame()

    async def frames(self) -> AsyncIterator[Frame]:
        async for frame in self.inner.frames():
            yield frame

    async def telemetry(self) -> Telemetry:
        return await self.inner.telemetry()

    async def sleep(self, duration_s: float) -> None:
        await self.inner.sleep(duration_s)

    async def close(self) -> None:
        await self.inner.close()

    def __getattr__(self, name: str) -> Any:
        # backend extras pass through; "inner" itself missing means __init__ has not run yet
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

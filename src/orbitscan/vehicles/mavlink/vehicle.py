"""MavlinkVehicle: a PX4 (or ArduPilot) autopilot as a Vehicle: take-off, landing, and the
offboard, gimbal, video and camera parts of this package.

- world frame: the autopilot's local NED origin, turned into ENU (x east = NED y, y north = NED
  x, z up = -NED z). ``height_agl_m`` is the height above home.
"""

from __future__ import annotations

import asyncio

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.camera import MavlinkCamera
from orbitscan.vehicles.mavlink.gimbal import MavlinkGimbal
from orbitscan.vehicles.mavlink.offboard import MavlinkOffboard
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["MavlinkVehicle"]


class MavlinkVehicle(MavlinkCamera, MavlinkGimbal, MavlinkOffboard):
    """A MAVLink autopilot (PX4 first, ArduPilot through the same MAVSDK calls) as a Vehicle.

    Build with :meth:`connect`::

        vehicle = await MavlinkVehicle.connect("udpin://0.0.0.0:14540")
        await vehicle.takeoff(3.0)
        await vehicle.set_velocity(1.0, 0.0, 0.0, 0.0)  # 1 m/s forward
        await vehicle.land()
        await vehicle.close()
    """

    @classmethod
    async def connect(cls, url: str, params: MavlinkParams | None = None) -> MavlinkVehicle:
        """Connect, wait for an autopilot and its first position telemetry."""
        vehicle = cls(url, params)
        try:
            await vehicle._connect()
        except BaseException:
            await vehicle.close()
            raise
        return vehicle

    async def takeoff(self, height_m: float) -> None:
        params = {"height_m": height_m}
        if not 0.5 <= height_m <= 500:
            raise VehicleError("height must be in [0.5, 500] m", action="takeoff", params=params)
        act = self._action
        await self._call("takeoff", lambda: act.set_takeoff_altitude(float(height_m)), params)
        if not self._armed():
            await self._call("arm", act.arm, params)
        await self._call("takeoff", act.takeoff, params)
        self._offboard_active = False
        tol = self.params.takeoff_tolerance_m

        def reached() -> bool:
            v = self._latest["pv"].velocity
            return self._height_m() >= height_m - tol and abs(v.down_m_s) < 0.3

        await self._wait_until(
            "takeoff", reached, 30.0 + height_m / 1.0, f"did not reach {height_m} m"
        )

    async def land(self) -> None:
        if not self._armed() and not bool(self._latest.get("in_air", False)):
            self._check_link("land")
            return
        await self._call("land", self._action.land)
        self._offboard_active = False
        await self._wait_until(
            "land", lambda: not self._armed(), 60.0 + 2.0 * self._height_m(), "did not disarm"
        )

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s))

"""MavlinkVehicle: a PX4 (or ArduPilot) autopilot as a Vehicle: take-off, landing, and the
offboard, gimbal, video and camera parts of this package.

- world frame: the autopilot's local NED origin, turned into ENU (x east = NED y, y north = NED
  x, z up = -NED z). ``height_agl_m`` is the height above home.
- take-off records the take-off point (the geofence's centre) and refuses a height above the
  fence's ceiling; an arm or take-off the autopilot denies raises with its reason.
- land zeroes the setpoint first (MAVSDK keeps re-sending it) and is tried on a link in doubt.
"""

from __future__ import annotations

import asyncio
import logging

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.camera import MavlinkCamera
from orbitscan.vehicles.mavlink.convert import enu_from_ned
from orbitscan.vehicles.mavlink.gimbal import MavlinkGimbal
from orbitscan.vehicles.mavlink.offboard import MavlinkOffboard
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.mavlink.readiness import MavlinkReadiness

__all__ = ["MavlinkVehicle"]

log = logging.getLogger(__name__)


class MavlinkVehicle(MavlinkCamera, MavlinkGimbal, MavlinkOffboard, MavlinkReadiness):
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
            vehicle._tasks.append(asyncio.create_task(vehicle._watch_setpoints()))
        except BaseException:
            await vehicle.close()
            raise
        return vehicle

    async def takeoff(self, height_m: float) -> None:
        params = {"height_m": height_m}
        if not 0.5 <= height_m <= 500:
            raise VehicleError("height must be in [0.5, 500] m", action="takeoff", params=params)
        ceiling = self.params.geofence.max_height_m
        if height_m > ceiling:
            raise VehicleError(
                f"height {height_m:g} m is above the geofence's ceiling of {ceiling:g} m",
                action="takeoff",
                params=params,
            )
        # MAVSDK sends the take-off height above sea level from the home position it heard:
        # without one PX4 gets a height ~the home's altitude too low and denies it
        await self._wait_until(
            "takeoff",
            lambda: "home" in self._latest,
            self.params.command_timeout_s,
            "no home position from the autopilot",
        )
        act = self._action
        await self._call("takeoff", lambda: act.set_takeoff_altitude(float(height_m)), params)
        if not self._in_air():
            pv = self._latest["pv"]
            self._home_in_world = enu_from_ned(
                pv.position.north_m, pv.position.east_m, pv.position.down_m
            )
        if not self._armed():
            await self._call("arm", act.arm, params)
        await self._learn_autopilot()
        self._modes.commanding("TAKEOFF")
        await self._call("takeoff", act.takeoff, params)
        self._offboard_active = False
        tol = self.params.takeoff_tolerance_m

        def reached() -> bool:
            v = self._latest["pv"].velocity
            return self._height_m() >= height_m - tol and abs(v.down_m_s) < 0.3

        await self._wait_until(
            "takeoff", reached, 30.0 + height_m / 1.0, f"did not reach {height_m} m"
        )

    def _in_air(self) -> bool:
        return bool(self._latest.get("in_air", False))

    async def land(self) -> None:
        if not self._armed() and not self._in_air():
            self._check_link("land")
            return
        self._check_mode("land")
        try:
            await self._zero("land")
        except Exception as exc:  # the land command matters more
            log.error("land: zero setpoint not sent: %s", exc)
        self._modes.commanding("LAND")
        await self._call("land", self._action.land, recovery=True)
        self._offboard_active = False
        await self._wait_until(
            "land", lambda: not self._armed(), 60.0 + 2.0 * self._height_m(), "did not disarm"
        )

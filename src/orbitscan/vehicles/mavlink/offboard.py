"""Velocity setpoints over MAVLink: offboard ``VelocityBodyYawspeed``, the DJI stick call, hold.

- ``set_velocity`` -> offboard ``VelocityBodyYawspeed`` (forward, right = -left, down = -up,
  ``yawspeed_deg_s`` = -deg(CCW yaw rate)); offboard mode is started on the first setpoint.
- ``send_stick`` is the DJI call (``yaw`` clockwise, ``roll`` to the right), held on the wall
  clock, then a zero setpoint until the drone has stopped.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.convert import body_frd_from_flu
from orbitscan.vehicles.mavlink.link import MavlinkLink

__all__ = ["MavlinkOffboard"]


class MavlinkOffboard(MavlinkLink):
    """Offboard velocity control and hold on top of the link."""

    async def hold(self) -> None:
        """Hover in place: stop offboard (the autopilot's Hold mode) or command Hold."""
        if self._offboard_active:
            await self._call("hold", self._offboard.stop)
            self._offboard_active = False
        else:
            await self._call("hold", self._action.hold)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        from mavsdk.asyncio.plugins.offboard import VelocityBodyYawspeed

        values = (forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)
        params = dict(
            zip(("forward_m_s", "left_m_s", "up_m_s", "yaw_rate_rad_s"), values, strict=True)
        )
        if not all(math.isfinite(v) for v in values):
            raise VehicleError("setpoint must be finite", action="set_velocity", params=params)
        fwd, right, down, yaw_deg_s = body_frd_from_flu(*values)
        setpoint = VelocityBodyYawspeed(fwd, right, down, yaw_deg_s)
        off = self._offboard
        await self._call("set_velocity", lambda: off.set_velocity_body(setpoint), params)
        if not self._offboard_active:
            await self._call("set_velocity", off.start, params)
            self._offboard_active = True

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        """DJI virtual stick: ``pitch`` m/s forward, ``roll`` m/s right, ``yaw`` rad/s clockwise,
        ``throttle`` m/s up, held for ``duration_s`` (wall clock); then stop and settle."""
        if duration_s < 0 or not math.isfinite(duration_s):
            raise VehicleError(
                "duration_s must be >= 0", action="send_stick", params={"duration_s": duration_s}
            )
        await self.set_velocity(pitch, -roll, throttle, -yaw)
        t_end = time.monotonic() + duration_s
        while (left := t_end - time.monotonic()) > 0:
            self._check_link("send_stick")
            await asyncio.sleep(min(0.1, left))
        await self.set_velocity(0.0, 0.0, 0.0, 0.0)

        def settled() -> bool:
            rates = self._latest.get("rates")
            r = abs(rates.yaw_rad_s) if rates is not None else 0.0
            return self._speed_m_s() < self.params.settle_speed_m_s and r < 0.05

        with contextlib.suppress(VehicleError):
            await self._wait_until(
                "send_stick", settled, self.params.settle_timeout_s, "did not settle"
            )
        self._check_link("send_stick")

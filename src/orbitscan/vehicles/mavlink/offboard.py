"""Velocity setpoints over MAVLink: offboard ``VelocityBodyYawspeed``, the DJI stick call, hold.

- ``set_velocity`` -> offboard ``VelocityBodyYawspeed`` (forward, right = -left, down = -up,
  ``yawspeed_deg_s`` = -deg(CCW yaw rate)); offboard mode is started on the first setpoint.
  Every setpoint passes the geofence first (core/geofence.py: speed and yaw rate clamped; a
  breach holds and raises).
- ``send_stick`` is the DJI call (``yaw`` clockwise, ``roll`` to the right), held on the
  vehicle's clock, then a zero setpoint until the drone has stopped; on any error the zero
  goes out first.

MAVSDK re-sends the last setpoint at 20 Hz until offboard is stopped, so a setpoint would stay
active across any slow await. Hence a watchdog: a setpoint older than ``setpoint_max_age_s`` of
vehicle time (the drift it allows is speed x that time) becomes zero (hover); on a lost link
(no position for ``link_timeout_s`` of wall time: a downlink-only dropout included) it zeroes
and stops the stream (offboard stop: MAVSDK stops sending at once, then asks for Hold), leaving
the vehicle to its own failsafe; any error of a setpoint call stops the stream the same way.
After a pilot's take-over only the zero is sent (no mode switch).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Awaitable
from typing import Any, TypeVar

import numpy as np

from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.geofence import FenceDecision, fence_setpoint
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.convert import body_frd_from_flu, enu_from_ned
from orbitscan.vehicles.mavlink.link import MavlinkLink
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["MavlinkOffboard"]

log = logging.getLogger(__name__)

_ZERO = (0.0, 0.0, 0.0, 0.0)

T = TypeVar("T")


class MavlinkOffboard(MavlinkLink):
    """Offboard velocity control, its fence and watchdog, and hold on top of the link."""

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        super().__init__(url, params)
        self._streaming = False  # MAVSDK is re-sending a setpoint
        self._setpoint: tuple[float, float, float, float] = _ZERO  # FLU, as sent
        self._setpoint_expires = math.inf  # vehicle time (_wait_clock_s) it is zeroed after
        self._home_in_world: np.ndarray | None = None  # take-off point, ENU
        self._link_lost = False
        self.stale_setpoints = 0  # zeroed by the watchdog
        self.fence_clamps = 0  # setpoints whose speed or yaw rate was clamped

    # --- hold ------------------------------------------------------------------------------
    async def hold(self) -> None:
        """Hover in place: stop offboard (the autopilot's Hold mode) or command Hold.

        Tried on a link in doubt too; refused after a take-over (no mode switch over the pilot).
        """
        self._check_mode("hold")
        self._modes.commanding("HOLD")
        if self._streaming or self._offboard_active:
            try:
                await self._call("hold", self._offboard.stop, recovery=True)
            finally:  # MAVSDK stopped re-sending in any case
                self._streaming = self._offboard_active = False
                self._setpoint = _ZERO
        else:
            await self._call("hold", self._action.hold, recovery=True)

    # --- setpoints -------------------------------------------------------------------------
    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        values = (forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)
        params = dict(
            zip(("forward_m_s", "left_m_s", "up_m_s", "yaw_rate_rad_s"), values, strict=True)
        )
        if not all(math.isfinite(v) for v in values):
            raise VehicleError("setpoint must be finite", action="set_velocity", params=params)
        self._check_mode("set_velocity", params)
        if values == _ZERO and self._streaming:
            # a stop is tried on a link in doubt too (no fence, no link check)
            await self._zero("set_velocity")
            return
        try:
            decision = await self._fenced("set_velocity", values, params)
        except BaseException:
            await self._stop_stream("set_velocity")  # a lost link: nothing more goes out
            raise
        await self._send_setpoint("set_velocity", decision.setpoint, params)
        self._setpoint_expires = self._wait_clock_s() + self.params.setpoint_max_age_s

    async def _fenced(
        self, action: str, values: tuple[float, float, float, float], params: dict[str, Any]
    ) -> FenceDecision:
        """The setpoint within the limits; on a breach: hold, then raise."""
        self._check_link(action, params)
        pv, att = self._latest["pv"], self._latest["attitude"]
        here = enu_from_ned(pv.position.north_m, pv.position.east_m, pv.position.down_m)
        if self._home_in_world is None:
            log.warning("no take-off point seen: the fence is centred on the first setpoint")
            self._home_in_world = here
        decision = fence_setpoint(
            self.params.geofence,
            values,
            home_in_world=self._home_in_world,
            position_in_world=here,
            height_m=self._height_m(),
            yaw=yaw_from_heading_deg(float(att.yaw_deg)),
        )
        if decision.breach is not None:
            with contextlib.suppress(VehicleError):
                await self.hold()
            raise VehicleError(
                f"geofence: {decision.breach}; holding", action="geofence", params=params
            )
        if decision.clamped:
            self.fence_clamps += 1
            if self.fence_clamps == 1:
                log.warning("setpoint %s clamped (%s)", values, ", ".join(decision.clamped))
        return decision

    async def _send_setpoint(
        self, action: str, flu: tuple[float, float, float, float], params: dict[str, Any]
    ) -> None:
        """Send one setpoint, starting offboard on the first; any error stops the stream."""
        from mavsdk.asyncio.plugins.offboard import VelocityBodyYawspeed

        setpoint = VelocityBodyYawspeed(*body_frd_from_flu(*flu))
        off = self._offboard
        try:
            await self._call(action, lambda: off.set_velocity_body(setpoint), params)
            self._streaming = True
            self._setpoint = flu
            self._setpoint_expires = math.inf  # its age counts once set_velocity returns
            if not self._offboard_active:
                self._modes.commanding("OFFBOARD")
                await self._call(action, off.start, params)
                self._offboard_active = True
        except BaseException:
            await self._stop_stream(action)
            raise

    async def _zero(self, action: str) -> None:
        """Replace the setpoint MAVSDK re-sends by zero (hover); no mode switch."""
        from mavsdk.asyncio.plugins.offboard import VelocityBodyYawspeed

        if not self._streaming or self._closed:
            return
        off = self._offboard
        await asyncio.wait_for(
            off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)),
            timeout=self.params.recovery_timeout_s,
        )
        self._setpoint = _ZERO
        log.debug("%s: zero setpoint sent", action)

    async def _stop_stream(self, action: str) -> None:
        """Zero, then stop MAVSDK's re-sending (offboard stop asks for Hold); never raises.

        After a take-over only the zero goes out: stopping offboard would switch modes.
        """
        try:
            await self._zero(action)
        except Exception as exc:
            log.error("%s: zero setpoint not sent: %s", action, exc)
        if self._modes.taken_over is not None or not (self._streaming or self._offboard_active):
            return
        try:
            self._modes.commanding("HOLD")
            await self._call(action, self._offboard.stop, recovery=True)
        except Exception as exc:
            log.error("%s: offboard stop not acknowledged (sending stopped): %s", action, exc)
        finally:
            self._streaming = self._offboard_active = False

    def _on_take_over(self) -> None:
        if self._streaming:
            task = asyncio.get_running_loop().create_task(self._zero_logged("take-over"))
            self._tasks.append(task)

    async def _zero_logged(self, action: str) -> None:
        try:
            await self._zero(action)
        except Exception as exc:
            log.error("%s: zero setpoint not sent: %s", action, exc)

    async def _watch_setpoints(self) -> None:
        """Zero a setpoint older than its age; stop the stream when the link is lost."""
        p = self.params
        while not self._closed:
            await asyncio.sleep(p.watchdog_period_s)
            now = time.monotonic()
            stale_link = now - self._last_position_wall > p.link_timeout_s
            vehicle_now = self._wait_clock_s()
            if not stale_link:
                self._link_lost = False
            if not self._streaming:
                continue
            if stale_link and not self._link_lost:
                self._link_lost = True
                log.error(
                    "link lost: no telemetry for %.1f s; setpoints stopped, the autopilot's "
                    "own failsafe takes over",
                    now - self._last_position_wall,
                )
                await self._stop_stream("link watchdog")
            elif self._setpoint != _ZERO and vehicle_now > self._setpoint_expires:
                self.stale_setpoints += 1
                log.warning(
                    "setpoint %s older than %.1f s: zeroed", self._setpoint, p.setpoint_max_age_s
                )
                await self._zero_logged("setpoint watchdog")

    async def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` on the vehicle's clock, flying on the current setpoint (kept
        fresh, fenced).

        The clock is the autopilot's (video.py: its boot time as heard, carried on by the wall
        clock for at most 0.1 s past a sample, or entirely once the link is lost), so a vehicle
        running slower than the wall clock (a loaded SITL) flies the asked duration, as the
        mission's timing assumes. Only here (and during a photo, :meth:`_flying_during`) does a
        setpoint outlive ``setpoint_max_age_s``: any other await (a frame) lets the watchdog
        zero it.
        """
        await self._fly_on("sleep", max(0.0, duration_s))

    async def _fly_on(self, action: str, duration_s: float) -> None:
        """Keep the current setpoint for ``duration_s``, checking link, mode and fence every
        0.1 s; on any error the zero goes out before the error is raised."""
        t_end = self._wait_clock_s() + duration_s
        moving = self._streaming and self._setpoint != _ZERO
        if moving:
            self._setpoint_expires = t_end + self.params.setpoint_max_age_s  # held on purpose
        try:
            while (left := t_end - self._wait_clock_s()) > 0:
                if moving:
                    self._check_mode(action)
                    await self._fenced(action, self._setpoint, {"duration_s": duration_s})
                await asyncio.sleep(min(0.1, left))
        except BaseException:
            await self._stop_stream(action)
            raise
        if moving:
            self._setpoint_expires = self._wait_clock_s() + self.params.setpoint_max_age_s

    async def _flying_during(self, action: str, work: Awaitable[T], hold_s: float) -> T:
        """Await ``work`` (a photo) while the current setpoint flies on under the checks of
        :meth:`sleep` (mode and fence every 0.1 s), for at most ``hold_s`` of vehicle time:
        then the watchdog zeroes it (hover) and the work goes on. In-process a photo takes no
        time; a real camera's takes 0.1-1 s, and zeroing the orbit's velocity for each one
        (the plain watchdog) stopped the 48-shot SITL orbit 6 times. On any error (the work's
        or a check's) the stream is stopped before the error is raised."""
        task = asyncio.ensure_future(work)
        moving = self._streaming and self._setpoint != _ZERO
        if moving:
            self._setpoint_expires = self._wait_clock_s() + hold_s
        try:
            while not task.done():
                if moving and self._setpoint != _ZERO:
                    self._check_mode(action)
                    await self._fenced(action, self._setpoint, {"hold_s": hold_s})
                await asyncio.wait({task}, timeout=0.1)
            result = task.result()
        except BaseException:
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
            await self._stop_stream(action)
            raise
        if moving and self._setpoint != _ZERO:
            self._setpoint_expires = self._wait_clock_s() + self.params.setpoint_max_age_s
        return result

    # --- the DJI stick ---------------------------------------------------------------------
    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        """DJI virtual stick: ``pitch`` m/s forward, ``roll`` m/s right, ``yaw`` rad/s clockwise,
        ``throttle`` m/s up, held for ``duration_s`` (vehicle clock); then stop and settle."""
        if duration_s < 0 or not math.isfinite(duration_s):
            raise VehicleError(
                "duration_s must be >= 0", action="send_stick", params={"duration_s": duration_s}
            )
        await self.set_velocity(pitch, -roll, throttle, -yaw)
        await self._fly_on("send_stick", duration_s)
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

"""The MAVLink connection: MAVSDK setup, the telemetry streams, the link check, guarded calls.

Every await on the autopilot has a timeout; failures raise ``VehicleError(action, params)``.
A link counts as lost when no finite position arrived for ``link_timeout_s`` (NaN/inf dropped).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TypeVar

from orbitscan.core.telemetry import Telemetry
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.convert import finite_fields
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.mavlink.telemetry import height_m, speed_m_s, telemetry_from_samples

__all__ = ["MavlinkLink"]

log = logging.getLogger(__name__)

T = TypeVar("T")


class MavlinkLink:
    """One autopilot over MAVSDK: its plugins, the newest telemetry sample of each stream.

    The base of :class:`~orbitscan.vehicles.mavlink.vehicle.MavlinkVehicle`; the offboard, gimbal,
    video and camera parts build on the state kept here.
    """

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        if "://" not in url:
            raise ValueError(
                f"connection URL {url!r}: give e.g. udpin://0.0.0.0:14540, "
                "tcpout://HOST:5760 or serial:///dev/ttyUSB0:57600"
            )
        self.url = url
        self.params = params or MavlinkParams()
        self._mavsdk: Any = None
        self._system: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._telemetry: Any = None
        self._direct: Any = None
        self._tasks: list[asyncio.Task[None]] = []
        self._latest: dict[str, Any] = {}
        self._last_position_wall = -math.inf
        self._t0 = time.monotonic()
        self._offboard_active = False
        self._gimbal = (0.0, 0.0)
        self._closed = False

    # --- connection ------------------------------------------------------------------------
    async def _connect(self) -> None:
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkError
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        p = self.params
        where = {"url": self.url}
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self._mavsdk = Mavsdk(config)
        try:
            await asyncio.wait_for(
                self._mavsdk.add_any_connection(self.url), timeout=p.connect_timeout_s
            )
        except (MavsdkError, TimeoutError) as exc:
            raise VehicleError(
                f"cannot open the link: {exc}", action="connect", params=where
            ) from exc
        system = await self._mavsdk.first_autopilot(timeout_s=p.connect_timeout_s)
        if system is None:
            raise VehicleError(
                f"no autopilot heartbeat within {p.connect_timeout_s} s",
                action="connect",
                params=where,
            )
        self._system = system
        self._action = ActionAsync(system)
        self._offboard = OffboardAsync(system)
        self._telemetry = TelemetryAsync(system)
        self._direct = MavlinkDirectAsync(system)
        self._t0 = time.monotonic()
        tel = self._telemetry
        streams: dict[str, Callable[[], AsyncIterator[Any]]] = {
            "pv": tel.subscribe_position_velocity_ned,
            "position": tel.subscribe_position,
            "attitude": tel.subscribe_attitude_euler,
            "rates": tel.subscribe_attitude_angular_velocity_body,
            "battery": tel.subscribe_battery,
            "armed": tel.subscribe_armed,
            "in_air": tel.subscribe_in_air,
        }
        for name, subscribe in streams.items():
            self._tasks.append(asyncio.create_task(self._follow(name, subscribe)))
        t_end = time.monotonic() + p.connect_timeout_s
        while "pv" not in self._latest or "attitude" not in self._latest:
            if time.monotonic() > t_end:
                raise VehicleError(
                    f"no position/attitude telemetry within {p.connect_timeout_s} s",
                    action="connect",
                    params=where,
                )
            await asyncio.sleep(0.05)

    async def _follow(self, name: str, subscribe: Callable[[], AsyncIterator[Any]]) -> None:
        async for value in subscribe():
            if not finite_fields(name, value):
                continue  # the last good value stays; a NaN position never refreshes the link
            self._latest[name] = value
            if name == "pv":
                self._last_position_wall = time.monotonic()

    def _check_link(self, action: str, params: dict[str, Any] | None = None) -> None:
        if self._closed or self._system is None:
            raise VehicleError("vehicle is closed", action=action, params=params)
        age = time.monotonic() - self._last_position_wall
        if age > self.params.link_timeout_s:
            raise VehicleError(
                f"link lost: no telemetry for {age:.1f} s (limit {self.params.link_timeout_s} s)",
                action=action,
                params={**(params or {}), "url": self.url},
            )

    async def _call(
        self,
        action: str,
        make: Callable[[], Awaitable[T]],
        params: dict[str, Any] | None = None,
        timeout_s: float | None = None,
    ) -> T:
        """Await one MAVSDK call with a timeout; every failure becomes a VehicleError."""
        from mavsdk.asyncio import MavsdkError

        self._check_link(action, params)
        timeout = self.params.command_timeout_s if timeout_s is None else timeout_s
        try:
            return await asyncio.wait_for(make(), timeout=timeout)
        except TimeoutError:
            raise VehicleError(
                f"no answer within {timeout} s", action=action, params=params
            ) from None
        except MavsdkError as exc:
            raise VehicleError(str(exc), action=action, params=params) from exc

    async def _wait_until(
        self, action: str, done: Callable[[], bool], timeout_s: float, what: str
    ) -> None:
        t_end = time.monotonic() + timeout_s
        while not done():
            self._check_link(action)
            if time.monotonic() > t_end:
                raise VehicleError(f"{what} within {timeout_s:.0f} s", action=action)
            await asyncio.sleep(0.05)

    # --- state -----------------------------------------------------------------------------
    def _height_m(self) -> float:
        return height_m(self._latest)

    def _speed_m_s(self) -> float:
        return speed_m_s(self._latest)

    def _armed(self) -> bool:
        return bool(self._latest.get("armed", False))

    async def telemetry(self) -> Telemetry:
        self._check_link("telemetry")
        return telemetry_from_samples(
            self._latest, t_s=time.monotonic() - self._t0, gimbal=self._gimbal
        )

    # --- shutdown ----------------------------------------------------------------------------
    async def _release(self) -> None:
        """Free what a subclass opened beside the link (video readers); runs inside close()."""

    async def close(self) -> None:
        """Disconnect (does not land: call ``land()`` first)."""
        if self._closed:
            return
        self._closed = True
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        self._tasks.clear()
        await self._release()
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

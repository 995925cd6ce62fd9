"""The MAVLink connection: MAVSDK setup, the telemetry streams, the link check, guarded calls.

Every await on the autopilot has a timeout; failures raise ``VehicleError(action, params)``,
a refusal with the autopilot's own reason (its last STATUSTEXT) when it gave one.
A link counts as lost when no finite position arrived for ``link_timeout_s`` (NaN/inf dropped).
Recovery calls (hold, land, the zero setpoint) skip the link check: they are tried even on a
link in doubt, with ``recovery_timeout_s``. No call at all once the flight mode says that the
pilot or the autopilot took over (modes.py).

``udpin://0.0.0.0`` hears any autopilot on the network: with ``MavlinkParams.system_id`` only
the autopilot of that system id is taken. MAVSDK has no MAVLink signing (mavlink/MAVSDK#1060):
with ``MavlinkParams.signing_key`` the link opens a :class:`~.signing.SigningRelay` to the
vehicle's URL and points MAVSDK at the relay's loopback port; what MAVSDK sends goes out
signed, and only what the vehicle signed with the key comes back. The relay ends with close().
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
from orbitscan.vehicles.mavlink.modes import ModeWatch
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.mavlink.signing import SigningRelay
from orbitscan.vehicles.mavlink.telemetry import height_m, speed_m_s, telemetry_from_samples

__all__ = ["LinkLostError", "MavlinkLink"]

log = logging.getLogger(__name__)

T = TypeVar("T")


class LinkLostError(VehicleError):
    """No position telemetry for ``link_timeout_s``: setpoints stopped, the autopilot's own
    failsafe flies; ``link_age_s()`` tells when the link is back."""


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
        self._modes = ModeWatch()
        self._status_texts: list[tuple[float, str]] = []  # (wall time, text), the last few
        self.system_id: int | None = None
        self._relay: SigningRelay | None = None  # with a signing key: MAVSDK's way out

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
            url = self._open_relay() if p.signing_key is not None else self.url
            await asyncio.wait_for(
                self._mavsdk.add_any_connection(url), timeout=p.connect_timeout_s
            )
        except (MavsdkError, TimeoutError, OSError, ValueError) as exc:
            raise VehicleError(
                f"cannot open the link: {exc}", action="connect", params=where
            ) from exc
        try:
            system = await self._pick_autopilot()
        except VehicleError as exc:
            if self._relay is None:
                raise
            said = str(exc).removeprefix("connect: ")
            raise VehicleError(f"{said}; {self._relay.counts().line()}", action="connect",
                               params=where) from exc  # fmt: skip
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
            "mode": tel.subscribe_flight_mode,
            "status_text": tel.subscribe_status_text,
            "gps": tel.subscribe_gps_info,  # the pre-flight checks read these three
            "health": tel.subscribe_health,
            "home": tel.subscribe_home,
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

    def _open_relay(self) -> str:
        """Start the signing relay to the vehicle; MAVSDK's URL (loopback)."""
        assert self.params.signing_key is not None
        self._relay = SigningRelay(self.url, self.params.signing_key).start()
        return self._relay.mavsdk_url

    async def _pick_autopilot(self) -> Any:
        """The autopilot of ``params.system_id`` (or the first one heard when it is None)."""
        p = self.params
        where = {"url": self.url, "system_id": p.system_id}
        if p.system_id is None:
            system = await self._mavsdk.first_autopilot(timeout_s=p.connect_timeout_s)
            if system is None:
                raise VehicleError(
                    f"no autopilot heartbeat within {p.connect_timeout_s} s",
                    action="connect",
                    params=where,
                )
            self.system_id = int(await system.get_system_id())
            log.warning(
                "took the first autopilot heard (system id %d); give its system id to check it",
                self.system_id,
            )
            return system
        heard: set[int] = set()
        t_end = time.monotonic() + p.connect_timeout_s
        while time.monotonic() < t_end:
            for system in await self._mavsdk.get_systems():
                if not await system.has_autopilot():
                    continue
                sysid = int(await system.get_system_id())
                if sysid == p.system_id:
                    self.system_id = sysid
                    return system
                heard.add(sysid)
            await asyncio.sleep(0.1)
        others = f"; heard system id(s) {sorted(heard)}" if heard else "; heard none"
        raise VehicleError(
            f"no autopilot with system id {p.system_id} within {p.connect_timeout_s} s{others}",
            action="connect",
            params=where,
        )

    async def _follow(self, name: str, subscribe: Callable[[], AsyncIterator[Any]]) -> None:
        async for value in subscribe():
            if not finite_fields(name, value):
                continue  # the last good value stays; a NaN position never refreshes the link
            if name == "mode":
                self._on_mode(str(getattr(value, "name", value)))
            elif name == "status_text":
                self._status_texts = [
                    *self._status_texts[-9:],
                    (time.monotonic(), str(getattr(value, "text", value))),
                ]
            self._latest[name] = value
            if name == "pv":
                self._last_position_wall = time.monotonic()

    def _on_mode(self, mode: str) -> None:
        if self._modes.observe(mode, armed=self._armed()) is not None:
            log.error("%s", self._modes.message())
            self._on_take_over()

    def _on_take_over(self) -> None:
        """Called once when someone else took over (the offboard part zeroes its setpoint)."""

    def _autopilot_reason(self, since_wall: float) -> str:
        """The autopilot's STATUSTEXTs since ``since_wall`` (its reason for a refusal), or ''."""
        texts = [t for wall, t in self._status_texts if wall >= since_wall - 0.5]
        return "; ".join(dict.fromkeys(texts))

    async def _learn_autopilot(self) -> None:
        """Tell the mode watch which autopilot flies (known some time after the connection)."""
        if self._system is None:
            return
        with contextlib.suppress(Exception):
            kind = str((await self._system.autopilot_type()).name).lower()
            if kind in ("px4", "ardupilot"):
                self._modes.autopilot = kind

    def _check_mode(self, action: str, params: dict[str, Any] | None = None) -> None:
        if self._modes.taken_over is not None:
            raise VehicleError(self._modes.message(), action=action, params=params)

    def link_age_s(self) -> float:
        """Wall seconds since the last finite position telemetry (inf before the first)."""
        return time.monotonic() - self._last_position_wall

    def _check_link(self, action: str, params: dict[str, Any] | None = None) -> None:
        if self._closed or self._system is None:
            raise VehicleError("vehicle is closed", action=action, params=params)
        age = self.link_age_s()
        if age > self.params.link_timeout_s:
            raise LinkLostError(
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
        *,
        recovery: bool = False,
    ) -> T:
        """Await one MAVSDK call with a timeout; every failure becomes a VehicleError.

        ``recovery`` (hold, land, stopping offboard): tried on a stale link too, within
        ``recovery_timeout_s``. Never once someone else took over the flight mode.
        """
        from mavsdk.asyncio import MavsdkError

        if self._closed or self._system is None:
            raise VehicleError("vehicle is closed", action=action, params=params)
        self._check_mode(action, params)
        if recovery:
            timeout = self.params.recovery_timeout_s if timeout_s is None else timeout_s
        else:
            self._check_link(action, params)
            timeout = self.params.command_timeout_s if timeout_s is None else timeout_s
        wall0 = time.monotonic()
        try:
            return await asyncio.wait_for(make(), timeout=timeout)
        except TimeoutError:
            raise VehicleError(
                f"no answer within {timeout} s", action=action, params=params
            ) from None
        except MavsdkError as exc:
            await asyncio.sleep(0.2)  # the autopilot's STATUSTEXT follows its refusal
            reason = self._autopilot_reason(wall0)
            said = f"; the autopilot says: {reason}" if reason else ""
            raise VehicleError(
                f"refused: {_one_line(str(exc))}{said}", action=action, params=params
            ) from exc

    async def _wait_until(
        self, action: str, done: Callable[[], bool], timeout_s: float, what: str
    ) -> None:
        t_end = time.monotonic() + timeout_s
        while not done():
            self._check_link(action)
            self._check_mode(action)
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

    # --- the clock ---------------------------------------------------------------------------
    def _clock_s(self) -> float:
        """The time of the newest state, s: here the wall clock since the connection; the
        video part (video.py) puts it on the vehicle's boot clock once it hears it."""
        return time.monotonic() - self._t0

    def _wait_clock_s(self) -> float:
        """The clock that waits and setpoint ages run on, s (the same as :meth:`_clock_s` here;
        on the boot clock, carried on between samples by the wall clock: video.py)."""
        return self._clock_s()

    async def _flying_during(self, action: str, work: Awaitable[T], hold_s: float) -> T:
        """Await ``work`` (a photo); the offboard part (offboard.py) keeps flying the setpoint
        meanwhile, checked, for at most ``hold_s``."""
        return await work

    async def telemetry(self) -> Telemetry:
        self._check_link("telemetry")
        return telemetry_from_samples(self._latest, t_s=self._clock_s(), gimbal=self._gimbal)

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
        if self._relay is not None:
            self._relay.stop()
            self._relay = None


def _one_line(text: str) -> str:
    return " ".join(text.split())

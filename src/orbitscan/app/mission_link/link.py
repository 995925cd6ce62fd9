"""The ground station side of the mission verbs, over MAVSDK: connect, upload a .plan with
MissionRaw (MAVSDK's own QGroundControl importer), arm and start, read the progress, download
what the vehicle holds. Every await has a timeout; a refusal is a VehicleError with MAVSDK's
result and the autopilot's STATUSTEXT when it sent one."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Awaitable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from orbitscan.app.mission_link.plan_file import PlanFile, write_plan_items
from orbitscan.vehicles.base import VehicleError

__all__ = ["MissionLink", "MissionStatus", "check_url"]

T = TypeVar("T")
URL_SCHEMES = ("udpin://", "udpout://", "udp://", "tcpin://", "tcpout://", "tcp://", "serial://")
MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA = 12, 3


def check_url(url: str) -> str:
    """A MAVSDK connection URL (udpin://HOST:PORT, tcp://..., serial://...), else ValueError."""
    if not url.startswith(URL_SCHEMES) or len(url) > 300:
        raise ValueError(
            f"--connect {url[:80]!r} is not a MAVLink connection URL; accepted: "
            "udpin://0.0.0.0:14540, udpout://HOST:PORT, tcpout://HOST:PORT, serial:///dev/ttyX:57600"
        )
    return url


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionStatus:
    """One look at the vehicle: mission progress (items done of total), mode, position (WGS84,
    height above home in metres), battery (fraction 0..1, NaN unknown)."""

    current: int
    total: int
    finished: bool
    flight_mode: str
    armed: bool
    in_air: bool
    lat_deg: float
    lon_deg: float
    rel_alt_m: float
    battery: float


class MissionLink:
    """One autopilot over MAVSDK; use ``async with MissionLink(url) as link``."""

    def __init__(
        self, url: str, *, timeout_s: float = 10.0, signing_key: bytes | None = None
    ) -> None:
        self.url = check_url(url)
        self.timeout_s = timeout_s
        self.signing_key = signing_key  # MAVLink 2 signing through a relay (vehicles/mavlink)
        self._relay: Any = None
        self._mavsdk: Any = None
        self.system: Any = None
        self.autopilot = "px4"
        self.statustext = ""  # the autopilot's last STATUSTEXT
        self._tasks: list[asyncio.Task[None]] = []
        self.mission: Any = None  # MAVSDK's MissionRawAsync, made on connect
        self.total = 0  # the mission's length, once known
        self.native_said = ""  # MAVSDK's last warning or error line

    def _hold_native_log(self, level: Any, message: str, file: str | None, line: int) -> bool:
        """MAVSDK's log callback: keeps its last warning or error, prints nothing."""
        if int(level) >= 2:  # mavsdk.LogLevel.WARN
            self.native_said = message.strip()
        return True

    async def __aenter__(self) -> MissionLink:
        from mavsdk import log_subscribe
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        # MAVSDK's own lines ("MAVSDK version: ...", "Connect error: ...") are held, not printed
        # to stderr: its last warning or error goes into the refusal instead
        log_subscribe(self._hold_native_log)
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self._mavsdk = Mavsdk(cfg)
        await self._mavsdk.__aenter__()
        try:
            if self.signing_key is not None:
                from orbitscan.vehicles.mavlink.signing import SigningRelay

                self._relay = SigningRelay(self.url, self.signing_key).start()
            await self._mavsdk.add_any_connection(
                self._relay.mavsdk_url if self._relay else self.url
            )
            self.system = await self._mavsdk.first_autopilot(timeout_s=self.timeout_s)
        except Exception as exc:
            await self.close()
            raise ValueError(f"--connect {self.url}: {exc}") from None
        if self.system is None:
            await self.close()
            raise ValueError(
                f"no autopilot answered on {self.url} within {self.timeout_s:g} s; check the "
                "URL and that the vehicle (or `orbitscan sitl`) sends to this port"
                + (f" (MAVSDK: {self.native_said})" if self.native_said else "")
            )
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

        # one MissionRaw for the whole session: MAVSDK keeps the mission's length in it
        self.mission = MissionRawAsync(self.system)
        with contextlib.suppress(Exception):
            kind = str(await self.system.autopilot_type()).lower()
            self.autopilot = "ardupilot" if "ardupilot" in kind else "px4"
        self._tasks.append(asyncio.create_task(self._follow_statustext()))
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        self._tasks.clear()
        if self._mavsdk is not None:
            mavsdk, self._mavsdk = self._mavsdk, None
            await mavsdk.__aexit__(None, None, None)
        if self._relay is not None:
            self._relay.stop()
            self._relay = None

    async def _follow_statustext(self) -> None:
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        with contextlib.suppress(Exception):
            async for text in TelemetryAsync(self.system).subscribe_status_text():
                self.statustext = str(text.text)

    async def _call(self, what: str, aw: Awaitable[T], timeout_s: float | None = None) -> T:
        """``aw`` within the timeout; MAVSDK's error (and the autopilot's reason) as a
        VehicleError."""
        try:
            return await asyncio.wait_for(aw, timeout_s or self.timeout_s)
        except TimeoutError:
            raise VehicleError(f"no answer within {timeout_s or self.timeout_s:g} s",
                               action=what) from None  # fmt: skip
        except Exception as exc:  # MAVSDK's ActionError, MissionRawError, ...
            await asyncio.sleep(0.3)  # the STATUSTEXT with the reason follows the ack
            why = f" (autopilot: {self.statustext})" if self.statustext else ""
            raise VehicleError(f"{exc}{why}", action=what) from None

    # --- the verbs ---------------------------------------------------------------------
    async def upload(self, plan: PlanFile) -> int:
        """Upload the .plan's mission (MAVSDK's QGroundControl importer); returns the number of
        MAVLink items sent."""
        mission = self.mission
        data = await self._call(
            "import", mission.import_qgroundcontrol_mission(str(plan.path.resolve()))
        )
        items = list(data.mission_items)
        if not items:
            raise ValueError(f"{plan.path}: MAVSDK found no mission items in it")
        await self._call("upload mission", mission.upload_mission(items), 30.0)
        return len(items)

    async def start(self) -> None:
        """Arm and start the mission (the mission flies its own take-off)."""
        from mavsdk.asyncio.plugins.action import ActionAsync

        await self._call("arm", ActionAsync(self.system).arm())
        await self._call("start mission", self.mission.start_mission())

    async def download(self, path: Path) -> int:
        """Write the vehicle's mission to ``path`` (.plan); returns the number of items."""
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        items = await self._call("download mission", self.mission.download_mission(), 30.0)
        home = None
        with contextlib.suppress(Exception):
            h = await asyncio.wait_for(TelemetryAsync(self.system).home(), 3.0)
            if math.isfinite(h.latitude_deg):
                home = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)
        firmware = MAV_AUTOPILOT_ARDUPILOTMEGA if self.autopilot == "ardupilot" else (
            MAV_AUTOPILOT_PX4
        )  # fmt: skip
        write_plan_items(path, list(items), home=home, firmware=firmware)
        return len(items)

    async def learn_total(self) -> None:
        """MAVSDK knows a mission's length only from an upload or download in this session:
        download the vehicle's mission once when it does not."""
        progress = await self._call(
            "mission progress", _first(self.mission.subscribe_mission_progress())
        )
        if int(progress.total) == 0:
            await self._call("download mission", self.mission.download_mission(), 30.0)

    async def status(self) -> MissionStatus:
        """One look at the vehicle's mission progress, mode and position."""
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        tel, mission = TelemetryAsync(self.system), self.mission
        await self.learn_total()
        progress = await self._call("progress", _first(mission.subscribe_mission_progress()))
        total = int(progress.total) or self.total
        armed = bool(await self._call("armed", tel.armed()))
        # MAVSDK counts an item as done only in the session that saw it: a disarmed vehicle
        # at the last item has finished too
        current = int(progress.current)
        done = 0 < total <= current or (not armed and 0 < total - 1 <= current)
        pos = await self._call("position", _first(tel.subscribe_position()))
        battery = math.nan
        with contextlib.suppress(Exception):
            b = await asyncio.wait_for(_first(tel.subscribe_battery()), 2.0)
            battery = float(b.remaining_percent) / 100.0
        return MissionStatus(
            current=total if done else current,
            total=total,
            finished=done or bool(await self._call("finished", mission.is_mission_finished())),
            flight_mode=str(await self._call("flight mode", tel.flight_mode())).split(".")[-1],
            armed=armed,
            in_air=bool(await self._call("in air", tel.in_air())),
            lat_deg=float(pos.latitude_deg),
            lon_deg=float(pos.longitude_deg),
            rel_alt_m=float(pos.relative_altitude_m),
            battery=battery,
        )


async def _first(agen: Any) -> Any:
    async for value in agen:
        return value
    raise VehicleError("the stream ended", action="subscribe")

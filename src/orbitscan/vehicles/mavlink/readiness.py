"""What a MAVLink autopilot reports before arming: link, GPS, home, battery, its failsafe
parameters, camera and gimbal, as one :class:`~orbitscan.vehicles.base.Readiness`.

The failsafe parameters read are the ones for RC loss, data-link loss and low battery:
PX4 ``NAV_RCL_ACT``, ``NAV_DLL_ACT``, ``COM_LOW_BAT_ACT``; ArduPilot ``FS_THR_ENABLE``,
``FS_GCS_ENABLE``, ``BATT_FS_LOW_ACT``.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from typing import Any

from orbitscan.vehicles.base import Readiness
from orbitscan.vehicles.mavlink.link import MavlinkLink

__all__ = ["FAILSAFE_PARAMS", "MavlinkReadiness"]

FAILSAFE_PARAMS = {
    "px4": ("NAV_RCL_ACT", "NAV_DLL_ACT", "COM_LOW_BAT_ACT"),
    "ardupilot": ("FS_THR_ENABLE", "FS_GCS_ENABLE", "BATT_FS_LOW_ACT"),
}


_READINESS_WAIT_S = 5.0  # GPS, health, home and the autopilot's type after the connection


class MavlinkReadiness(MavlinkLink):
    """``readiness()`` on top of the link's telemetry streams and MAVSDK's Param plugin."""

    async def readiness(self) -> Readiness:
        """The autopilot's pre-flight state (reads its failsafe parameters; a few seconds).

        Waits up to 5 s for the GPS, health and home reports and the
        autopilot's type, which arrive some time after the connection.
        """
        autopilot = "unknown"
        camera = gimbal = None
        t_end = time.monotonic() + _READINESS_WAIT_S
        while time.monotonic() < t_end:
            if self._system is not None:
                with contextlib.suppress(Exception):
                    autopilot = str((await self._system.autopilot_type()).name).lower()
            if autopilot in FAILSAFE_PARAMS and all(
                k in self._latest for k in ("gps", "health", "home")
            ):
                break
            await asyncio.sleep(0.1)
        if self._system is not None:  # each optional: a reading not given stays None
            with contextlib.suppress(Exception):
                camera = bool(await self._system.has_camera())
            with contextlib.suppress(Exception):
                gimbal = bool(await self._system.has_gimbal())
        # stronger than a heartbeat: the camera answers CAMERA_INFORMATION, the gimbal has sent
        # its attitude (camera.py and gimbal.py, when this vehicle has them)
        camera_info = getattr(self, "camera_info", None)
        if camera and camera_info is not None:
            with contextlib.suppress(Exception):
                camera = await camera_info() is not None
        if getattr(self, "gimbal_statuses", 0) > 0:
            gimbal = True
        if self.params.stills_from_video and self.params.video_url is not None:
            camera = True
        gps = self._latest.get("gps")
        health = self._latest.get("health")
        battery = self._latest.get("battery")
        frac = None
        if battery is not None and math.isfinite(battery.remaining_percent):
            frac = float(battery.remaining_percent) / 100.0
        names = FAILSAFE_PARAMS.get(autopilot, FAILSAFE_PARAMS["px4"])
        home_set: bool | None = None  # a HOME_POSITION heard, or the health flag
        if "home" in self._latest:
            home_set = True
        elif health is not None:
            home_set = bool(health.is_home_position_ok)
        heard: list[int] = []
        if self._mavsdk is not None:
            with contextlib.suppress(Exception):
                for system in await self._mavsdk.get_systems():
                    if await system.has_autopilot():
                        heard.append(int(await system.get_system_id()))
        return Readiness(
            link_age_s=time.monotonic() - self._last_position_wall,
            autopilot=autopilot,
            system_id=self.system_id,
            system_id_checked=self.params.system_id is not None,
            autopilots_heard=tuple(sorted(heard)),
            gps_fix=str(gps.fix_type.name) if gps is not None else None,
            satellites=int(gps.num_satellites) if gps is not None else None,
            home_set=home_set,
            battery_frac=frac,
            failsafe_params={name: await self._read_param(name) for name in names},
            camera=camera,
            gimbal=gimbal,
            armed=self._armed(),
            in_air=bool(self._latest.get("in_air", False)),
        )

    async def _read_param(self, name: str) -> float | None:
        """A parameter's value (integer or float), None when the autopilot does not answer."""
        from mavsdk.asyncio.plugins.param import ParamAsync

        if self._system is None:
            return None
        param = ParamAsync(self._system)
        for get in (param.get_param_int, param.get_param_float):
            try:
                value: Any = await asyncio.wait_for(
                    get(name), timeout=self.params.command_timeout_s
                )
            except Exception:  # wrong type, unknown name, no answer: try the other, then None
                continue
            return float(value)
        return None

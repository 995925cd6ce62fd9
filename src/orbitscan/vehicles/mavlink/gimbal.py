"""The gimbal over MAVLink (gimbal protocol v2): pitch/yaw through the gimbal manager, the real
attitude read back from the gimbal device.

- command: COMMAND_LONG MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW to the autopilot (the gimbal manager),
  through MAVSDK's MavlinkDirect plugin; yaw relative to the vehicle, clockwise in MAVLink.
- feedback: every GIMBAL_DEVICE_ATTITUDE_STATUS of the system is kept (its quaternion as pitch
  and vehicle-relative yaw, on the autopilot's boot clock) in a history; ``Telemetry``'s gimbal
  angles are the newest *measured* ones, a frame's or a photo's those at its capture instant.
  ``set_gimbal`` returns once the measured angles are within ``GimbalTiming.tolerance_rad`` of
  the command (or after ``settle_timeout_s``, reported in the log).
- a gimbal that sends no attitude status: the commanded angles stand in, after waiting
  ``MavlinkParams.gimbal_settle_s``, as before.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from dataclasses import dataclass

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.history import Series
from orbitscan.vehicles.mavlink.link import MavlinkLink
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["GimbalTiming", "MavlinkGimbal", "gimbal_angles_from_quaternion"]

log = logging.getLogger(__name__)

_DO_GIMBAL_MANAGER_PITCHYAW = 1000
_FLAGS_YAW_LOCK = 16  # GIMBAL_DEVICE_FLAGS_YAW_LOCK: yaw in the earth frame (older devices)
_FLAGS_YAW_IN_VEHICLE_FRAME = 32
_FLAGS_YAW_IN_EARTH_FRAME = 64


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalTiming:
    """When a gimbal command counts as done."""

    tolerance_rad: float = math.radians(0.5)  # measured within this of the command
    settle_timeout_s: float = 5.0  # at most this long (then the measured angles stand)
    feedback_wait_s: float = 1.0  # no status within this after the command: no feedback

    def __post_init__(self) -> None:
        for name in ("tolerance_rad", "settle_timeout_s", "feedback_wait_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"GimbalTiming.{name} must be a finite number > 0, got {value!r}")


def gimbal_angles_from_quaternion(
    q: tuple[float, float, float, float], flags: int, vehicle_heading_rad: float
) -> tuple[float, float]:
    """A GIMBAL_DEVICE_ATTITUDE_STATUS quaternion (w, x, y, z; FRD) -> (pitch, yaw) in orbitscan's
    signs: pitch rad, negative looking down; yaw rad counter-clockwise relative to the vehicle.

    The quaternion's yaw is relative to the vehicle when the flags say so
    (``YAW_IN_VEHICLE_FRAME``, or an older device without ``YAW_LOCK``), else relative to north,
    and then the vehicle's heading (rad clockwise from north) is taken off.

    >>> half = math.radians(-30.0) / 2  # pitched 30 deg down, yaw 0
    >>> p, y = gimbal_angles_from_quaternion((math.cos(half), 0.0, math.sin(half), 0.0), 32, 1.0)
    >>> round(math.degrees(p), 6), round(math.degrees(y), 6)
    (-30.0, 0.0)
    """
    w, x, y, z = (float(v) for v in q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0:
        raise ValueError("gimbal quaternion is zero")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw_cw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    in_vehicle = bool(flags & _FLAGS_YAW_IN_VEHICLE_FRAME) or not (
        flags & (_FLAGS_YAW_IN_EARTH_FRAME | _FLAGS_YAW_LOCK)
    )
    if not in_vehicle:
        yaw_cw -= vehicle_heading_rad
    return pitch, 0.0 - math.remainder(yaw_cw, 2.0 * math.pi)  # 0.0 - : never -0.0


class MavlinkGimbal(MavlinkLink):
    """The gimbal manager's pitch/yaw command and the device's measured attitude."""

    gimbal_timing = GimbalTiming()

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        super().__init__(url, params)
        self._gimbal_history = Series(angles=(1,), maxlen=6000)  # pitch, yaw (rad, ours)
        self._gimbal_measured = False  # a GIMBAL_DEVICE_ATTITUDE_STATUS has arrived
        self.gimbal_statuses = 0

    async def _connect(self) -> None:
        await super()._connect()
        self._tasks.append(asyncio.create_task(self._record_gimbal()))

    async def _record_gimbal(self) -> None:
        async for m in self._direct.subscribe_message("GIMBAL_DEVICE_ATTITUDE_STATUS"):
            try:
                f = json.loads(m.fields_json)
                att = self._latest.get("attitude")
                heading = math.radians(float(att.yaw_deg)) if att is not None else 0.0
                pitch, yaw = gimbal_angles_from_quaternion(
                    tuple(f["q"]), int(f.get("flags", 0)), heading
                )
                boot_s = float(f["time_boot_ms"]) / 1000.0
            except (KeyError, TypeError, ValueError):
                continue  # a malformed status is skipped
            if not (math.isfinite(pitch) and math.isfinite(yaw)):
                continue
            self._gimbal_history.add(boot_s, [pitch, yaw])
            self._gimbal = (pitch, yaw)  # Telemetry's gimbal angles: the measured ones
            self._gimbal_measured = True
            self.gimbal_statuses += 1

    def _gimbal_at(self, boot_s: float) -> tuple[float, float] | None:
        """The measured gimbal (pitch, yaw) at ``boot_s`` on the vehicle's clock, if known."""
        v = self._gimbal_history.at(boot_s)
        if v is None:
            return None
        return float(v[0]), math.remainder(float(v[1]), 2.0 * math.pi)

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        params = {"pitch_rad": pitch_rad, "yaw_rad": yaw_rad}
        if not (math.isfinite(pitch_rad) and math.isfinite(yaw_rad)):
            raise VehicleError("angles must be finite", action="set_gimbal", params=params)
        sysid = await self._system.get_system_id()
        fields = {
            "target_system": sysid,
            "target_component": 1,
            "command": _DO_GIMBAL_MANAGER_PITCHYAW,
            "confirmation": 0,
            "param1": math.degrees(pitch_rad),  # pitch, negative down
            "param2": -math.degrees(yaw_rad),  # MAVLink yaw is clockwise, vehicle-relative
            "param3": 0.0,  # pitch rate: no feed-forward
            "param4": 0.0,  # yaw rate: no feed-forward
            "param5": 0.0,  # flags: yaw follows the vehicle
            "param6": 0.0,
            "param7": 0.0,  # all gimbal devices
        }
        cmd = MavlinkMessage(
            message_name="COMMAND_LONG",
            target_system_id=sysid,
            target_component_id=1,
            fields_json=json.dumps(fields),
        )
        direct = self._direct
        ack = await self._call("set_gimbal", lambda: direct.send_command(cmd), params)
        result = json.loads(ack.fields_json or "{}").get("result")
        if result != 0:
            raise VehicleError(
                f"gimbal command not accepted (MAV_RESULT {result})",
                action="set_gimbal",
                params=params,
            )
        await self._gimbal_settle(float(pitch_rad), float(yaw_rad))

    async def _gimbal_settle(self, pitch: float, yaw: float) -> None:
        """Wait until the measured angles reach the command; without feedback, a fixed wait."""
        gt = self.gimbal_timing
        t0 = time.monotonic()
        seen = self.gimbal_statuses
        while time.monotonic() - t0 < gt.feedback_wait_s and self.gimbal_statuses == seen:
            await asyncio.sleep(0.02)
        if self.gimbal_statuses == seen:  # no feedback: the command stands in
            if self._gimbal_measured:
                log.warning("gimbal: no attitude status for %.1f s", gt.feedback_wait_s)
            self._gimbal = (pitch, yaw)
            await asyncio.sleep(max(self.params.gimbal_settle_s - gt.feedback_wait_s, 0.0))
            return

        def off() -> float:
            p, y = self._gimbal
            return max(abs(p - pitch), abs(math.remainder(y - yaw, 2.0 * math.pi)))

        while off() > gt.tolerance_rad:
            self._check_link("set_gimbal")
            if time.monotonic() - t0 > gt.settle_timeout_s:
                log.warning(
                    "gimbal: %.2f deg off the command after %.1f s",
                    math.degrees(off()),
                    gt.settle_timeout_s,
                )
                return
            await asyncio.sleep(0.02)

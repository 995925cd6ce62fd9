"""Gimbal control over MAVLink: COMMAND_LONG MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW.

Sent through MAVSDK's MavlinkDirect plugin (gimbal yaw relative to the vehicle, clockwise in
MAVLink). ``Telemetry.gimbal_pitch``/``gimbal_yaw`` are the last *commanded* angles.
"""

from __future__ import annotations

import asyncio
import json
import math

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.link import MavlinkLink

__all__ = ["MavlinkGimbal"]

_DO_GIMBAL_MANAGER_PITCHYAW = 1000


class MavlinkGimbal(MavlinkLink):
    """The gimbal manager's pitch/yaw command on top of the link."""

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
            "param3": 0.0,
            "param4": 0.0,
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
        self._gimbal = (float(pitch_rad), float(yaw_rad))
        await asyncio.sleep(self.params.gimbal_settle_s)

"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED velocity setpoints in a body frame
(forward, right, down, clockwise yaw rate) or in the local NED frame, kept in the heading frame
(FLU, counter-clockwise) for the offboard mode to give the drone."""

from __future__ import annotations

import logging
import math
from typing import Any

from orbitscan.sitl.checks import in_range, refuse
from orbitscan.sitl.px4 import IGNORE_VX, IGNORE_VY, IGNORE_VZ, IGNORE_YAW_RATE, mav
from orbitscan.sitl.state import Px4State

__all__ = ["handle_position_target"]

log = logging.getLogger(__name__)

_IGNORE_VELOCITY = IGNORE_VX | IGNORE_VY | IGNORE_VZ
MAX_SPEED_M_S = 50.0  # larger velocity setpoints are refused
MAX_YAW_RATE = 2 * math.pi  # rad/s


def handle_position_target(st: Px4State, m: Any) -> None:
    mask = int(m.type_mask)
    if mask & _IGNORE_VELOCITY == _IGNORE_VELOCITY:
        log.warning("SITL: only velocity setpoints are supported (type_mask %d)", mask)
        return
    vx, vy, vz = (float(m.vx), float(m.vy), float(m.vz))
    yaw_rate = 0.0 if mask & IGNORE_YAW_RATE else float(m.yaw_rate)
    if not all(in_range(v, -MAX_SPEED_M_S, MAX_SPEED_M_S) for v in (vx, vy, vz)):
        refuse(
            "SET_POSITION_TARGET_LOCAL_NED",
            f"velocity ({vx}, {vy}, {vz}) m/s is not finite within +-{MAX_SPEED_M_S:g} m/s",
        )
        return
    if not in_range(yaw_rate, -MAX_YAW_RATE, MAX_YAW_RATE):
        refuse(
            "SET_POSITION_TARGET_LOCAL_NED",
            f"yaw rate {yaw_rate} rad/s is not finite within +-{MAX_YAW_RATE:.2f} rad/s",
        )
        return
    frame = int(m.coordinate_frame)
    if frame in (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED):
        fwd, right = vx, vy  # PX4 rotates body velocities by the heading only
    elif frame in (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED):
        north, east = vx, vy
        h = math.pi / 2 - st.q.yaw_estimate  # heading, rad clockwise from north
        fwd = math.cos(h) * north + math.sin(h) * east
        right = -math.sin(h) * north + math.cos(h) * east
    else:
        log.warning("SITL: unsupported setpoint frame %d", frame)
        return
    st.setpoint = (fwd, -right, -vz, -yaw_rate)
    st.setpoint_t = st.t

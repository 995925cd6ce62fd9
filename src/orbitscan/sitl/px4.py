"""PX4's side of MAVLink as the SITL speaks it: modes and their ``custom_mode``, the streamed
messages and their default periods, sensor health bits, setpoint mask bits, mission frames."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

__all__ = [
    "DEFAULT_PERIODS_S",
    "GLOBAL_FRAMES",
    "MODE_NAMES",
    "PX4_MODES",
    "SENSORS",
    "mav",
    "px4_custom_mode",
]

mav: Any = mavlink2

# PX4 main modes and AUTO sub-modes (custom_mode = main << 16 | sub << 24).
MANUAL, ALTCTL, POSCTL, AUTO, OFFBOARD = 1, 2, 3, 4, 6
TAKEOFF, LOITER, MISSION, RTL, LAND = 2, 3, 4, 5, 6
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (MANUAL, 0),
    "ALTCTL": (ALTCTL, 0),
    "POSCTL": (POSCTL, 0),
    "TAKEOFF": (AUTO, TAKEOFF),
    "HOLD": (AUTO, LOITER),
    "MISSION": (AUTO, MISSION),
    "RTL": (AUTO, RTL),
    "LAND": (AUTO, LAND),
    "OFFBOARD": (OFFBOARD, 0),
}
MODE_NAMES = {v: k for k, v in PX4_MODES.items()}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's HEARTBEAT ``custom_mode`` for a main mode and sub-mode.

    >>> px4_custom_mode(*PX4_MODES["OFFBOARD"])
    393216
    """
    return (main << 16) | (sub << 24)


SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)

# Streamed messages and their default periods (s).
DEFAULT_PERIODS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.05,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
}

# Mission item frames with a latitude/longitude: altitude above sea level or above home.
GLOBAL_FRAMES = {
    0: "amsl",
    5: "amsl",
    3: "relative",
    6: "relative",
    10: "relative",
    11: "relative",
}

# SET_POSITION_TARGET_LOCAL_NED type_mask bits.
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_YAW_RATE = 2048

"""Hostile values over MAVLink: the SITL refuses them (ack DENIED / MISSION_INVALID_*, a
log line) and keeps serving; the MAVLink backend's telemetry keeps the last good values."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink import mavutil
from sitl_helpers import GCS_COMP, GCS_SYS, free_udp_port, wait_msg

from orbitscan.sitl import Sitl, SitlParams

mav = mavutil.mavlink
NAN, INF = math.nan, math.inf


def command(conn: Any, cmd: int, *params: float) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return int(wait_msg(conn, "COMMAND_ACK", lambda m: m.command == cmd).result)


@pytest.fixture(scope="module")
def hostile() -> Iterator[tuple[Sitl, Any]]:
    port = free_udp_port()
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP
    )
    sitl = Sitl(params=SitlParams(port=port)).start()
    try:
        wait_msg(conn, "HEARTBEAT")
        yield sitl, conn
    finally:
        sitl.stop()
        conn.close()


def still_serving(conn: Any) -> None:
    wait_msg(conn, "HEARTBEAT")
    assert command(conn, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0


@pytest.mark.parametrize(
    "v", [(NAN, 0, 0, 0), (INF, 0, 0, 0), (0, 0, 1e3, 0), (0, 0, 0, NAN), (0, 0, 0, 1e6)]
)
def test_hostile_setpoint_is_ignored(hostile: tuple[Sitl, Any], v: tuple[float, ...]) -> None:
    sitl, conn = hostile
    assert sitl._endpoint is not None
    st = sitl._endpoint.state
    before = (st.setpoint, st.setpoint_t)
    mask = 0b0000_0101_1100_0111
    conn.mav.set_position_target_local_ned_send(
        0, 1, 1, mav.MAV_FRAME_BODY_NED, mask, 0, 0, 0, v[0], v[1], v[2], 0, 0, 0, 0, v[3]
    )
    still_serving(conn)
    assert (st.setpoint, st.setpoint_t) == before


@pytest.mark.parametrize(
    ("cmd", "params"),
    [
        (mav.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,)),
        (mav.MAV_CMD_COMPONENT_ARM_DISARM, (INF,)),
        (mav.MAV_CMD_DO_SET_MODE, (1, NAN, 0)),
        (mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, (INF, 0)),  # NaN = keep the axis (spec)
        (mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, (-1e9, 0)),
        (mav.MAV_CMD_SET_MESSAGE_INTERVAL, (NAN, 1e5)),
        (mav.MAV_CMD_REQUEST_MESSAGE, (INF,)),
        (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1e9)),
        (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, INF)),
    ],
)
def test_hostile_command_is_denied(
    hostile: tuple[Sitl, Any], cmd: int, params: tuple[float, ...]
) -> None:
    _sitl, conn = hostile
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    assert command(conn, cmd, *params) == mav.MAV_RESULT_DENIED
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mav.MAV_RESULT_ACCEPTED
    still_serving(conn)


def upload_one(conn: Any, x: int, y: int, z: float, cmd: int, *p: float) -> int:
    conn.mav.mission_count_send(1, 1, 1, 0)
    wait_msg(conn, "MISSION_REQUEST_INT")
    pp = list(p) + [0.0] * (4 - len(p))
    conn.mav.mission_item_int_send(
        1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, *pp, x, y, z, 0
    )
    return int(wait_msg(conn, "MISSION_ACK").type)


@pytest.mark.parametrize(
    ("item", "code"),
    [
        ((473977420, 85455940, NAN, mav.MAV_CMD_NAV_WAYPOINT), "PARAM7"),
        ((473977420, 85455940, 1e9, mav.MAV_CMD_NAV_WAYPOINT), "PARAM7"),
        ((int(95e7), 85455940, 10.0, mav.MAV_CMD_NAV_WAYPOINT), "PARAM5_X"),
        ((473977420, int(-19e8), 10.0, mav.MAV_CMD_NAV_WAYPOINT), "PARAM6_Y"),
        ((473977420, 85455940, 10.0, mav.MAV_CMD_NAV_WAYPOINT, INF), "PARAM1"),
        ((0, 0, 0.0, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, INF, 0), "PARAM1"),
        ((0, 0, 0.0, mav.MAV_CMD_DO_CHANGE_SPEED, 1, 1e6), "PARAM2"),
    ],
)
def test_hostile_mission_item_is_refused(
    hostile: tuple[Sitl, Any], item: tuple[Any, ...], code: str
) -> None:
    _sitl, conn = hostile
    assert upload_one(conn, *item) == getattr(mav, f"MAV_MISSION_INVALID_{code}")
    still_serving(conn)


def test_float_mission_item_with_nan_is_refused(hostile: tuple[Sitl, Any]) -> None:
    _sitl, conn = hostile
    conn.mav.mission_count_send(1, 1, 1, 0)
    wait_msg(conn, "MISSION_REQUEST_INT")
    conn.mav.mission_item_send(
        1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, 0, NAN, 8.5, 10.0, 0,
    )  # fmt: skip
    assert wait_msg(conn, "MISSION_ACK").type == mav.MAV_MISSION_INVALID_PARAM5_X
    # a valid mission is still accepted afterwards
    assert upload_one(conn, 473977420, 85455940, 10.0, mav.MAV_CMD_NAV_WAYPOINT) == 0
    still_serving(conn)


def test_nan_param_set_is_refused(hostile: tuple[Sitl, Any]) -> None:
    _sitl, conn = hostile
    conn.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
    before = wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", NAN, mav.MAV_PARAM_TYPE_REAL32)
    echo = wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert echo.param_value == before.param_value
    still_serving(conn)

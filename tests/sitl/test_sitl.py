"""The MAVLink SITL on its own, with pymavlink as the ground station (real UDP on loopback)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from sitl_helpers import GCS_COMP, GCS_SYS, free_udp_port, wait_msg

from orbitscan.cli import main
from orbitscan.sitl import PX4_MODES, NavParams, Sitl, SitlParams, px4_custom_mode

mav = mavutil.mavlink


def command(conn: Any, cmd: int, *params: float) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    ack = wait_msg(conn, "COMMAND_ACK", lambda m: m.command == cmd)
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)  # to the sender
    return int(ack.result)


def set_mode(conn: Any, name: str) -> int:
    main_mode, sub = PX4_MODES[name]
    return command(conn, mav.MAV_CMD_DO_SET_MODE, 1, main_mode, sub)


def body_velocity(conn: Any, fwd: float, right: float, down: float, yaw_rate: float) -> None:
    mask = 0b0000_0101_1100_0111  # ignore position, acceleration, yaw
    conn.mav.set_position_target_local_ned_send(
        0, 1, 1, mav.MAV_FRAME_BODY_NED, mask, 0, 0, 0, fwd, right, down, 0, 0, 0, 0, yaw_rate
    )


def stream_velocity(conn: Any, duration_s: float, *v: float) -> None:
    t_end = time.monotonic() + duration_s
    while time.monotonic() < t_end:
        body_velocity(conn, *v)
        time.sleep(0.05)


@pytest.fixture(scope="module")
def link() -> Iterator[tuple[Sitl, Any]]:
    port = free_udp_port()
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP
    )
    sitl = Sitl(params=SitlParams(port=port)).start()
    try:
        yield sitl, conn
    finally:
        sitl.stop()
        conn.close()


def test_heartbeat_and_streams(link: tuple[Sitl, Any]) -> None:
    _sitl, conn = link
    hb = wait_msg(conn, "HEARTBEAT")
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == px4_custom_mode(*PX4_MODES["HOLD"])
    status = wait_msg(conn, "SYS_STATUS")
    assert status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    # The shipped default scene starts 4.5 m south of the object, facing north (NED x < 0).
    local = wait_msg(conn, "LOCAL_POSITION_NED")
    glob = wait_msg(conn, "GLOBAL_POSITION_INT")
    assert local.x == pytest.approx(-4.5, abs=0.5) and abs(local.y) < 0.5
    assert glob.lat < 45.4781e7 and abs(glob.relative_alt) < 100  # mm
    assert glob.hdg == pytest.approx(0, abs=300) or glob.hdg > 35700
    home = wait_msg(conn, "HOME_POSITION")
    assert home.x == pytest.approx(local.x, abs=0.1)


def test_params_unsupported_and_offboard_refusal(link: tuple[Sitl, Any]) -> None:
    _sitl, conn = link
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 4.0, mav.MAV_PARAM_TYPE_REAL32)
    echo = wait_msg(conn, "PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert echo.param_value == pytest.approx(4.0)
    assert command(conn, mav.MAV_CMD_DO_PARACHUTE) == mav.MAV_RESULT_UNSUPPORTED
    assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, math.nan) == (
        mav.MAV_RESULT_DENIED  # not armed
    )
    assert set_mode(conn, "OFFBOARD") == mav.MAV_RESULT_DENIED  # no setpoints yet
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 2.5, mav.MAV_PARAM_TYPE_REAL32)
    wait_msg(conn, "PARAM_VALUE", lambda m: m.param_value == pytest.approx(2.5))


def test_flight_offboard_body_velocity_gimbal_rtl(link: tuple[Sitl, Any]) -> None:
    sitl, conn = link
    assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    wait_msg(conn, "HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    nan = math.nan
    assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == 0
    hold = px4_custom_mode(*PX4_MODES["HOLD"])
    wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == hold, timeout_s=15)
    rel = wait_msg(conn, "GLOBAL_POSITION_INT").relative_alt / 1000
    assert rel == pytest.approx(2.5, abs=0.3)  # MIS_TAKEOFF_ALT
    assert wait_msg(conn, "EXTENDED_SYS_STATE").landed_state == mav.MAV_LANDED_STATE_IN_AIR

    # Offboard: 1 m/s forward in the body frame for 2 s moves the drone along its heading.
    p0, yaw0 = sitl.true_position_in_world, sitl.true_yaw
    body_velocity(conn, 0, 0, 0, 0)
    assert set_mode(conn, "OFFBOARD") == mav.MAV_RESULT_ACCEPTED
    stream_velocity(conn, 2.0, 1.0, 0.0, 0.0, 0.0)
    stream_velocity(conn, 1.5, 0.0, 0.0, 0.0, 0.0)
    d = sitl.true_position_in_world - p0
    heading = np.array([math.cos(yaw0), math.sin(yaw0)])
    along = float(d[:2] @ heading)
    across = float(abs(d[0] * heading[1] - d[1] * heading[0]))
    assert 1.5 < along < 3.0 and across < 0.4 and abs(d[2]) < 0.3

    # Positive NED yaw rate = clockwise seen from above = ENU yaw decreases.
    yaw1 = sitl.true_yaw
    stream_velocity(conn, 1.0, 0.0, 0.0, 0.0, math.radians(30))
    stream_velocity(conn, 0.5, 0.0, 0.0, 0.0, 0.0)
    turned_deg = math.degrees((sitl.true_yaw - yaw1 + math.pi) % (2 * math.pi) - math.pi)
    assert -40 < turned_deg < -20

    # Setpoints stop: PX4 falls back to hold after COM_OF_LOSS_T.
    wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == hold, timeout_s=5)

    pitch = command(conn, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -45, 0, 0, 0, 0, 0, 0)
    assert pitch == mav.MAV_RESULT_ACCEPTED
    assert sitl.gimbal_pitch_target == pytest.approx(math.radians(-45))

    # RTL flies back over home and lands; the drone disarms itself on touchdown.
    assert command(conn, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mav.MAV_RESULT_ACCEPTED
    wait_msg(conn, "HEARTBEAT", lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, 20)
    home_err = np.linalg.norm(sitl.true_position_in_world[:2] - p0[:2])
    assert home_err < 0.6 and not sitl.in_air


def test_params_validate() -> None:
    with pytest.raises(ValueError, match="port"):
        SitlParams(port=0)
    with pytest.raises(ValueError, match="tick_s"):
        SitlParams(tick_s=1.0)
    with pytest.raises(ValueError, match="video_size"):
        SitlParams(video_size=(8, 8))
    with pytest.raises(ValueError, match="approach_gain"):
        NavParams(approach_gain=0.0)
    with pytest.raises(ValueError, match="min_takeoff_m < max_takeoff_m"):
        NavParams(min_takeoff_m=10.0, max_takeoff_m=5.0)


def test_cli_sitl_runs_and_stops(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    try:
        assert main(["sitl", "--port", str(port), "--duration", "1.5"]) == 0
        assert wait_msg(conn, "HEARTBEAT", timeout_s=1.0).autopilot == mav.MAV_AUTOPILOT_PX4
    finally:
        conn.close()
    err = capsys.readouterr().err
    assert f"udpin://0.0.0.0:{port}" in err and "stopped after" in err
    assert main(["sitl", "--port", "70000", "--duration", "1"]) == 2
    assert "port must be" in capsys.readouterr().err


def test_mission_upload_download_and_flight_with_mavsdk() -> None:
    """MAVSDK's MissionRaw uploads a mission, reads it back, and the SITL flies it."""
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync

    from orbitscan.core.geodesy import geodetic_from_enu

    port = free_udp_port()
    with Sitl(params=SitlParams(port=port)) as sitl:
        origin = sitl.scene.geodetic_origin
        p0 = sitl.true_position_in_world
        # Away from the object (it stands at the origin, north of the start).
        wps = p0 + np.array([[0.0, -5.0, 0.0], [-4.0, -5.0, 0.0]])
        ll = (geodetic_from_enu(wps, origin)[:, :2] * 1e7).round().astype(int)
        rel, mission_frame, nan = 6, 2, math.nan  # GLOBAL_RELATIVE_ALT_INT, MISSION
        # No take-off item: PX4 climbs to the first waypoint's height, then flies it (the
        # case that stayed at item 0 before).
        items = [
            MissionItem(0, rel, mav.MAV_CMD_NAV_WAYPOINT, 1, 1, 0, 0.5, 0, nan, *ll[0], 3.0, 0),
            MissionItem(1, mission_frame, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 1, -30),
            MissionItem(2, rel, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0.5, 0, nan, *ll[1], 3.0, 0),
            MissionItem(3, rel, mav.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, nan, *ll[1], 0.0, 0),
        ]

        async def fly() -> list[int]:
            cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(cfg) as mavsdk:
                await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
                system = await mavsdk.first_autopilot(timeout_s=10.0)
                assert system is not None
                mission = MissionRawAsync(system)
                await mission.upload_mission(items)
                back = await mission.download_mission()
                assert [(i.command, i.x, i.y) for i in back] == [
                    (i.command, i.x, i.y) for i in items
                ]
                await ActionAsync(system).arm()
                await mission.start_mission()
                seen = []
                async for progress in mission.subscribe_mission_progress():
                    seen.append(progress.current)
                    heights.append(float(sitl.true_position_in_world[2] - p0[2]))
                    if progress.current == progress.total == len(items):
                        break
                for _ in range(30):  # the flag follows the last MISSION_CURRENT
                    if await mission.is_mission_finished():
                        break
                    await asyncio.sleep(0.1)
                assert await mission.is_mission_finished()
                return seen

        heights: list[float] = []
        seen = asyncio.run(asyncio.wait_for(fly(), 60.0))
        assert max(heights) > 2.5  # the first waypoint flown at its height
        assert seen[-1] == len(items) and sorted(set(seen)) == seen[:1] + sorted(set(seen))[1:]
        t_end = time.monotonic() + 10.0
        while sitl.armed and time.monotonic() < t_end:
            time.sleep(0.1)
        assert not sitl.armed and not sitl.in_air
        # Landed where the last waypoint is (within its 0.5 m acceptance radius + drift).
        assert np.linalg.norm(sitl.true_position_in_world[:2] - wps[1, :2]) < 0.8
        assert sitl.gimbal_pitch_target == pytest.approx(math.radians(-30))

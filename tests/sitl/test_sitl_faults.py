"""Faults injected by `orbitscan sitl --fault ...` (run as a subprocess), seen from a pymavlink
ground station: each ends in a defined state with the autopilot's reason."""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from pymavlink import mavutil
from sitl_helpers import GCS_COMP, GCS_SYS, wait_msg
from sitl_process import sitl_process

from orbitscan.sitl import PX4_MODES, px4_custom_mode
from orbitscan.sitl.params import Fault, parse_fault

mav = mavutil.mavlink


def _connect(port: int) -> Any:
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP
    )
    wait_msg(conn, "HEARTBEAT", timeout_s=30)
    return conn


def _command(conn: Any, cmd: int, *params: float) -> tuple[int, str]:
    """The ack's result and the STATUSTEXT that came with it ('' if none)."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    text, t_end = "", time.monotonic() + 5
    while time.monotonic() < t_end:
        m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.2)
        if m is None or m.get_srcComponent() != 1:
            continue
        if m.get_type() == "STATUSTEXT":
            text = m.text
        elif m.command == cmd:
            extra = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.3)
            return int(m.result), text or (extra.text if extra is not None else "")
    raise AssertionError(f"no COMMAND_ACK for {cmd}")


def _gap_s(conn: Any, within_s: float) -> float:
    """The longest silence between two autopilot HEARTBEATs within the next ``within_s``."""
    last, gap, t_end = time.monotonic(), 0.0, time.monotonic() + within_s
    while time.monotonic() < t_end:
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
        if m is not None and m.get_srcComponent() == 1:
            now = time.monotonic()
            gap, last = max(gap, now - last), now
    return gap


def test_px4_offboard_rejected_dropped_links_and_a_mode_change() -> None:
    faults = ("offboard-rejected", "drop-link@3+2", "drop-downlink@6+2.5", "mode-change@10:RTL")
    args = [a for f in faults for a in ("--fault", f)]
    with sitl_process("--autopilot", "px4", *args) as sitl:
        conn = _connect(sitl.port)
        try:
            assert _command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == 0
            t_arm = time.monotonic()
            nan = math.nan
            assert _command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan)[0] == 0
            mask = 0b0000_0101_1100_0111
            conn.mav.set_position_target_local_ned_send(
                0, 1, 1, mav.MAV_FRAME_BODY_NED, mask, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
            main_mode, sub = PX4_MODES["OFFBOARD"]
            result, why = _command(conn, mav.MAV_CMD_DO_SET_MODE, 1, main_mode, sub)
            assert result == mav.MAV_RESULT_DENIED and "Offboard rejected" in why
            # drop-link 3..5 s after arming: no heartbeat for ~2 s, then they come back
            assert _gap_s(conn, 5.5 - (time.monotonic() - t_arm)) > 1.5
            # drop-downlink 6..8.5 s: a gimbal command sent then is done, unseen until after
            time.sleep(max(0.0, 6.5 - (time.monotonic() - t_arm)))
            conn.mav.command_long_send(
                1, 1, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -70, 0, nan, nan, 0, 0, 0
            )
            assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
            att = wait_msg(conn, "GIMBAL_DEVICE_ATTITUDE_STATUS", timeout_s=5, component=154)
            w, x, y, z = att.q
            pitch = math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))))
            assert pitch == pytest.approx(-70, abs=2)
            # mode-change at 10 s: the autopilot returns by itself, lands and disarms
            rtl = px4_custom_mode(*PX4_MODES["RTL"])
            wait_msg(conn, "HEARTBEAT", lambda m: m.custom_mode == rtl, timeout_s=8)
            wait_msg(
                conn,
                "HEARTBEAT",
                lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED,
                timeout_s=20,
            )
        finally:
            conn.close()


def test_ardupilot_arm_denied_with_its_reason() -> None:
    with sitl_process("--autopilot", "ardupilot", "--fault", "arm-denied", "--no-camera") as sitl:
        conn = _connect(sitl.port)
        try:
            result, why = _command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            assert result == mav.MAV_RESULT_FAILED and why.startswith("PreArm:")
            hb = wait_msg(conn, "HEARTBEAT")
            assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
            assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED  # still on the ground
        finally:
            conn.close()


def test_fault_parsing_and_bad_faults() -> None:
    assert parse_fault("drop-link@3") == Fault(kind="drop-link", at_s=3.0, duration_s=5.0)
    assert parse_fault("drop-downlink@1+inf").duration_s == math.inf
    assert parse_fault("mode-change@2:rtl").mode == "RTL"
    for bad in ("drop-link", "drop-link@x", "arm-denied@3", "mode-change@2:FLIP", "explode"):
        with pytest.raises(ValueError):
            parse_fault(bad)

"""COMMAND_LONG and COMMAND_INT: one handler per command, each acking to the sender; any other
command is acked UNSUPPORTED."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.sitl.camera import GIMBAL_MSGS
from orbitscan.sitl.checks import finite_or_none, in_range, refuse
from orbitscan.sitl.dialect import COPTER_MODES
from orbitscan.sitl.mission import set_mission_current
from orbitscan.sitl.modes import request_mode, set_mode
from orbitscan.sitl.px4 import DEFAULT_PERIODS_S, PX4_MODES, mav
from orbitscan.sitl.state import Px4State
from orbitscan.sitl.streams import send, send_version

__all__ = ["handle_command"]

_FORCE_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in the air


def handle_command(st: Px4State, m: Any) -> None:
    """Do one command and ack it (the result goes back to the sender's system and component)."""
    handler = _HANDLERS.get(int(m.command))
    if handler is None:
        _ack(st, m, mav.MAV_RESULT_UNSUPPORTED)
        return
    p = [float(m.param1), float(m.param2), float(m.param3), float(m.param4)]
    p7 = float(m.z if m.get_type() == "COMMAND_INT" else m.param7)
    bad = [i + 1 for i in _NEEDS_FINITE.get(handler, ()) if finite_or_none(p[i]) is None]
    if bad:
        refuse(f"command {int(m.command)}", f"param{bad[0]} = {p[bad[0] - 1]} is not finite")
        _ack(st, m, mav.MAV_RESULT_DENIED)
        return
    handler(st, m, p, p7)


def _ack(st: Px4State, m: Any, result: int) -> None:
    st.conn.mav.command_ack_send(m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())


_NOT_ARMABLE = {COPTER_MODES[k] for k in ("AUTO", "RTL", "LAND", "BRAKE")}


def _arm_disarm(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    q = st.q
    if p[0] >= 0.5:
        reason = _arm_refusal(st)
        if reason is not None:
            st.statustext(reason, mav.MAV_SEVERITY_CRITICAL)
            denied = mav.MAV_RESULT_FAILED if st.ardupilot else mav.MAV_RESULT_DENIED
            return _ack(st, m, denied)
        if not q.armed:
            q.arm()
            st.armed_t = min(st.armed_t, st.t)  # the first arming: fault times count from it
        return _ack(st, m, mav.MAV_RESULT_ACCEPTED)
    if q.in_air and p[1] != _FORCE_DISARM:  # a NaN param2 is no force
        return _ack(st, m, mav.MAV_RESULT_DENIED)
    q.s.armed = False
    q.s.landing = False
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _arm_refusal(st: Px4State) -> str | None:
    """Why arming is refused now (the autopilot's STATUSTEXT), or None."""
    if any(f.kind == "arm-denied" for f in st.p.faults):
        return ("PreArm: " if st.ardupilot else "Arming denied: ") + "fault injected"
    if st.q.s.forced_landing:
        return ("PreArm: " if st.ardupilot else "Arming denied: ") + "battery low"
    if st.ardupilot and st.copter_mode in _NOT_ARMABLE:
        return "Arm: Mode not armable"
    return None


def _takeoff(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    """PX4: to MIS_TAKEOFF_ALT, or to the command's altitude (AMSL) when it gives one.
    ArduPilot: in GUIDED only, to param7 metres above home."""
    q, nav = st.q, st.p.nav
    if st.ardupilot:
        guided = st.copter_mode == COPTER_MODES["GUIDED"]
        if not (q.armed and guided) or q.in_air or q.s.forced_landing:
            return _ack(st, m, mav.MAV_RESULT_FAILED)
        h = p7 if math.isfinite(p7) and p7 > 0 else st.takeoff_default_m()
    elif not q.armed or q.s.forced_landing:
        return _ack(st, m, mav.MAV_RESULT_DENIED)
    else:
        h = st.takeoff_default_m()
        if not math.isnan(p7):  # NaN: unset, the default height (the MAVLink convention)
            h = p7 - (st.origin.alt_m + st.home_in_world[2])
    if not in_range(h, nav.min_takeoff_m, nav.max_takeoff_m):
        refuse(
            "takeoff",
            f"height {h} m is not within [{nav.min_takeoff_m:g}, {nav.max_takeoff_m:g}] m",
        )
        return _ack(st, m, mav.MAV_RESULT_DENIED)
    q.command_takeoff(h)
    st.takeoff_target_m = h
    st.mode = PX4_MODES["TAKEOFF"]
    st.applied = None
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _land(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    request_mode(st, "LAND")
    st.copter_mode = COPTER_MODES["LAND"]
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _return_to_launch(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    result = request_mode(st, "RTL")
    if result == mav.MAV_RESULT_ACCEPTED:
        st.copter_mode = COPTER_MODES["RTL"]
    return _ack(st, m, result)


def _do_set_mode(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    return _ack(st, m, set_mode(st, int(p[0]), int(p[1]), int(p[2])))


def _gimbal(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    """DO_GIMBAL_MANAGER_PITCHYAW (pitch, yaw in param1, 2, flags in param5) or
    DO_MOUNT_CONTROL (param1, 3); NaN leaves that axis as it is (the gimbal protocol v2)."""
    v2 = int(m.command) == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    pitch_deg = p[0]
    yaw_deg = p[1] if v2 else p[2]
    ok = all(math.isnan(v) or in_range(v, -lim, lim)
             for v, lim in ((pitch_deg, 180.0), (yaw_deg, 360.0)))  # fmt: skip
    if not ok:
        refuse(
            "gimbal",
            f"pitch {pitch_deg} / yaw {yaw_deg} deg is not NaN or within "
            "[-180, 180] / [-360, 360] deg",
        )
        return _ack(st, m, mav.MAV_RESULT_DENIED)
    flags = (
        int(finite_or_none(m.param5 if m.get_type() == "COMMAND_LONG" else m.x) or 0) if v2 else 0
    )
    if st.camera is not None:
        st.camera.set_gimbal(st, pitch_deg, yaw_deg, flags)
    elif math.isfinite(pitch_deg):
        st.point_gimbal(pitch_deg, 0.0 if math.isnan(yaw_deg) else yaw_deg)
    st.gimbal_cmd = (pitch_deg, yaw_deg)
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _set_mission_current(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    ok = set_mission_current(st, int(p[0]))
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED)


def _mission_start(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    result = request_mode(st, "MISSION")
    if result == mav.MAV_RESULT_ACCEPTED:
        st.copter_mode = COPTER_MODES["AUTO"]
    return _ack(st, m, result)


def _set_message_interval(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    """A stream's period: < 0 stops it, 0 restores the default, else the interval (us)."""
    msg_id, interval_us = int(p[0]), float(p[1])
    if msg_id not in DEFAULT_PERIODS_S:
        return _ack(st, m, mav.MAV_RESULT_UNSUPPORTED)
    if interval_us < 0:
        st.periods[msg_id] = math.inf
    elif interval_us == 0:
        st.periods[msg_id] = DEFAULT_PERIODS_S[msg_id]
    else:
        st.periods[msg_id] = max(interval_us * 1e-6, st.p.tick_s)
    st.next_due[msg_id] = st.t
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _gimbal_configure(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    if st.camera is None:
        return _ack(st, m, mav.MAV_RESULT_UNSUPPORTED)
    return _ack(st, m, st.camera.configure(st, m))


def _request_message(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    msg_id = int(p[0])
    if st.camera is not None and msg_id in GIMBAL_MSGS:
        _ack(st, m, mav.MAV_RESULT_ACCEPTED)
        return st.camera.send(st, msg_id)
    if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        _ack(st, m, mav.MAV_RESULT_ACCEPTED)
        return send_version(st)
    if msg_id in DEFAULT_PERIODS_S:
        _ack(st, m, mav.MAV_RESULT_ACCEPTED)
        return send(st, msg_id)
    return _ack(st, m, mav.MAV_RESULT_UNSUPPORTED)


def _request_capabilities(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    _ack(st, m, mav.MAV_RESULT_ACCEPTED)
    return send_version(st)


def _roi(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    """DO_SET_ROI_LOCATION (COMMAND_INT: x, y in degE7, z metres AMSL): the nose (and a
    mission's yaw) point at it."""
    if m.get_type() != "COMMAND_INT" or not (
        in_range(m.x * 1e-7, -90, 90) and in_range(m.y * 1e-7, -180, 180)
    ):
        return _ack(st, m, mav.MAV_RESULT_DENIED)
    st.roi_in_world = enu_from_geodetic([[m.x * 1e-7, m.y * 1e-7, p7]], st.origin)[0]
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


def _roi_none(st: Px4State, m: Any, p: list[float], p7: float) -> None:
    st.roi_in_world = None
    return _ack(st, m, mav.MAV_RESULT_ACCEPTED)


_Handler = Callable[[Px4State, Any, list[float], float], None]
_HANDLERS: dict[int, _Handler] = {
    mav.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    mav.MAV_CMD_NAV_TAKEOFF: _takeoff,
    mav.MAV_CMD_NAV_LAND: _land,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: _return_to_launch,
    mav.MAV_CMD_DO_SET_MODE: _do_set_mode,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: _gimbal,
    mav.MAV_CMD_DO_MOUNT_CONTROL: _gimbal,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE: _gimbal_configure,
    mav.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    mav.MAV_CMD_MISSION_START: _mission_start,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    mav.MAV_CMD_REQUEST_MESSAGE: _request_message,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_capabilities,
    mav.MAV_CMD_DO_SET_ROI_LOCATION: _roi,
    mav.MAV_CMD_DO_SET_ROI_NONE: _roi_none,
}

# The params a handler turns into ints or compares: a NaN or an infinity there is denied.
_NEEDS_FINITE: dict[_Handler, tuple[int, ...]] = {
    _arm_disarm: (0,),
    _do_set_mode: (0, 1, 2),
    _set_mission_current: (0,),
    _set_message_interval: (0, 1),
    _request_message: (0,),
}

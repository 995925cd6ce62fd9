"""Missions: the MAVLink mission protocol (upload, download, clear, set current) and flying the
items in AUTO.MISSION, nose along each leg as PX4's default yaw mode does."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angle
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.sitl.checks import finite_or_none, in_range, refuse
from orbitscan.sitl.px4 import GLOBAL_FRAMES, PX4_MODES, mav
from orbitscan.sitl.state import Px4State, body_from_world_xy
from orbitscan.sitl.streams import send

__all__ = ["fly_mission", "handle_mission_message", "set_mission_current"]


# --- the protocol -----------------------------------------------------------------------------
def handle_mission_message(st: Px4State, kind: str, m: Any) -> None:
    """One MISSION_* message from the ground station."""
    mv = st.conn.mav
    src = (m.get_srcSystem(), m.get_srcComponent())
    mtype = int(getattr(m, "mission_type", 0))
    if kind == "MISSION_COUNT":
        st.upload = [None] * int(m.count)
        st.upload_from = src
        st.upload_type = mtype
        if m.count == 0:
            _finish_upload(st, src, mtype)
        else:
            mv.mission_request_int_send(*src, 0, mtype)
    elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and st.upload is not None:
        _receive_item(st, kind, m, src, mtype)
    elif kind == "MISSION_REQUEST_LIST":
        items = st.mission if mtype == mav.MAV_MISSION_TYPE_MISSION else []
        mv.mission_count_send(*src, len(items), mtype)
    elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        _send_item(st, int(m.seq), src, mtype)
    elif kind == "MISSION_CLEAR_ALL":
        if mtype in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL):
            st.mission, st.mission_seq = [], 0
        mv.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED, mtype)
    elif kind == "MISSION_SET_CURRENT":
        set_mission_current(st, int(m.seq))


def _receive_item(st: Px4State, kind: str, m: Any, src: tuple[int, int], mtype: int) -> None:
    assert st.upload is not None
    seq = int(m.seq)
    error = _item_error(kind, m)
    if error is not None:  # the transfer ends, as PX4's does on a bad item
        refuse(f"{kind} {seq}", error[1])
        st.upload = None
        st.conn.mav.mission_ack_send(*src, error[0], mtype)
        return
    if kind == "MISSION_ITEM":  # float lat/lon: convert to the _INT form
        m.x, m.y = round(m.x * 1e7), round(m.y * 1e7)
    if 0 <= seq < len(st.upload):
        st.upload[seq] = m
    missing = [i for i, it in enumerate(st.upload) if it is None]
    if missing:
        st.conn.mav.mission_request_int_send(*src, missing[0], mtype)
    else:
        _finish_upload(st, src, mtype)


MAX_ALT_M = 10_000.0  # |z| of an item (AMSL or relative), metres
MAX_ITEM_SPEED_M_S = 50.0


def _item_error(kind: str, m: Any) -> tuple[int, str] | None:
    """Why an uploaded item is refused (a MAV_MISSION_* code and a reason), or None."""
    cmd = int(m.command)
    params = (m.param1, m.param2, m.param3, m.param4)
    for i, v in enumerate(params):
        if math.isinf(float(v)):
            return getattr(mav, f"MAV_MISSION_INVALID_PARAM{i + 1}"), f"param{i + 1} is {v}"
    used = {mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: (0, 1), mav.MAV_CMD_DO_MOUNT_CONTROL: (0, 2)}
    for i in used.get(cmd, ()):
        if finite_or_none(params[i]) is None:
            return getattr(mav, f"MAV_MISSION_INVALID_PARAM{i + 1}"), f"param{i + 1} is {params[i]}"
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED and float(m.param2) > MAX_ITEM_SPEED_M_S:
        return mav.MAV_MISSION_INVALID_PARAM2, f"speed {m.param2} m/s > {MAX_ITEM_SPEED_M_S:g}"
    scale = 1.0 if kind == "MISSION_ITEM" else 1e-7
    lat, lon = finite_or_none(m.x), finite_or_none(m.y)
    if GLOBAL_FRAMES.get(int(m.frame)) is not None or kind == "MISSION_ITEM":
        if lat is None or not in_range(lat * scale, -90.0, 90.0):
            return mav.MAV_MISSION_INVALID_PARAM5_X, f"latitude {m.x} is not within +-90 deg"
        if lon is None or not in_range(lon * scale, -180.0, 180.0):
            return mav.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {m.y} is not within +-180 deg"
    if not in_range(m.z, -MAX_ALT_M, MAX_ALT_M):
        return mav.MAV_MISSION_INVALID_PARAM7, f"altitude {m.z} m is not within +-{MAX_ALT_M:g}"
    return None


def _send_item(st: Px4State, seq: int, src: tuple[int, int], mtype: int) -> None:
    mv = st.conn.mav
    if mtype != mav.MAV_MISSION_TYPE_MISSION or not 0 <= seq < len(st.mission):
        mv.mission_ack_send(*src, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
        return
    it = st.mission[seq]
    mv.mission_item_int_send(
        *src, seq, it.frame, it.command, int(seq == st.mission_seq), it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, int(it.x), int(it.y), it.z, mtype,
    )  # fmt: skip


def _finish_upload(st: Px4State, src: tuple[int, int], mtype: int) -> None:
    if mtype == mav.MAV_MISSION_TYPE_MISSION:
        st.mission = list(st.upload or [])
        st.mission_seq = 0
        st.item_started = False
    st.upload = None
    st.conn.mav.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED, mtype)
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)


def set_mission_current(st: Px4State, seq: int) -> bool:
    """Jump to item ``seq``; False if there is no such item."""
    if not 0 <= seq < max(len(st.mission), 1):
        return False
    st.mission_seq = seq
    st.item_started = False
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)
    return True


# --- flying it --------------------------------------------------------------------------------
def fly_mission(st: Px4State) -> None:
    """One tick of AUTO.MISSION: work on the current item, move on when it is done."""
    if st.mission_seq >= len(st.mission):
        st.enter_hold()
        return
    item = st.mission[st.mission_seq]
    cmd = int(item.command)
    landing = cmd == mav.MAV_CMD_NAV_LAND and st.item_started
    if not st.q.armed and not landing:
        return  # waits for arming, as PX4 does in AUTO.MISSION on the ground
    first = not st.item_started
    if first:
        st.item_started = True
        st.item_t0 = st.t
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        _fly_takeoff(st, item, first)
    elif cmd in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
        _fly_waypoint(st, item, first)
    elif cmd == mav.MAV_CMD_NAV_LAND:
        if first:
            st.q.command_land()
        if not st.q.armed:
            _item_done(st)
            st.mode = PX4_MODES["HOLD"]
    elif cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        _item_done(st)
        st.mode = PX4_MODES["RTL"]
        st.applied = None
    else:
        _do_item(st, item)
        _item_done(st)


def _fly_takeoff(st: Px4State, item: Any, first: bool) -> None:
    q = st.q
    h = float(item.z) if GLOBAL_FRAMES.get(int(item.frame)) == "relative" else None
    if h is None:
        target = _target_in_world(st, item)
        h = (
            float(item.z) - st.origin.alt_m - st.home_in_world[2]
            if target is not None
            else st.params["MIS_TAKEOFF_ALT"]
        )
    if first:
        q.command_takeoff(max(h, st.p.nav.min_takeoff_m))
    if abs(q.position_estimate[2] - st.home_in_world[2] - h) < st.p.nav.mission_takeoff_done_m:
        _item_done(st)


def _fly_waypoint(st: Px4State, item: Any, first: bool) -> None:
    """NAV_WAYPOINT (hold time, acceptance radius) and NAV_LOITER_TIME."""
    q, nav = st.q, st.p.nav
    cmd = int(item.command)
    target = _target_in_world(st, item)
    if target is None:
        target = q.position_estimate.copy()
    if first:
        st.reached_t = math.inf
    given = cmd == mav.MAV_CMD_NAV_WAYPOINT and item.param2 > 0
    acc = float(item.param2) if given else nav.acceptance_m
    dist = _goto(st, target)
    dz = abs(float(target[2] - q.position_estimate[2]))
    if dist < acc and dz < nav.waypoint_dz_m and not math.isfinite(st.reached_t):
        st.reached_t = st.t
    hold_s = float(item.param1) if math.isfinite(item.param1) else 0.0
    if st.t - st.reached_t >= max(hold_s, 0.0):
        _item_done(st)


def _do_item(st: Px4State, item: Any) -> None:
    """A DO_* item: speed change and gimbal pointing act, the others pass."""
    cmd = int(item.command)
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
        st.cruise_m_s = float(item.param2)
    elif cmd == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
        st.point_gimbal(item.param1, item.param2)
    elif cmd == mav.MAV_CMD_DO_MOUNT_CONTROL:
        st.point_gimbal(item.param1, item.param3)


def _item_done(st: Px4State) -> None:
    st.conn.mav.mission_item_reached_send(st.mission_seq)
    st.mission_seq += 1
    st.item_started = False
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)
    if st.mission_seq >= len(st.mission):
        st.enter_hold()  # PX4 loiters after the last item


def _target_in_world(st: Px4State, item: Any) -> NDArray[np.float64] | None:
    """A mission item's position (ENU), or None for an item without one (lat = lon = 0)."""
    kind = GLOBAL_FRAMES.get(int(item.frame))
    if kind is None or (item.x == 0 and item.y == 0):
        return None
    lat, lon = item.x * 1e-7, item.y * 1e-7
    p = enu_from_geodetic([[lat, lon, st.origin.alt_m]], st.origin)[0]
    if kind == "relative":
        p[2] = st.home_in_world[2] + float(item.z)
    else:
        p[2] = float(item.z) - st.origin.alt_m
    return p


def _goto(st: Px4State, target: NDArray[np.float64]) -> float:
    """Steer towards ``target`` (ENU); returns the remaining horizontal distance."""
    q, nav = st.q, st.p.nav
    d = target - q.position_estimate
    dist = float(np.hypot(d[0], d[1]))
    yaw = q.yaw_estimate
    speed = min(st.cruise_m_s, nav.approach_gain * dist)
    vx, vy = (d[0] / dist * speed, d[1] / dist * speed) if dist > 1e-6 else (0.0, 0.0)
    up = float(np.clip(nav.climb_gain * d[2], -nav.max_climb_m_s, nav.max_climb_m_s))
    yaw_rate = 0.0
    if dist > nav.nose_along_leg_m:  # nose along the leg
        off = wrap_angle(math.atan2(d[1], d[0]) - yaw)
        yaw_rate = float(np.clip(nav.yaw_gain * off, -nav.max_yaw_rate, nav.max_yaw_rate))
    fwd, left = body_from_world_xy(yaw, vx, vy)
    hz = nav.mission_setpoint_hz
    if int(st.t * hz) != int((st.t - st.p.tick_s) * hz):
        q.set_setpoint(fwd, left, up, yaw_rate)
    return dist

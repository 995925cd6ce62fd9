"""Missions: the MAVLink mission protocol (upload, download, clear, set current) and flying the
items in AUTO.MISSION (PX4) or AUTO (ArduPilot): take-off (implicit on PX4 when the mission has
none), waypoints with their hold time, acceptance radius and yaw, CONDITION_YAW, the region of
interest, speed changes, gimbal and camera items (a photo, an interval, distance triggering),
land and return to launch. ArduPilot keeps home as item 0 and flies from item 1."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angle
from orbitscan.core.geodesy import enu_from_geodetic, geodetic_from_enu
from orbitscan.sitl.checks import finite_or_none, in_range, refuse
from orbitscan.sitl.px4 import GLOBAL_FRAMES, PX4_MODES, mav
from orbitscan.sitl.state import Px4State, body_from_world_xy
from orbitscan.sitl.streams import send

__all__ = ["fly_mission", "handle_mission_message", "mission_start_check", "set_mission_current"]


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
    # NaN is "unset" (a gimbal axis left as it is, a default); only infinities are refused
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED and float(m.param2) > MAX_ITEM_SPEED_M_S:
        return mav.MAV_MISSION_INVALID_PARAM2, f"speed {m.param2} m/s > {MAX_ITEM_SPEED_M_S:g}"
    scale = 1.0 if kind == "MISSION_ITEM" else 1e-7
    lat, lon = finite_or_none(m.x), finite_or_none(m.y)
    if GLOBAL_FRAMES.get(int(m.frame)) is not None or kind == "MISSION_ITEM":
        if lat is None or not in_range(lat * scale, -90.0, 90.0):
            return mav.MAV_MISSION_INVALID_PARAM5_X, f"latitude {m.x} is not within +-90 deg"
        if lon is None or not in_range(lon * scale, -180.0, 180.0):
            return mav.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {m.y} is not within +-180 deg"
    # param7 is an altitude only for an item with a position; a MISSION-frame item's NaN is
    # "unset" (IMAGE_START_CAPTURE as QGroundControl writes it)
    positional = int(m.frame) != mav.MAV_FRAME_MISSION or cmd < mav.MAV_CMD_NAV_LAST
    if math.isinf(float(m.z)) or (positional and not in_range(m.z, -MAX_ALT_M, MAX_ALT_M)):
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
        if st.ardupilot and st.mission:  # item 0 is home: ArduPilot keeps its own
            st.mission[0] = _home_item(st)
        st.mission_seq = _first_seq(st)
        st.item_started = False
    st.upload = None
    st.conn.mav.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED, mtype)
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)


def _home_item(st: Px4State) -> Any:
    """ArduPilot's item 0: a waypoint at home (AMSL)."""
    lat, lon, alt = geodetic_from_enu(st.home_in_world.reshape(1, 3), st.origin)[0]
    return mav.MAVLink_mission_item_int_message(
        0, 0, 0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
        round(lat * 1e7), round(lon * 1e7), float(alt), mav.MAV_MISSION_TYPE_MISSION,
    )  # fmt: skip


def _first_seq(st: Px4State) -> int:
    """The first item flown: 0 on PX4, 1 on ArduPilot (0 is home)."""
    return 1 if st.ardupilot and len(st.mission) > 1 else 0


def mission_start_check(st: Px4State) -> str | None:
    """Why the mission mode cannot start now (a STATUSTEXT), or None."""
    n_first = _first_seq(st)
    if len(st.mission) <= n_first:
        return "Mission rejected: no mission" if not st.ardupilot else "Auto: no mission"
    if st.mission_seq >= len(st.mission) or st.mission_seq < n_first:
        st.mission_seq = n_first
    if st.ardupilot and not st.q.in_air:
        # ArduCopter starts AUTO on the ground only at a take-off item
        nav = _next_nav_item(st)
        if nav is None or int(nav.command) != mav.MAV_CMD_NAV_TAKEOFF:
            return "Auto: Missing Takeoff Cmd"
    return None


def _next_nav_item(st: Px4State) -> Any:
    for item in st.mission[st.mission_seq :]:
        if int(item.command) < mav.MAV_CMD_NAV_LAST:
            return item
    return None


def set_mission_current(st: Px4State, seq: int) -> bool:
    """Jump to item ``seq``; False if there is no such item."""
    if not 0 <= seq < max(len(st.mission), 1):
        return False
    seq = max(seq, _first_seq(st))
    st.mission_seq = seq
    st.item_started = False
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)
    return True


# --- flying it --------------------------------------------------------------------------------
YAW_DONE_RAD = math.radians(12.0)  # PX4 MIS_YAW_ERR default: a heading counts as reached


def fly_mission(st: Px4State) -> None:
    """One tick of the mission mode: work on the current item, move on when it is done."""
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
        st.reached_t = math.inf
    _distance_trigger(st)
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        _fly_takeoff(st, item, first)
    elif cmd in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
        if st.climb_m is not None or not st.q.in_air:
            _implicit_takeoff(st, item)  # PX4 climbs to the item's height first
        else:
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
    elif cmd == mav.MAV_CMD_CONDITION_YAW:
        _turn(st, item, first)
    elif cmd == mav.MAV_CMD_IMAGE_START_CAPTURE and st.camera is not None and item.param3 == 1:
        _photo(st, item, first)
    else:
        _do_item(st, item)
        _item_done(st)


def _relative_height(st: Px4State, item: Any) -> float | None:
    """An item's height above home (m), None when it gives none."""
    if GLOBAL_FRAMES.get(int(item.frame)) == "relative":
        return float(item.z)
    if GLOBAL_FRAMES.get(int(item.frame)) == "amsl":
        return float(item.z) - st.origin.alt_m - float(st.home_in_world[2])
    return None


def _fly_takeoff(st: Px4State, item: Any, first: bool) -> None:
    q = st.q
    h = _relative_height(st, item)
    if h is None or not h > 0:
        h = st.takeoff_default_m()
    h = max(h, st.p.nav.min_takeoff_m)
    if first:
        q.command_takeoff(h)
    if abs(q.position_estimate[2] - st.home_in_world[2] - h) < st.p.nav.mission_takeoff_done_m:
        _item_done(st)


def _implicit_takeoff(st: Px4State, item: Any) -> None:
    """A mission that starts on the ground without a take-off item: PX4 climbs straight up
    to the first waypoint's height (at least MIS_TAKEOFF_ALT), then flies to it."""
    q = st.q
    if st.climb_m is None:
        h = _relative_height(st, item)
        h = max(h if h is not None else 0.0, st.takeoff_default_m(), st.p.nav.min_takeoff_m)
        q.command_takeoff(h)
        st.climb_m = h
        st.statustext("Takeoff to first waypoint's altitude", mav.MAV_SEVERITY_INFO)
    h_now = q.position_estimate[2] - st.home_in_world[2]
    if abs(h_now - st.climb_m) < st.p.nav.mission_takeoff_done_m:
        st.climb_m = None
        st.item_started = False  # now fly the item itself


def _fly_waypoint(st: Px4State, item: Any, first: bool) -> None:
    """NAV_WAYPOINT (hold time, acceptance radius, yaw) and NAV_LOITER_TIME."""
    q, nav = st.q, st.p.nav
    cmd = int(item.command)
    target = _target_in_world(st, item)
    if target is None:
        target = q.position_estimate.copy()
    if first:
        yaw_deg = finite_or_none(item.param4)
        st.yaw_target = (
            math.radians(90.0 - yaw_deg) if cmd == mav.MAV_CMD_NAV_WAYPOINT and yaw_deg is not None
            else None
        )  # fmt: skip
    given = cmd == mav.MAV_CMD_NAV_WAYPOINT and item.param2 > 0
    acc = float(item.param2) if given else nav.acceptance_m
    dist, yaw_err = _goto(st, target)
    dz = abs(float(target[2] - q.position_estimate[2]))
    arrived = dist < acc and dz < nav.waypoint_dz_m and abs(yaw_err) < YAW_DONE_RAD
    if arrived and not math.isfinite(st.reached_t):
        st.reached_t = st.t
    hold_s = float(item.param1) if math.isfinite(item.param1) else 0.0
    if st.t - st.reached_t >= max(hold_s, 0.0):
        _item_done(st)


def _turn(st: Px4State, item: Any, first: bool) -> None:
    """CONDITION_YAW: turn on the spot to param1 (deg; param4 = 1: relative, param3 the
    direction), then go on."""
    if first:
        angle = finite_or_none(item.param1) or 0.0
        if item.param4 == 1:
            sign = -1.0 if item.param3 == -1 else 1.0  # -1 = counter-clockwise
            st.yaw_target = st.q.yaw_estimate - sign * math.radians(angle)
        else:
            st.yaw_target = math.radians(90.0 - angle)
    _, yaw_err = _goto(st, st.q.position_estimate.copy(), hold_xy=True)
    if abs(yaw_err) < YAW_DONE_RAD:
        _item_done(st)


def _photo(st: Px4State, item: Any, first: bool) -> None:
    """A single photo: the SITL waits, hovering, until the camera has taken it (it is not
    ready faster than its minimum interval). PX4 and ArduPilot go on at once: on a real
    vehicle, give the waypoints a hold time for the camera."""
    cam = st.camera
    if first:
        st.photo_target = len(cam.captured) + cam.pending + 1
        cam.start_capture(st, interval_s=0.0, count=1)
    _goto(st, st.q.position_estimate.copy(), hold_xy=True)
    if len(cam.captured) >= st.photo_target:
        _item_done(st)


def _do_item(st: Px4State, item: Any) -> None:
    """A DO_* or camera item: speed, region of interest, gimbal and camera act, others pass."""
    cmd = int(item.command)
    cam = st.camera
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
        st.cruise_m_s = float(item.param2)
    elif cmd in (mav.MAV_CMD_DO_SET_ROI, mav.MAV_CMD_DO_SET_ROI_LOCATION):
        st.roi_in_world = _target_in_world(st, item)
    elif cmd == mav.MAV_CMD_DO_SET_ROI_NONE:
        st.roi_in_world = None
    elif cmd in (mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mav.MAV_CMD_DO_MOUNT_CONTROL):
        pitch = float(item.param1)
        yaw = item.param2 if cmd == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW else item.param3
        yaw = finite_or_none(yaw) or 0.0
        if cam is not None:
            cam.set_gimbal(st, pitch, yaw)
        elif math.isfinite(pitch):
            st.point_gimbal(pitch, yaw)
    elif cmd == mav.MAV_CMD_IMAGE_START_CAPTURE and cam is not None:
        count = int(finite_or_none(item.param3) or 0)
        cam.start_capture(st, interval_s=finite_or_none(item.param2) or 0.0, count=count)
    elif cmd == mav.MAV_CMD_IMAGE_STOP_CAPTURE and cam is not None:
        cam.stop_capture(st)
    elif cmd == mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
        st.trigger_dist_m = max(finite_or_none(item.param1) or 0.0, 0.0)
        st.trigger_from = st.q.position_estimate.copy()
        if item.param3 == 1 and cam is not None:  # trigger once now
            cam.start_capture(st, interval_s=0.0, count=1)
    elif cmd == mav.MAV_CMD_DO_DIGICAM_CONTROL and item.param5 == 1 and cam is not None:
        cam.start_capture(st, interval_s=0.0, count=1)


def _distance_trigger(st: Px4State) -> None:
    """DO_SET_CAM_TRIGG_DIST: a photo each time the drone has moved the distance."""
    if st.trigger_dist_m <= 0 or st.trigger_from is None or st.camera is None:
        return
    if np.linalg.norm(st.q.position_estimate - st.trigger_from) >= st.trigger_dist_m:
        st.trigger_from = st.q.position_estimate.copy()
        st.camera.start_capture(st, interval_s=0.0, count=1)


def _item_done(st: Px4State) -> None:
    st.conn.mav.mission_item_reached_send(st.mission_seq)
    st.mission_seq += 1
    st.item_started = False
    send(st, mav.MAVLINK_MSG_ID_MISSION_CURRENT)
    if st.mission_seq >= len(st.mission):
        st.trigger_dist_m = 0.0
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


def _goto(st: Px4State, target: NDArray[np.float64], hold_xy: bool = False) -> tuple[float, float]:
    """Steer towards ``target`` (ENU) with the nose at the item's yaw, the region of interest
    or along the leg; returns the horizontal distance left (m) and the yaw error (rad)."""
    q, nav = st.q, st.p.nav
    d = target - q.position_estimate
    dist = 0.0 if hold_xy else float(np.hypot(d[0], d[1]))
    yaw = q.yaw_estimate
    speed = min(st.cruise_m_s, nav.approach_gain * dist)
    vx, vy = (d[0] / dist * speed, d[1] / dist * speed) if dist > 1e-6 else (0.0, 0.0)
    up = float(np.clip(nav.climb_gain * d[2], -nav.max_climb_m_s, nav.max_climb_m_s))
    want: float | None = st.yaw_target
    if want is None and st.roi_in_world is not None:
        r = st.roi_in_world - q.position_estimate
        want = math.atan2(r[1], r[0]) if math.hypot(r[0], r[1]) > 0.5 else None
    if want is None and dist > nav.nose_along_leg_m:  # nose along the leg
        want = math.atan2(d[1], d[0])
    off = wrap_angle(want - yaw) if want is not None else 0.0
    yaw_rate = float(np.clip(nav.yaw_gain * off, -nav.max_yaw_rate, nav.max_yaw_rate))
    fwd, left = body_from_world_xy(yaw, vx, vy)
    hz = nav.mission_setpoint_hz
    if int(st.t * hz) != int((st.t - st.p.tick_s) * hz):
        q.set_setpoint(fwd, left, up, yaw_rate)
    return dist, off if st.yaw_target is not None else 0.0

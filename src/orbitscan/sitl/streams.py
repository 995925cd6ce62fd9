"""The SITL's outgoing messages: the telemetry streams at their periods, and the messages sent
on request (mission progress, autopilot version)."""

from __future__ import annotations

import logging
import math
import time

from orbitscan.core.frames import heading_deg_from_yaw
from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.sitl.px4 import PX4_MODES, SENSORS, mav, px4_custom_mode
from orbitscan.sitl.state import Px4State

__all__ = ["publish", "send", "send_mission_current", "send_version"]

log = logging.getLogger(__name__)


def publish(st: Px4State, force: bool = False) -> None:
    """Send every stream that is due (all of them with ``force``).

    Streams are due on the simulated clock, except HEARTBEAT, due on the wall clock too: an
    autopilot's heartbeat keeps its rate whatever the simulation's pace, and on a loaded
    machine (the SITL at 0.16x real time) a heartbeat per simulated second came every 6 s,
    past MAVSDK's 3 s timeout, so the ground station kept dropping and rediscovering the
    vehicle."""
    hb = mav.MAVLINK_MSG_ID_HEARTBEAT
    now = time.monotonic()
    period = st.periods.get(hb, math.inf)
    if math.isfinite(period) and now - st.heartbeat_wall >= period:
        st.next_due[hb] = min(st.next_due[hb], st.t)
    for msg_id, period in st.periods.items():
        if force or (math.isfinite(period) and st.t >= st.next_due[msg_id]):
            send(st, msg_id)
            st.next_due[msg_id] = st.t + (period if math.isfinite(period) else 0.0)
            if msg_id == hb:
                st.heartbeat_wall = now


def send(st: Px4State, msg_id: int) -> None:
    """Send one streamed message now; a closed ground-station port is not an error."""
    try:
        _send_unchecked(st, msg_id)
    except OSError as exc:  # the ground station's port is not open (yet)
        log.debug("SITL send failed: %s", exc)


def _send_unchecked(st: Px4State, msg_id: int) -> None:
    q, mv = st.q, st.conn.mav
    if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if q.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        state = mav.MAV_STATE_ACTIVE if q.armed else mav.MAV_STATE_STANDBY
        if st.ardupilot:  # ArduCopter also sets STABILIZE, MANUAL_INPUT and GUIDED flags
            base |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            if st.copter_mode in (3, 4, 5, 6, 9, 16, 17):  # position-controlled modes
                base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
            mv.heartbeat_send(
                mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, st.copter_mode,
                state,
            )  # fmt: skip
        else:
            shown = PX4_MODES["RTL"] if st.rtl_landing else st.mode
            mv.heartbeat_send(
                mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, px4_custom_mode(*shown),
                state,
            )  # fmt: skip
    elif msg_id == mav.MAVLINK_MSG_ID_SYSTEM_TIME:
        mv.system_time_send(st.unix_us(), st.ms())
    elif msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
        frac = float(q.s.battery_frac)
        mv.sys_status_send(
            SENSORS, SENSORS, SENSORS, 250, int(12600 * (0.85 + 0.15 * frac)), -1,
            round(100 * frac), 0, 0, 0, 0, 0, 0,
        )  # fmt: skip
    elif msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        mv.extended_sys_state_send(mav.MAV_VTOL_STATE_MC, _landed_state(st))
    elif msg_id == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
        send_mission_current(st)
    elif msg_id == mav.MAVLINK_MSG_ID_BATTERY_STATUS:
        frac = float(q.s.battery_frac)
        cell_mv = int(3700 + 500 * frac)
        mv.battery_status_send(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
            [cell_mv] * 3 + [65535] * 7, -1, -1, -1, round(100 * frac),
        )  # fmt: skip
    else:
        _send_state(st, msg_id)


def _landed_state(st: Px4State) -> int:
    q = st.q
    if not q.in_air:
        return int(mav.MAV_LANDED_STATE_ON_GROUND)
    if st.mode == PX4_MODES["TAKEOFF"]:
        return int(mav.MAV_LANDED_STATE_TAKEOFF)
    if q.s.landing:
        return int(mav.MAV_LANDED_STATE_LANDING)
    return int(mav.MAV_LANDED_STATE_IN_AIR)


def _send_state(st: Px4State, msg_id: int) -> None:
    """Attitude and position messages: the drone's own estimate, NED/FRD on the wire."""
    q, mv = st.q, st.conn.mav
    pos = q.position_estimate
    vel = q.velocity
    heading_deg = heading_deg_from_yaw(q.yaw_estimate)
    if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
        pitch, roll = q.pitch_roll()
        w = q.omega_body  # FLU body rates -> FRD
        mv.attitude_send(
            st.ms(),
            roll,
            pitch,
            math.radians(heading_deg),
            float(w[0]),
            -float(w[1]),
            -float(w[2]),
        )
    elif msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        mv.local_position_ned_send(st.ms(), pos[1], pos[0], -pos[2], vel[1], vel[0], -vel[2])
    elif msg_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        lat, lon, alt = geodetic_from_enu(pos.reshape(1, 3), st.origin)[0]
        rel = pos[2] - st.home_in_world[2]
        mv.global_position_int_send(
            st.ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(rel * 1000),
            round(vel[1] * 100),
            round(vel[0] * 100),
            round(-vel[2] * 100),
            round(heading_deg * 100) % 36000,
        )
    elif msg_id == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
        lat, lon, alt = geodetic_from_enu(pos.reshape(1, 3), st.origin)[0]
        mv.gps_raw_int_send(
            int(st.t * 1e6), mav.GPS_FIX_TYPE_3D_FIX, round(lat * 1e7),
            round(lon * 1e7), round(alt * 1000), 80, 120,
            round(100 * math.hypot(vel[0], vel[1])), 65535, 14,
        )  # fmt: skip
    elif msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
        h = st.home_in_world
        lat, lon, alt = geodetic_from_enu(h.reshape(1, 3), st.origin)[0]
        mv.home_position_send(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            h[1], h[0], -h[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        )  # fmt: skip


def send_mission_current(st: Px4State) -> None:
    n = len(st.mission)
    state = (
        mav.MISSION_STATE_NO_MISSION
        if n == 0
        else mav.MISSION_STATE_COMPLETE
        if st.mission_seq >= n
        else mav.MISSION_STATE_ACTIVE
        if st.mode == PX4_MODES["MISSION"]
        else mav.MISSION_STATE_NOT_STARTED
    )
    st.conn.mav.mission_current_send(min(st.mission_seq, max(n - 1, 0)), n, state)


def send_version(st: Px4State) -> None:
    """AUTOPILOT_VERSION with the capabilities the SITL has."""
    caps = (
        mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    )
    caps |= (
        mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        if st.ardupilot
        else mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    )
    st.conn.mav.autopilot_version_send(
        caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
    )

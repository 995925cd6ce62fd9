"""PX4's flight modes: what each does every tick (take-off, offboard, return to launch,
mission, land), and switching to a mode on request (SET_MODE, DO_SET_MODE)."""

from __future__ import annotations

import logging

import numpy as np

from orbitscan.sitl.mission import fly_mission
from orbitscan.sitl.px4 import (
    ALTCTL,
    AUTO,
    LAND,
    LOITER,
    MANUAL,
    MISSION,
    OFFBOARD,
    POSCTL,
    PX4_MODES,
    RTL,
    TAKEOFF,
    mav,
)
from orbitscan.sitl.state import Px4State, body_from_world_xy

__all__ = ["set_mode", "update_modes"]

log = logging.getLogger(__name__)


def update_modes(st: Px4State) -> None:
    """One tick of the current mode, and the switches PX4 makes by itself (take-off done,
    setpoints lost, landed, battery empty)."""
    q = st.q
    if st.mode == PX4_MODES["TAKEOFF"] and st.takeoff_target_m is not None:
        h = q.position_estimate[2] - st.home_in_world[2]
        near = abs(h - st.takeoff_target_m) < st.p.nav.takeoff_done_m
        if near and abs(q.velocity[2]) < st.p.nav.takeoff_done_m_s:
            st.mode = PX4_MODES["HOLD"]
            st.takeoff_target_m = None
    elif st.mode == PX4_MODES["OFFBOARD"]:
        if st.t - st.setpoint_t > st.p.offboard_loss_s:
            log.warning("offboard setpoints lost for %.1f s: holding", st.p.offboard_loss_s)
            st.enter_hold()
        elif st.setpoint is not None and st.setpoint != st.applied:
            q.set_setpoint(*st.setpoint)
            st.applied = st.setpoint
    elif st.mode == PX4_MODES["RTL"]:
        _steer_home(st)
    elif st.mode == PX4_MODES["MISSION"]:
        fly_mission(st)
    if st.mode == PX4_MODES["LAND"] and not q.armed:
        st.mode = PX4_MODES["HOLD"]
    if q.s.forced_landing and q.armed and st.mode != PX4_MODES["LAND"]:
        st.mode = PX4_MODES["LAND"]


def _steer_home(st: Px4State) -> None:
    """Return to launch at the height it is at, then land."""
    q, nav = st.q, st.p.nav
    d = st.home_in_world[:2] - q.position_estimate[:2]
    dist = float(np.hypot(*d))
    if dist < nav.rtl_arrive_m:
        q.command_land()
        st.mode = PX4_MODES["LAND"]
        return
    speed = min(st.p.rtl_speed_m_s, nav.approach_gain * dist)
    v = d / dist * speed
    fwd, left = body_from_world_xy(q.yaw_estimate, v[0], v[1])
    # Re-command at a few Hz: each new setpoint draws a fresh execution error.
    hz = nav.rtl_setpoint_hz
    if st.applied is None or int(st.t * hz) != int((st.t - st.p.tick_s) * hz):
        q.set_setpoint(fwd, left, 0.0, 0.0)
        st.applied = (fwd, left, 0.0, 0.0)


def set_mode(st: Px4State, main: int, sub: int) -> int:
    """Switch to PX4 mode (main, sub); returns the MAV_RESULT."""
    q = st.q
    if main == OFFBOARD:
        if st.t - st.setpoint_t > st.p.offboard_loss_s:
            return int(mav.MAV_RESULT_DENIED)  # PX4 wants setpoints before the switch
        st.mode = PX4_MODES["OFFBOARD"]
        st.applied = None
        return int(mav.MAV_RESULT_ACCEPTED)
    if main == AUTO and sub == LAND:
        if q.armed:
            q.command_land()
        st.mode = PX4_MODES["LAND"]
    elif main == AUTO and sub == RTL:
        if not q.armed:
            return int(mav.MAV_RESULT_DENIED)
        st.mode = PX4_MODES["RTL"]
        st.applied = None
    elif main == AUTO and sub == MISSION:
        if not st.mission:
            return int(mav.MAV_RESULT_DENIED)
        if st.mission_seq >= len(st.mission):
            st.mission_seq = 0
        st.mode = PX4_MODES["MISSION"]
        st.item_started = False
        st.applied = None
    elif main == AUTO and sub == TAKEOFF:
        if not q.armed:
            return int(mav.MAV_RESULT_DENIED)
        h = st.params["MIS_TAKEOFF_ALT"]
        q.command_takeoff(h)
        st.takeoff_target_m = h
        st.mode = PX4_MODES["TAKEOFF"]
    elif (main == AUTO and sub in (LOITER, 0)) or main in (MANUAL, ALTCTL, POSCTL):
        # Without a remote control the manual modes hold position too.
        st.enter_hold()
        st.mode = (main, sub if main == AUTO else 0)
        if main == AUTO:
            st.mode = PX4_MODES["HOLD"]
    else:
        return int(mav.MAV_RESULT_UNSUPPORTED)
    return int(mav.MAV_RESULT_ACCEPTED)

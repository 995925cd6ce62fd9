"""The flight modes: what each does every tick (take-off, offboard/guided, return to launch,
mission, land), the switches the autopilot makes by itself (take-off done, setpoints lost,
landed, battery empty, ground station lost), and switching on request (SET_MODE, DO_SET_MODE)
in either dialect."""

from __future__ import annotations

import logging

import numpy as np

from orbitscan.sitl.dialect import COPTER_MODES, copter_behaviour, px4_request
from orbitscan.sitl.mission import fly_mission, mission_start_check
from orbitscan.sitl.px4 import PX4_MODES, mav
from orbitscan.sitl.state import Px4State, body_from_world_xy

__all__ = ["request_mode", "set_mode", "update_modes"]

log = logging.getLogger(__name__)


def update_modes(st: Px4State) -> None:
    """One tick of the current mode, and the switches the autopilot makes by itself."""
    q = st.q
    if st.mode == PX4_MODES["TAKEOFF"] and st.takeoff_target_m is not None:
        h = q.position_estimate[2] - st.home_in_world[2]
        near = abs(h - st.takeoff_target_m) < st.p.nav.takeoff_done_m
        if near and abs(q.velocity[2]) < st.p.nav.takeoff_done_m_s:
            st.takeoff_target_m = None
            # PX4 holds after TAKEOFF; ArduPilot stays in GUIDED, waiting for setpoints.
            st.mode = PX4_MODES["OFFBOARD" if st.ardupilot else "HOLD"]
            st.setpoint, st.applied = None, None
    elif st.mode == PX4_MODES["OFFBOARD"]:
        _offboard_tick(st)
    elif st.mode == PX4_MODES["RTL"]:
        _steer_home(st)
    elif st.mode == PX4_MODES["MISSION"]:
        fly_mission(st)
    if st.mode == PX4_MODES["LAND"] and not q.armed:
        st.mode = PX4_MODES["HOLD"]
        st.rtl_landing = False
    if q.s.forced_landing and q.armed and st.mode != PX4_MODES["LAND"]:
        st.statustext("Battery critical: landing", mav.MAV_SEVERITY_CRITICAL)
        st.mode = PX4_MODES["LAND"]
        st.copter_mode = COPTER_MODES["LAND"]
    _gcs_failsafe(st)


def _offboard_tick(st: Px4State) -> None:
    """PX4 offboard or ArduPilot GUIDED: fly the newest setpoint while it is fresh."""
    q = st.q
    if st.t - st.setpoint_t > st.setpoint_timeout_s():
        if st.ardupilot:  # GUIDED stops and waits (GUID_TIMEOUT); the mode stays
            if st.setpoint is not None:
                log.warning("guided setpoints lost for %.1f s: stopping", st.setpoint_timeout_s())
                st.setpoint = None
                q.set_setpoint(0.0, 0.0, 0.0, 0.0)
                st.applied = (0.0, 0.0, 0.0, 0.0)
            return
        log.warning("offboard setpoints lost for %.1f s: holding", st.setpoint_timeout_s())
        st.statustext("Offboard lost: holding")
        st.enter_hold()
    elif st.setpoint is not None and st.setpoint != st.applied and q.armed:
        q.set_setpoint(*st.setpoint)
        st.applied = st.setpoint


def _gcs_failsafe(st: Px4State) -> None:
    """Data-link loss (PX4 NAV_DLL_ACT after COM_DL_LOSS_T, ArduPilot FS_GCS_ENABLE after
    FS_GCS_TIMEOUT): return to launch or land, once per loss."""
    if st.ardupilot:
        action, timeout = int(st.params["FS_GCS_ENABLE"]), st.params["FS_GCS_TIMEOUT"]
        act = {1: "RTL", 2: "RTL", 5: "LAND"}.get(action)
    else:
        action, timeout = int(st.params["NAV_DLL_ACT"]), st.params["COM_DL_LOSS_T"]
        act = {1: "HOLD", 2: "RTL", 3: "LAND"}.get(action)
    lost = st.t - st.gcs_t > timeout and st.gcs_t > -np.inf
    if not lost:
        st.gcs_lost = False
        return
    if st.gcs_lost or act is None or not st.q.in_air:
        return
    st.gcs_lost = True
    log.warning("ground station lost for %.0f s: %s", timeout, act)
    request_mode(st, act)
    if st.ardupilot:
        st.copter_mode = COPTER_MODES[act if act != "HOLD" else "LOITER"]


def _steer_home(st: Px4State) -> None:
    """Return to launch at the height it is at, then land."""
    q, nav = st.q, st.p.nav
    d = st.home_in_world[:2] - q.position_estimate[:2]
    dist = float(np.hypot(*d))
    if dist < nav.rtl_arrive_m:
        q.command_land()
        st.mode = PX4_MODES["LAND"]
        st.rtl_landing = True  # the HEARTBEAT still shows RTL, as PX4's does while it lands
        return
    speed = min(st.p.rtl_speed_m_s, nav.approach_gain * dist)
    v = d / dist * speed
    fwd, left = body_from_world_xy(q.yaw_estimate, v[0], v[1])
    # Re-command at a few Hz: each new setpoint draws a fresh execution error.
    hz = nav.rtl_setpoint_hz
    if st.applied is None or int(st.t * hz) != int((st.t - st.p.tick_s) * hz):
        q.set_setpoint(fwd, left, 0.0, 0.0)
        st.applied = (fwd, left, 0.0, 0.0)


def set_mode(st: Px4State, base_or_main: int, custom: int, sub: int = 0) -> int:
    """A mode request in the dialect's terms; returns the MAV_RESULT.

    PX4: ``custom`` is the main mode and ``sub`` the sub-mode (DO_SET_MODE param2, param3).
    ArduPilot: ``custom`` is the Copter mode number (DO_SET_MODE param2, SET_MODE custom_mode).
    """
    fault = next((f for f in st.p.faults if f.kind == "offboard-rejected"), None)
    if st.ardupilot:
        name = copter_behaviour(custom)
        if name is None:
            return int(mav.MAV_RESULT_UNSUPPORTED)
        if fault is not None and custom == COPTER_MODES["GUIDED"]:
            st.statustext("Mode change to GUIDED failed: fault injected")
            return int(mav.MAV_RESULT_FAILED)
        result = request_mode(st, name)
        if result == mav.MAV_RESULT_ACCEPTED:
            st.copter_mode = custom
        return result
    name = px4_request(custom, sub)
    if name is None:
        return int(mav.MAV_RESULT_UNSUPPORTED)
    if fault is not None and name == "OFFBOARD":
        st.statustext("Offboard rejected: fault injected")
        return int(mav.MAV_RESULT_DENIED)
    return request_mode(st, name)


def request_mode(st: Px4State, name: str) -> int:  # long: one branch per behaviour
    """Switch to behaviour ``name`` (a ``PX4_MODES`` key) if the vehicle allows it."""
    q = st.q
    if name != "TAKEOFF":  # a take-off left for another mode is over
        st.takeoff_target_m = None
    st.climb_m = None
    st.rtl_landing = False
    if name == "OFFBOARD":
        if not st.ardupilot and st.t - st.setpoint_t > st.setpoint_timeout_s():
            st.statustext("Offboard rejected: no setpoints")
            return int(mav.MAV_RESULT_DENIED)  # PX4 wants setpoints before the switch
        if st.ardupilot and st.mode != PX4_MODES["OFFBOARD"]:
            st.setpoint = None  # GUIDED starts by holding where it is
            if q.armed and not q.s.landing:
                q.set_setpoint(0.0, 0.0, 0.0, 0.0)
        st.mode = PX4_MODES["OFFBOARD"]
        st.applied = None
    elif name == "LAND":
        if q.armed:
            q.command_land()
        st.mode = PX4_MODES["LAND"]
    elif name == "RTL":
        if not q.armed:
            st.statustext("RTL rejected: not armed")
            return int(mav.MAV_RESULT_FAILED if st.ardupilot else mav.MAV_RESULT_DENIED)
        st.mode = PX4_MODES["RTL"]
        st.applied = None
    elif name == "MISSION":
        reason = mission_start_check(st)
        if reason is not None:
            st.statustext(reason)
            return int(mav.MAV_RESULT_FAILED if st.ardupilot else mav.MAV_RESULT_DENIED)
        st.mode = PX4_MODES["MISSION"]
        st.item_started = False
        st.applied = None
    elif name == "TAKEOFF":
        if not q.armed:
            return int(mav.MAV_RESULT_DENIED)
        h = st.takeoff_default_m()
        q.command_takeoff(h)
        st.takeoff_target_m = h
        st.mode = PX4_MODES["TAKEOFF"]
    else:  # HOLD, and the manual modes, which hold too without a remote control
        st.enter_hold()
        if name in ("MANUAL", "ALTCTL", "POSCTL"):
            st.mode = PX4_MODES[name]
    return int(mav.MAV_RESULT_ACCEPTED)

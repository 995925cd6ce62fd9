"""The dialect tables and parameter encodings, without a simulator."""

from __future__ import annotations

import struct

import pytest

from orbitscan.sitl.dialect import (
    COPTER_MODES,
    copter_behaviour,
    decode_param,
    default_params,
    encode_param,
    px4_request,
)
from orbitscan.sitl.px4 import PX4_MODES, mav

I32, F = mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32


def test_px4_integers_go_bytewise_and_ardupilot_casts() -> None:
    raw = encode_param("px4", 2, I32)
    assert struct.pack("<f", raw) == struct.pack("<i", 2)  # the int's bytes in the float
    assert decode_param("px4", raw, I32) == 2
    assert encode_param("ardupilot", 2, mav.MAV_PARAM_TYPE_INT8) == 2.0
    assert encode_param("px4", 2.5, F) == 2.5 == decode_param("px4", 2.5, F)
    for v in (-7, 0, 1, 2**31 - 1):
        assert decode_param("px4", encode_param("px4", v, I32), I32) == v


def test_mode_tables() -> None:
    assert copter_behaviour(COPTER_MODES["GUIDED"]) == "OFFBOARD"
    assert copter_behaviour(COPTER_MODES["AUTO"]) == "MISSION"
    assert copter_behaviour(COPTER_MODES["BRAKE"]) == "HOLD"
    assert copter_behaviour(1) is None  # ACRO: not emulated
    for name in ("OFFBOARD", "MISSION", "RTL", "LAND", "TAKEOFF", "HOLD", "POSCTL"):
        assert px4_request(*PX4_MODES[name]) == name
    assert px4_request(8, 0) is None  # STABILIZED: not emulated


def test_parameter_sets_name_the_failsafes() -> None:
    px4 = default_params("px4", takeoff_alt_m=2.5, return_alt_m=30, loss_s=1, cruise_m_s=5)
    ap = default_params("ardupilot", takeoff_alt_m=2.5, return_alt_m=30, loss_s=1, cruise_m_s=5)
    assert {"NAV_RCL_ACT", "NAV_DLL_ACT", "COM_LOW_BAT_ACT"} <= set(px4)
    assert {"FS_THR_ENABLE", "FS_GCS_ENABLE", "BATT_FS_LOW_ACT"} <= set(ap)
    assert ap["WPNAV_SPEED"].default == 500 and ap["RTL_ALT"].default == 3000  # cm/s, cm
    with pytest.raises(ValueError, match="autopilot"):
        default_params("inav", takeoff_alt_m=2.5, return_alt_m=30, loss_s=1, cruise_m_s=5)

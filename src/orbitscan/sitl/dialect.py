"""The two autopilot dialects the SITL speaks: PX4 and ArduPilot Copter.

Inside, the SITL runs one set of behaviours named by PX4's modes (``PX4_MODES``: HOLD, TAKEOFF,
OFFBOARD, MISSION, RTL, LAND, ...). A dialect says how they look on the wire: the HEARTBEAT's
autopilot id and ``custom_mode``, how a mode request is read, the parameter names and types,
and how parameter values are encoded (PX4 bytewise, ArduPilot cast to float).

ArduCopter mode numbers are from ardupilotmega.xml's COPTER_MODE; PX4's custom_mode is
``main << 16 | sub << 24`` (px4_custom_mode.h).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from orbitscan.sitl.px4 import AUTO, LAND, LOITER, MISSION, OFFBOARD, PX4_MODES, RTL, TAKEOFF, mav

__all__ = [
    "AUTOPILOTS",
    "COPTER_MODES",
    "ParamSpec",
    "copter_behaviour",
    "decode_param",
    "default_params",
    "encode_param",
]

AUTOPILOTS = ("px4", "ardupilot")

# ArduCopter flight modes (COPTER_MODE in ardupilotmega.xml) the SITL knows.
COPTER_MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
}
COPTER_MODE_NAMES = {v: k for k, v in COPTER_MODES.items()}

# Without a remote control, the manual Copter modes hold position like LOITER.
_COPTER_BEHAVIOUR: dict[int, str] = {
    COPTER_MODES["STABILIZE"]: "HOLD",
    COPTER_MODES["ALT_HOLD"]: "HOLD",
    COPTER_MODES["AUTO"]: "MISSION",
    COPTER_MODES["GUIDED"]: "OFFBOARD",
    COPTER_MODES["LOITER"]: "HOLD",
    COPTER_MODES["RTL"]: "RTL",
    COPTER_MODES["LAND"]: "LAND",
    COPTER_MODES["POSHOLD"]: "HOLD",
    COPTER_MODES["BRAKE"]: "HOLD",
}


def copter_behaviour(copter_mode: int) -> str | None:
    """The SITL behaviour (a ``PX4_MODES`` key) of an ArduCopter mode, None if unknown."""
    return _COPTER_BEHAVIOUR.get(copter_mode)


def px4_request(main: int, sub: int) -> str | None:
    """The behaviour a PX4 (main, sub) mode request asks for, None if the SITL has none."""
    if main == OFFBOARD:
        return "OFFBOARD"
    if main == AUTO:
        return {TAKEOFF: "TAKEOFF", LOITER: "HOLD", 0: "HOLD", MISSION: "MISSION", RTL: "RTL",
                LAND: "LAND"}.get(sub)  # fmt: skip
    for name in ("MANUAL", "ALTCTL", "POSCTL"):
        if PX4_MODES[name][0] == main:
            return name
    return None


@dataclass(frozen=True, kw_only=True, slots=True)
class ParamSpec:
    """One autopilot parameter: its MAV_PARAM_TYPE and default value."""

    type: int
    default: float


_I8, _I32, _F = mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32


def default_params(
    autopilot: str, *, takeoff_alt_m: float, return_alt_m: float, loss_s: float, cruise_m_s: float
) -> dict[str, ParamSpec]:
    """The parameters the SITL serves (names, types and the real autopilots' defaults, except
    the ones the SITL's own settings give)."""
    if autopilot == "px4":
        return {
            "MIS_TAKEOFF_ALT": ParamSpec(type=_F, default=takeoff_alt_m),
            "RTL_RETURN_ALT": ParamSpec(type=_F, default=return_alt_m),
            "COM_OF_LOSS_T": ParamSpec(type=_F, default=loss_s),
            "MPC_XY_CRUISE": ParamSpec(type=_F, default=cruise_m_s),
            "NAV_RCL_ACT": ParamSpec(type=_I32, default=2),  # RC loss: Return
            "NAV_DLL_ACT": ParamSpec(type=_I32, default=0),  # data link loss: disabled
            "COM_DL_LOSS_T": ParamSpec(type=_I32, default=10),  # s
            "COM_LOW_BAT_ACT": ParamSpec(type=_I32, default=0),  # low battery: warning
            "COM_OBL_RC_ACT": ParamSpec(type=_I32, default=0),  # offboard loss: position/hold
            "GF_ACTION": ParamSpec(type=_I32, default=2),  # geofence breach: hold
            "GF_MAX_HOR_DIST": ParamSpec(type=_F, default=0.0),  # 0 = no limit
            "GF_MAX_VER_DIST": ParamSpec(type=_F, default=0.0),
        }
    if autopilot == "ardupilot":
        return {
            "FS_THR_ENABLE": ParamSpec(type=_I8, default=1),  # RC loss: always RTL
            "FS_GCS_ENABLE": ParamSpec(type=_I8, default=0),  # GCS loss: disabled
            "FS_GCS_TIMEOUT": ParamSpec(type=_F, default=5.0),  # s
            "BATT_FS_LOW_ACT": ParamSpec(type=_I8, default=0),  # low battery: none
            "BATT_FS_CRT_ACT": ParamSpec(type=_I8, default=0),
            "RTL_ALT": ParamSpec(type=_F, default=round(return_alt_m * 100)),  # cm
            "WPNAV_SPEED": ParamSpec(type=_F, default=round(cruise_m_s * 100)),  # cm/s
            "GUID_TIMEOUT": ParamSpec(type=_F, default=3.0),  # s without a setpoint: stop
            "FENCE_ENABLE": ParamSpec(type=_I8, default=0),
            "FENCE_ALT_MAX": ParamSpec(type=_F, default=100.0),  # m
            "FENCE_RADIUS": ParamSpec(type=_F, default=300.0),  # m
            "PILOT_TKOFF_ALT": ParamSpec(type=_F, default=takeoff_alt_m * 100),  # cm
        }
    raise ValueError(f"autopilot must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")


def encode_param(autopilot: str, value: float, ptype: int) -> float:
    """PARAM_VALUE's float field: PX4 puts an integer's bytes in it, ArduPilot casts."""
    if ptype == _F or autopilot == "ardupilot":
        return float(value)
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def decode_param(autopilot: str, raw: float, ptype: int) -> float:
    """A PARAM_SET's value as a number (the inverse of :func:`encode_param`)."""
    if ptype == _F or autopilot == "ardupilot":
        return float(raw)
    return float(struct.unpack("<i", struct.pack("<f", raw))[0])

"""Autopilot parameters over MAVLink: PARAM_SET (stored and echoed), PARAM_REQUEST_READ (by
name or index) and PARAM_REQUEST_LIST, all answered with PARAM_VALUE. Integer parameters go
bytewise in the float field on PX4 and cast to float on ArduPilot, as each autopilot does."""

from __future__ import annotations

from typing import Any

from orbitscan.sitl.checks import finite_or_none, refuse
from orbitscan.sitl.dialect import decode_param, encode_param
from orbitscan.sitl.px4 import mav
from orbitscan.sitl.state import Px4State

__all__ = ["handle_param_message"]


def handle_param_message(st: Px4State, kind: str, m: Any) -> None:
    if kind == "PARAM_SET":
        name = _param_name(m.param_id)
        ptype = st.param_types.get(name, mav.MAV_PARAM_TYPE_REAL32)
        if ptype != mav.MAV_PARAM_TYPE_REAL32 and int(m.param_type) == mav.MAV_PARAM_TYPE_REAL32:
            ptype = mav.MAV_PARAM_TYPE_REAL32  # a client that sends the number as a float
        value = finite_or_none(decode_param(st.p.autopilot, float(m.param_value), ptype))
        if value is None or not name:
            refuse("PARAM_SET", f"{name!r} = {m.param_value} (a named, finite value is accepted)")
            if name in st.params:
                _send_param(st, name)  # echoes the value kept, as PX4 does
            return
        if name not in st.params:
            st.param_types[name] = mav.MAV_PARAM_TYPE_REAL32
        st.params[name] = value
        _send_param(st, name)
    elif kind == "PARAM_REQUEST_READ":
        names = list(st.params)
        name = _param_name(m.param_id)
        if not name and 0 <= m.param_index < len(names):
            name = names[m.param_index]
        if name in st.params:
            _send_param(st, name)
    elif kind == "PARAM_REQUEST_LIST":
        for name in st.params:
            _send_param(st, name)


def _send_param(st: Px4State, name: str) -> None:
    names = list(st.params)
    ptype = st.param_types.get(name, mav.MAV_PARAM_TYPE_REAL32)
    st.conn.mav.param_value_send(
        name.encode(),
        encode_param(st.p.autopilot, st.params[name], ptype),
        ptype,
        len(names),
        names.index(name),
    )


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "ignore")
    return str(raw).rstrip("\x00")

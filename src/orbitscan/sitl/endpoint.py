"""The MAVLink endpoint (PX4 or ArduPilot dialect): each tick reads what arrived, hands every
message to its handler (commands.py, setpoints.py, parameters.py, mission.py, modes.py, and
camera.py for the camera and gimbal), runs the current mode and sends the streams that are due
(streams.py). A ``drop-link`` fault silences the link both ways for its duration."""

from __future__ import annotations

import logging
from typing import Any

from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.sitl.commands import handle_command
from orbitscan.sitl.dialect import COPTER_MODES
from orbitscan.sitl.mission import handle_mission_message
from orbitscan.sitl.modes import request_mode, set_mode, update_modes
from orbitscan.sitl.parameters import handle_param_message
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.setpoints import handle_position_target
from orbitscan.sitl.state import Px4State
from orbitscan.sitl.streams import publish

__all__ = ["LinkGate", "Px4Endpoint"]

log = logging.getLogger(__name__)


class LinkGate:
    """What every MAVLink encoder of the SITL writes to: the UDP link, or nothing while a
    fault holds the downlink down."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn
        self.open = True

    def write(self, buf: bytes) -> None:
        if self.open:
            self.conn.write(buf)


class Px4Endpoint:
    """The state machine between MAVLink messages and the simulated quadrotor (either
    dialect; the name is historical).

    ``received`` counts the messages that arrived by type.
    """

    def __init__(
        self,
        sim: Any,
        conn: Any,
        params: SitlParams,
        origin: GeodeticOrigin,
        received: dict[str, int] | None = None,
    ) -> None:
        self.state = Px4State.start(sim, conn, params, origin)
        self._done: set[Any] = set()  # mode-change faults that acted
        self.gate = LinkGate(conn)
        conn.mav.file = self.gate  # every message the endpoint sends passes the gate
        self.q = sim.quad
        self.received = {} if received is None else received

    def link_down(self, kind: str = "drop-link") -> bool:
        """True while a ``drop-link`` (or ``kind``) fault holds the link down."""
        st = self.state
        since_arm = st.t - st.armed_t
        return any(
            f.kind == kind and f.at_s <= since_arm < f.at_s + f.duration_s for f in st.p.faults
        )

    def _mode_faults(self) -> None:
        """``mode-change`` faults: the autopilot switches mode by itself, once, at their time."""
        st = self.state
        for f in st.p.faults:
            if f.kind == "mode-change" and f not in self._done and st.t - st.armed_t >= f.at_s:
                self._done.add(f)
                name = {"POSCTL": "POSCTL", "LOITER": "HOLD"}.get(f.mode, f.mode)
                if st.ardupilot and name == "POSCTL":
                    name = "HOLD"
                log.warning("SITL fault: mode change to %s", f.mode)
                request_mode(st, name)
                if st.ardupilot:
                    st.copter_mode = COPTER_MODES[{"HOLD": "LOITER", "POSCTL": "LOITER"}.get(
                        name, name)]  # fmt: skip

    def tick(self) -> None:
        """Handle what arrived, run the mode, send what is due."""
        st = self.state
        self._mode_faults()
        self.gate.open = not self.link_down("drop-downlink")  # commands still read and done
        if self.link_down():
            while True:  # what arrives is lost, as on a radio link out of range
                try:
                    if st.conn.recv_match(blocking=False) is None:
                        break
                except (ConnectionError, OSError):
                    break
            update_modes(st)
            return
        while True:
            try:
                m = st.conn.recv_match(blocking=False)
            except (ConnectionError, OSError):
                break  # nobody listening yet (ICMP port unreachable on loopback)
            if m is None:
                break
            try:
                self._handle(m)
            except (ArithmeticError, LookupError, ValueError, TypeError, AttributeError) as exc:
                # a malformed message is dropped; the endpoint keeps serving
                log.warning("SITL: %s dropped: %s", m.get_type(), exc)
        update_modes(st)
        publish(st)
        if st.camera is not None:
            st.camera.tick(st)

    def publish(self, force: bool = False) -> None:
        publish(self.state, force)

    def _handle(self, m: Any) -> None:
        st = self.state
        kind = m.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        if kind == "BAD_DATA" or getattr(m, "target_system", 0) not in (0, st.p.system_id):
            return
        if m.get_srcSystem() != st.p.system_id:
            st.gcs_t = st.t  # the data link is alive
        if st.camera is not None and st.camera.handle(st, m):
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            handle_command(st, m)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            handle_position_target(st, m)
        elif kind.startswith("PARAM_"):
            handle_param_message(st, kind, m)
        elif kind.startswith("MISSION_"):
            handle_mission_message(st, kind, m)
        elif kind == "SET_MODE":
            if st.ardupilot:
                set_mode(st, m.base_mode, m.custom_mode)
            else:
                set_mode(st, m.base_mode, m.custom_mode >> 16 & 0xFF, m.custom_mode >> 24 & 0xFF)
        elif kind == "GIMBAL_MANAGER_SET_PITCHYAW" and st.camera is not None:
            st.camera.gimbal_message(st, m)

"""The PX4-like MAVLink endpoint: each tick reads what arrived, hands every message to its
handler (commands.py, setpoints.py, parameters.py, mission.py, modes.py), runs the current mode
and sends the streams that are due (streams.py)."""

from __future__ import annotations

import logging
from typing import Any

from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.sitl.commands import handle_command
from orbitscan.sitl.mission import handle_mission_message
from orbitscan.sitl.modes import set_mode, update_modes
from orbitscan.sitl.parameters import handle_param_message
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.setpoints import handle_position_target
from orbitscan.sitl.state import Px4State
from orbitscan.sitl.streams import publish

__all__ = ["Px4Endpoint"]

log = logging.getLogger(__name__)


class Px4Endpoint:
    """The state machine between MAVLink messages and the simulated quadrotor.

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
        self.q = sim.quad
        self.received = {} if received is None else received

    def tick(self) -> None:
        """Handle what arrived, run the mode, send what is due."""
        st = self.state
        while True:
            try:
                m = st.conn.recv_match(blocking=False)
            except (ConnectionError, OSError):
                break  # nobody listening yet (ICMP port unreachable on loopback)
            if m is None:
                break
            try:
                self._handle(m)
            except (ArithmeticError, ValueError, TypeError, AttributeError) as exc:
                # a malformed message is dropped; the endpoint keeps serving
                log.warning("SITL: %s dropped: %s", m.get_type(), exc)
        update_modes(st)
        publish(st)

    def publish(self, force: bool = False) -> None:
        publish(self.state, force)

    def _handle(self, m: Any) -> None:
        st = self.state
        kind = m.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        if kind == "BAD_DATA" or getattr(m, "target_system", 0) not in (0, st.p.system_id):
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
            set_mode(st, m.custom_mode >> 16 & 0xFF, m.custom_mode >> 24 & 0xFF)

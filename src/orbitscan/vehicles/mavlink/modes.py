"""The autopilot's flight mode, watched: a mode orbitscan did not set means someone else flies.

A pilot's RC take-over (Position, Altitude, Manual, Acro, Stabilized) or the autopilot's own
failsafe (Return, Land, a mission) changes the flight mode without orbitscan asking. From then
on orbitscan sends no command at all, hold and land included: it never switches modes over the
pilot. Mode names are MAVSDK's ``FlightMode`` names (PX4's modes; MAVSDK maps ArduPilot's
Guided to OFFBOARD, Loiter to HOLD, RTL to RETURN_TO_LAUNCH).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ModeWatch"]

# after orbitscan commands the key, the autopilot may report these by itself: PX4 goes from
# TAKEOFF to HOLD (loiter); ArduPilot takes off in GUIDED (MAVSDK: OFFBOARD) and holds in
# LOITER or BRAKE (MAVSDK: HOLD), and stays in GUIDED while orbitscan flies
_FOLLOW_ONS: dict[str, dict[str, tuple[str, ...]]] = {
    "px4": {"TAKEOFF": ("HOLD",), "LAND": ("READY",)},
    "ardupilot": {
        "TAKEOFF": ("OFFBOARD", "HOLD"),
        "HOLD": ("OFFBOARD",),
        "LAND": ("READY",),
    },
}
_NO_NEWS = ("UNKNOWN", "READY")  # reported around arming and disarming; says nothing


@dataclass(slots=True)
class ModeWatch:
    """What orbitscan last commanded and whether the autopilot's mode still agrees.

    >>> w = ModeWatch()
    >>> w.observe("HOLD", armed=True) is None  # before orbitscan commands: the pilot's mode
    True
    >>> w.commanding("OFFBOARD"); w.observe("HOLD", armed=True) is None  # switch not seen yet
    True
    >>> w.observe("OFFBOARD", armed=True) is None
    True
    >>> w.observe("POSCTL", armed=True)
    'POSCTL'
    >>> w.taken_over
    'POSCTL'
    """

    autopilot: str = "px4"  # "px4" or "ardupilot": which modes follow a command by themselves
    commanded: str | None = None  # None: orbitscan has not flown yet (any mode is the pilot's)
    previous: str | None = None  # the mode before the command, reported until the switch
    current: str | None = None
    confirmed: bool = False  # the commanded mode was seen
    taken_over: str | None = None  # the mode someone else set; sticky

    def commanding(self, mode: str) -> None:
        """orbitscan is about to command ``mode`` (ignored after a take-over: it is refused)."""
        if mode != self.commanded and self.taken_over is None:
            self.previous, self.commanded, self.confirmed = self.current, mode, False

    def observe(self, mode: str, *, armed: bool) -> str | None:
        """A mode report; returns the mode when it is a take-over seen now, else None."""
        self.current = mode
        if self.commanded is None or self.taken_over is not None or not armed:
            return None
        if mode == self.commanded:
            self.confirmed = True
            return None
        follow_ons = _FOLLOW_ONS.get(self.autopilot, _FOLLOW_ONS["px4"])
        if mode in follow_ons.get(self.commanded, ()):
            self.confirmed = True
            return None
        if mode in _NO_NEWS or (not self.confirmed and mode in (self.previous, None)):
            return None
        self.taken_over = mode
        return mode

    def message(self) -> str:
        """The sentence for the operator after a take-over."""
        return (
            f"the pilot or the autopilot took over (flight mode {self.taken_over}, orbitscan "
            f"had set {self.commanded}): orbitscan sends no more commands and does not switch "
            "modes; fly the drone with the remote control"
        )

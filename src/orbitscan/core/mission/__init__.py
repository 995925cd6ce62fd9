"""The marker-orbit mission as a pure state machine: ``step(state, observation, params)``.

One call per analysed video frame; the state machine never waits, sleeps or reads a clock. The
controllers, their choices and measured results are described in docs/mission.md.

Modules (they import each other directly; this package re-exports the public names):
``commands`` and ``observation`` (what goes out and comes in), ``params`` (the parameter
groups), ``state`` (the memory), ``step`` (one frame), ``servo`` and ``paper`` (the two
controllers), ``rounds`` (photos, rounds, ball counting, levels, landing) and ``recovery``
(abort, battery, wind, lost markers).
"""

from orbitscan.core.mission.commands import (
    Capture,
    Command,
    Hover,
    Land,
    SetGimbal,
    Stick,
    Velocity,
    Warn,
)
from orbitscan.core.mission.observation import Observation
from orbitscan.core.mission.paper import paper_target_alpha, paper_yaw_response
from orbitscan.core.mission.params import (
    CameraParams,
    ClimbParams,
    MissionParams,
    OdometryParams,
    PaperParams,
    SafetyParams,
    ServoParams,
)
from orbitscan.core.mission.rounds import near_pair
from orbitscan.core.mission.servo import servo_speed_m_s
from orbitscan.core.mission.state import MissionState, initial_state
from orbitscan.core.mission.step import step

__all__ = [
    "CameraParams",
    "Capture",
    "ClimbParams",
    "Command",
    "Hover",
    "Land",
    "MissionParams",
    "MissionState",
    "Observation",
    "OdometryParams",
    "PaperParams",
    "SafetyParams",
    "ServoParams",
    "SetGimbal",
    "Stick",
    "Velocity",
    "Warn",
    "initial_state",
    "near_pair",
    "paper_target_alpha",
    "paper_yaw_response",
    "servo_speed_m_s",
    "step",
]

"""What the PX4-like endpoint knows between two ticks: mode, setpoints, parameters, mission
progress, message periods, and the links to the simulated drone and the MAVLink connection."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.px4 import DEFAULT_PERIODS_S, PX4_MODES

__all__ = ["Px4State", "body_from_world_xy"]


@dataclass(kw_only=True, slots=True)
class Px4State:
    """The endpoint's mutable state; handlers in the sibling modules read and change it."""

    sim: Any  # the SimVehicle: its clock, ``sim.quad`` the drone
    conn: Any  # the pymavlink connection (``conn.mav`` sends)
    p: SitlParams
    origin: GeodeticOrigin
    home_in_world: NDArray[np.float64]  # ENU, where the drone stood at start
    mode: tuple[int, int] = PX4_MODES["HOLD"]
    periods: dict[int, float] = field(default_factory=lambda: dict(DEFAULT_PERIODS_S))
    next_due: dict[int, float] = field(
        default_factory=lambda: dict.fromkeys(DEFAULT_PERIODS_S, 0.0)
    )
    params: dict[str, float] = field(default_factory=dict)  # PX4 parameters (PARAM_*)
    takeoff_target_m: float | None = None
    setpoint: tuple[float, float, float, float] | None = None  # FLU + CCW, heading frame
    setpoint_t: float = -math.inf
    applied: tuple[float, float, float, float] | None = None  # last setpoint given the drone
    gimbal_cmd: tuple[float, float] = (0.0, 0.0)  # degrees, MAVLink signs
    # missions
    mission: list[Any] = field(default_factory=list)
    upload: list[Any] | None = None  # items arriving
    upload_from: tuple[int, int] = (0, 0)
    upload_type: int = 0
    mission_seq: int = 0
    item_started: bool = False
    item_t0: float = 0.0
    reached_t: float = math.inf
    cruise_m_s: float = 0.0

    @classmethod
    def start(cls, sim: Any, conn: Any, p: SitlParams, origin: GeodeticOrigin) -> Px4State:
        """The state at power-up: landed where the drone stands, holding, PX4 defaults."""
        params = {
            "MIS_TAKEOFF_ALT": p.takeoff_alt_m,
            "RTL_RETURN_ALT": p.nav.return_alt_m,
            "COM_OF_LOSS_T": p.offboard_loss_s,
            "MPC_XY_CRUISE": p.nav.cruise_m_s,
        }
        return cls(
            sim=sim,
            conn=conn,
            p=p,
            origin=origin,
            home_in_world=sim.quad.position_estimate.copy(),
            params=params,
            cruise_m_s=params["MPC_XY_CRUISE"],
        )

    @property
    def q(self) -> Any:
        """The simulated drone (a :class:`~orbitscan.sim.drone.quadrotor.Quadrotor`)."""
        return self.sim.quad

    @property
    def t(self) -> float:
        return float(self.sim.t_s)

    def ms(self) -> int:
        """The simulated clock as MAVLink's ``time_boot_ms``."""
        return int(self.t * 1000) & 0xFFFFFFFF

    def enter_hold(self) -> None:
        """PX4's Hold: stop where the drone is."""
        self.mode = PX4_MODES["HOLD"]
        self.applied = None
        if self.q.armed and not self.q.s.landing:
            self.q.set_setpoint(0.0, 0.0, 0.0, 0.0)

    def point_gimbal(self, pitch_deg: float, yaw_deg: float) -> None:
        """A MAVLink gimbal command (degrees; yaw clockwise, FRD) given to the simulator,
        whose gimbal yaw is counter-clockwise."""
        self.q.set_gimbal(math.radians(pitch_deg), -math.radians(yaw_deg))


def body_from_world_xy(yaw: float, vx: float, vy: float) -> tuple[float, float]:
    """A horizontal world (ENU) velocity in the heading frame: (forward, left)."""
    fwd = math.cos(yaw) * vx + math.sin(yaw) * vy
    left = -math.sin(yaw) * vx + math.cos(yaw) * vy
    return fwd, left

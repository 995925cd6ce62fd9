"""What the endpoint knows between two ticks: mode (and, for ArduPilot, the Copter mode shown),
setpoints, parameters, mission progress, message periods, and the links to the simulated drone
and the MAVLink connection."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.sitl.dialect import COPTER_MODES, default_params
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.px4 import DEFAULT_PERIODS_S, PX4_MODES, mav

__all__ = ["Px4State", "body_from_world_xy"]


@dataclass(kw_only=True, slots=True)
class Px4State:
    """The endpoint's mutable state; handlers in the sibling modules read and change it.

    ``mode`` is the behaviour (a ``PX4_MODES`` value) for either dialect; ArduPilot shows
    ``copter_mode`` in its HEARTBEAT, which changes only on request or by a failsafe.
    """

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
    params: dict[str, float] = field(default_factory=dict)  # autopilot parameters (PARAM_*)
    param_types: dict[str, int] = field(default_factory=dict)  # MAV_PARAM_TYPE of each
    copter_mode: int = COPTER_MODES["LOITER"]  # ArduPilot: the mode the HEARTBEAT shows
    boot_unix_s: float = 0.0  # wall-clock time of simulated t = 0 (SYSTEM_TIME, stills, video)
    gcs_t: float = -math.inf  # simulated time of the last message from a ground station
    heartbeat_wall: float = -math.inf  # wall time (monotonic) of the last HEARTBEAT sent
    armed_t: float = math.inf  # simulated time of the first arming
    gcs_lost: bool = False  # the data-link-loss failsafe acted
    # heading in missions: a waypoint's or CONDITION_YAW's yaw (ENU rad), or a region of interest
    yaw_target: float | None = None
    roi_in_world: NDArray[np.float64] | None = None
    trigger_dist_m: float = 0.0  # DO_SET_CAM_TRIGG_DIST: a photo every this many metres
    trigger_from: NDArray[np.float64] | None = None
    camera: Any = None  # the camera and gimbal components (camera.py), None without
    photo_target: int = 0  # a mission's photo item is done once this many photos exist
    takeoff_target_m: float | None = None  # TAKEOFF mode's height above home
    climb_m: float | None = None
    rtl_landing: bool = False  # landing at the end of a return to launch  # a mission's implicit take-off: its height above home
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
        """The state at power-up: landed where the drone stands, holding, the autopilot's
        defaults."""
        specs = default_params(
            p.autopilot,
            takeoff_alt_m=p.takeoff_alt_m,
            return_alt_m=p.nav.return_alt_m,
            loss_s=p.offboard_loss_s,
            cruise_m_s=p.nav.cruise_m_s,
        )
        return cls(
            sim=sim,
            conn=conn,
            p=p,
            origin=origin,
            home_in_world=sim.quad.position_estimate.copy(),
            params={k: float(v.default) for k, v in specs.items()},
            param_types={k: v.type for k, v in specs.items()},
            cruise_m_s=p.nav.cruise_m_s,
        )

    @property
    def ardupilot(self) -> bool:
        return self.p.autopilot == "ardupilot"

    def takeoff_default_m(self) -> float:
        """The take-off height when a command gives none (MIS_TAKEOFF_ALT, PILOT_TKOFF_ALT)."""
        if self.ardupilot:
            h = self.params["PILOT_TKOFF_ALT"] / 100.0
            return h if h > 0 else self.p.takeoff_alt_m
        return self.params["MIS_TAKEOFF_ALT"]

    def setpoint_timeout_s(self) -> float:
        """How long a velocity setpoint lasts (COM_OF_LOSS_T, GUID_TIMEOUT)."""
        return self.params["GUID_TIMEOUT" if self.ardupilot else "COM_OF_LOSS_T"]

    def mission_cruise_m_s(self) -> float:
        """The default mission speed (MPC_XY_CRUISE, WPNAV_SPEED in cm/s)."""
        if self.ardupilot:
            return self.params["WPNAV_SPEED"] / 100.0
        return self.params["MPC_XY_CRUISE"]

    def unix_us(self, t_s: float | None = None) -> int:
        """A simulated time (now by default) on the vehicle's wall clock (us since the epoch)."""
        return round((self.boot_unix_s + (self.t if t_s is None else t_s)) * 1e6)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_WARNING) -> None:
        """Tell the ground station why (STATUSTEXT, at most 50 characters)."""
        with contextlib.suppress(OSError):
            self.conn.mav.statustext_send(severity, text.encode()[:50])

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

"""What the simulated drone holds between two steps: command, references, holds, estimator
biases, gimbal and battery (mutable; the parameters are in params.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["DroneState", "Setpoint"]


@dataclass(kw_only=True, slots=True)
class Setpoint:
    forward: float = 0.0
    left: float = 0.0
    up: float = 0.0
    yaw_rate: float = 0.0  # CCW


@dataclass(kw_only=True, slots=True)
class DroneState:
    armed: bool = False
    landing: bool = False
    forced_landing: bool = False
    takeoff_alt: float | None = None
    cmd: Setpoint = field(default_factory=Setpoint)
    # execution-error-distorted command in the heading frame
    eff_fwd: float = 0.0
    eff_left: float = 0.0
    eff_up: float = 0.0
    eff_yaw_rate: float = 0.0
    # ramped references
    ref_vx: float = 0.0  # world
    ref_vy: float = 0.0
    ref_vz: float = 0.0
    ref_r: float = 0.0
    yaw_ref: float = 0.0  # in the estimate's frame
    # the reference as the airframe can follow it: rdot through the rotor lag (motor_tau_s)
    yaw_acc_m: float = 0.0
    yaw_rate_m: float = 0.0
    yaw_m: float = 0.0
    hold_xy: tuple[float, float] | None = None
    brake_s: float = 0.0  # time braking with the sticks centred, before the hold point
    hold_z: float | None = None
    integ: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    battery_frac: float = 1.0
    energy_used_wh: float = 0.0
    gimbal_pitch: float = 0.0
    gimbal_pitch_target: float = 0.0
    gimbal_yaw: float = 0.0
    # fed-forward pitch and yaw rates (rad/s): the setpoint moves on at them between commands
    gimbal_rates: tuple[float, float] = (0.0, 0.0)
    gimbal_world_yaw: float = 0.0  # the yaw the gimbal holds (GimbalParams.yaw_hold; rad ENU)
    gimbal_jitter: list[float] = field(default_factory=lambda: [0.0, 0.0])
    pos_bias: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    pos_bias_raw: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_bias: float = 0.0

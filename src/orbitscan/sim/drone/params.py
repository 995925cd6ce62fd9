"""The drone's parameter sets: airframe, autopilot, execution error, estimator, gimbal, battery."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "MAX_YAW_BIAS_RATE",
    "BatteryParams",
    "ControllerParams",
    "EstimatorParams",
    "ExecutionErrorParams",
    "G",
    "GimbalParams",
    "QuadrotorParams",
]

G = 9.81
MAX_YAW_BIAS_RATE = math.radians(60.0) / 60.0  # rad/s: a compass drifting 60 deg a minute


@dataclass(frozen=True, kw_only=True, slots=True)
class QuadrotorParams:
    """A Phantom 4 class airframe (published mass 1.38 kg, 350 mm diagonal)."""

    mass_kg: float = 1.38
    arm_m: float = 0.175  # centre to rotor (350 mm diagonal / 2)
    inertia_kg_m2: tuple[float, float, float] = (0.0145, 0.0145, 0.026)
    max_thrust_n: float = 8.0  # per rotor: thrust/weight ~2.4
    motor_tau_s: float = 0.03  # rotor speed-up lag
    yaw_moment_m: float = 0.016  # reaction torque per newton of thrust
    cd_area_xy_m2: float = 0.04  # drag area sideways: ~20 m/s at 35 deg tilt
    cd_area_z_m2: float = 0.09
    air_density_kg_m3: float = 1.225
    leg_height_m: float = 0.12  # CG above the ground when landed
    camera_offset_in_body: tuple[float, float, float] = (0.06, 0.0, -0.09)

    def __post_init__(self) -> None:
        if self.mass_kg <= 0 or self.arm_m <= 0 or self.max_thrust_n <= 0:
            raise ValueError("mass_kg, arm_m and max_thrust_n must be > 0")
        if 4 * self.max_thrust_n <= self.mass_kg * G * 1.2:
            raise ValueError("max_thrust_n too small to hover with margin (need 4*T > 1.2*m*g)")
        if self.motor_tau_s <= 0:
            raise ValueError("motor_tau_s must be > 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class ControllerParams:
    """Velocity-mode autopilot limits and gains (DJI Phantom 4 P-mode class)."""

    max_speed_xy_m_s: float = 16.0  # issue: max 16 m/s horizontal
    max_up_m_s: float = 6.0
    max_down_m_s: float = 4.0
    max_yaw_rate: float = math.radians(250.0)  # issue: up to 250 deg/s
    accel_xy_m_s2: float = 4.0  # setpoint ramp: smooth starts and stops
    accel_z_m_s2: float = 3.0
    # Yaw-rate reference: a first-order lag of the stick (yaw_rate_tau_s), its acceleration
    # bounded by yaw_accel. A linear lag turns a short stick by its whole angle (rate x time),
    # as a ramp does not; 250 deg/s^2 leaves half of the airframe's rotor-drag yaw authority
    # (~480 deg/s^2 at hover) to the attitude loop.
    yaw_accel: float = math.radians(250.0)
    yaw_rate_tau_s: float = 0.05
    kp_vel: float = 2.2  # 1/s: velocity loop
    ki_vel: float = 0.8  # 1/s^2
    integral_accel_m_s2: float = 3.0  # the velocity loop's integral term is capped at this
    kp_pos: float = 1.0  # 1/s: position hold when the sticks are centred
    # The brake holds where the drone stops: the hold point is taken when the braking drone's
    # speed falls under hold_capture_m_s (at its predicted stopping point), or after
    # hold_capture_s of braking if gusts keep it from ever being that slow.
    hold_capture_m_s: float = 0.05
    hold_capture_s: float = 0.5
    kp_alt: float = 1.5
    max_hold_speed_m_s: float = 2.0
    alt_hold_capture_m_s: float = 0.2  # the altitude hold point is taken under this climb rate
    max_alt_hold_m_s: float = 1.0  # climb rate the altitude hold commands at most
    max_tilt: float = math.radians(35.0)
    # Collective thrust floor, as a fraction of the weight: a fast commanded descent never
    # turns the rotors off, so the thrust direction stays defined and the attitude controlled.
    min_thrust_frac: float = 0.2
    att_omega: float = 14.0  # rad/s natural frequency of the attitude loop
    att_zeta: float = 0.75
    # Yaw is the slow axis of a quadrotor (rotor drag torque only): a lower bandwidth, well
    # damped, so the rotor lag (motor_tau_s) does not turn a yaw-rate step into an overshoot.
    yaw_omega: float = 7.0
    yaw_zeta: float = 1.0
    takeoff_speed_m_s: float = 2.0
    land_speed_m_s: float = 1.0
    land_slow_height_m: float = 1.0  # below this height the descent slows ...
    land_slow_frac: float = 0.5  # ... to this fraction of land_speed_m_s
    ground_thrust_frac: float = 0.5  # landing, legs on the ground: thrust capped (x weight)
    in_air_height_m: float = 0.05  # above this height the drone is in the air (integrators run)
    touchdown_height_m: float = 0.02  # landing: disarmed below this height ...
    touchdown_speed_m_s: float = 0.2  # ... when slower than this vertically

    def __post_init__(self) -> None:
        for name in (
            "max_speed_xy_m_s",
            "max_yaw_rate",
            "accel_xy_m_s2",
            "yaw_accel",
            "yaw_rate_tau_s",
            "kp_vel",
            "att_omega",
            "yaw_omega",
            "hold_capture_m_s",
            "integral_accel_m_s2",
            "alt_hold_capture_m_s",
            "max_alt_hold_m_s",
            "land_slow_frac",
            "ground_thrust_frac",
            "in_air_height_m",
            "touchdown_height_m",
            "touchdown_speed_m_s",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if not 0 < self.max_tilt < math.radians(70):
            raise ValueError("max_tilt must be in (0, 70 deg)")
        if not 0 <= self.min_thrust_frac < 1:
            raise ValueError(f"min_thrust_frac must be in [0, 1), got {self.min_thrust_frac}")
        if self.land_slow_frac > 1:
            raise ValueError(f"land_slow_frac must be in (0, 1], got {self.land_slow_frac}")


@dataclass(frozen=True, kw_only=True, slots=True)
class ExecutionErrorParams:
    """Per-command errors: relative gain std = base + slope * intensity; direction std likewise."""

    gain_base: float = 0.01
    gain_per_m_s: float = 0.025  # +2.5 % std per m/s commanded
    dir_base: float = math.radians(0.3)
    dir_per_m_s: float = math.radians(0.8)
    yaw_gain_base: float = 0.01
    yaw_gain_per_rad_s: float = 0.06

    def __post_init__(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class EstimatorParams:
    """The drone's own state estimate: slowly wandering position bias (GNSS/vision), compass
    bias, and white noise on what telemetry reports."""

    pos_bias_std_m: float = 0.15
    pos_bias_time_s: float = 40.0
    pos_bias_smooth_s: float = 4.0  # low-pass of the bias: no step-to-step jitter
    alt_bias_std_m: float = 0.05
    yaw_bias_std: float = math.radians(0.5)
    yaw_bias_time_s: float = 60.0
    yaw_bias_mean: float = 0.0  # rad: a constant compass bias the wandering one is around
    # rad/s: the compass's mean bias runs on at this rate from the start (a drifting compass)
    yaw_bias_rate: float = 0.0
    pos_noise_m: float = 0.02
    velocity_noise_m_s: float = 0.02
    height_noise_m: float = 0.01  # on the reported height above ground
    yaw_noise: float = math.radians(0.1)
    gimbal_noise: float = math.radians(0.05)

    def __post_init__(self) -> None:
        for name in ("pos_bias_time_s", "pos_bias_smooth_s", "yaw_bias_time_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 s, got {getattr(self, name)}")
        for name in (
            "pos_bias_std_m",
            "alt_bias_std_m",
            "yaw_bias_std",
            "pos_noise_m",
            "velocity_noise_m_s",
            "height_noise_m",
            "yaw_noise",
            "gimbal_noise",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not abs(self.yaw_bias_mean) <= math.pi:
            raise ValueError(f"yaw_bias_mean must be in [-pi, pi] rad, got {self.yaw_bias_mean}")
        if not abs(self.yaw_bias_rate) <= MAX_YAW_BIAS_RATE:
            raise ValueError(
                f"yaw_bias_rate must be in [-{MAX_YAW_BIAS_RATE:.5f}, {MAX_YAW_BIAS_RATE:.5f}] "
                f"rad/s (60 deg/min), got {self.yaw_bias_rate}"
            )


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalParams:
    pitch_rate: float = math.radians(90.0)
    min_pitch: float = math.radians(-90.0)
    max_pitch: float = math.radians(30.0)
    jitter_std: float = math.radians(0.03)  # residual of the stabilisation
    jitter_time_s: float = 0.2
    # The yaw axis: False, the camera turns with the body's heading (plus the commanded gimbal
    # yaw); True, a 3-axis gimbal that takes the world yaw of its last command (the body's
    # heading then plus the commanded angle) and turns on from it with the autopilot's heading
    # reference and the fed-forward rate: the body's yaw wobble does not reach the camera.
    yaw_hold: bool = False

    def __post_init__(self) -> None:
        if not self.pitch_rate > 0:
            raise ValueError(f"pitch_rate must be > 0 rad/s, got {self.pitch_rate}")
        if not self.min_pitch < self.max_pitch:
            raise ValueError(f"need min_pitch < max_pitch, got {self.min_pitch}, {self.max_pitch}")
        if self.jitter_std < 0 or not self.jitter_time_s > 0:
            raise ValueError("jitter_std must be >= 0 and jitter_time_s > 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class BatteryParams:
    capacity_wh: float = 81.3  # Phantom 4 battery
    hover_power_w: float = 174.0  # 81.3 Wh / 28 min
    reserve_frac: float = 0.0  # forced landing when the charge falls to this
    # Power = hover_power_w * (induced * (thrust / weight)^1.5 + constant): the induced power
    # of momentum theory, and a part that does not grow with thrust.
    induced_power_frac: float = 0.95
    constant_power_frac: float = 0.05

    def __post_init__(self) -> None:
        if self.capacity_wh <= 0 or self.hover_power_w <= 0:
            raise ValueError("capacity_wh and hover_power_w must be > 0")
        if self.induced_power_frac < 0 or self.constant_power_frac < 0:
            raise ValueError("induced_power_frac and constant_power_frac must be >= 0")

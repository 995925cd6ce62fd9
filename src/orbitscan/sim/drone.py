"""Quadrotor dynamics in MuJoCo with a commercial-autopilot velocity-mode controller.

The body is a rigid free body with four rotor thrust actuators (first-order motor lag), quadratic
aerodynamic drag against the air (mean wind + Gauss-Markov gusts), and a cascaded controller:
stick setpoints (velocity and yaw rate) are rate-limited like a DJI "P-mode" autopilot, tracked by
a PI velocity loop on the drone's own (biased) state estimate, turned into a thrust vector and an
attitude, and the attitude is tracked by a geometric PD law whose torques are mixed to the rotors.
The yaw-rate reference is a first-order lag of the stick (a short stick turns by its whole angle),
fed forward as acceleration, and the attitude loop tracks it as the lagging rotors can deliver it
(no overshoot past the stop). Sticks centred means brake, then hold position (at the point where
the drone stopped, not one it passed while braking) and altitude.

Execution error grows with command intensity (the seed paper tuned its stick values because
"more intense actions lead to bigger uncertainties"): every new setpoint draws a gain error and a
direction error whose spread grows linearly with the commanded speed / yaw rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BatteryParams",
    "ControllerParams",
    "EstimatorParams",
    "ExecutionErrorParams",
    "GimbalParams",
    "Gusts",
    "Quadrotor",
    "QuadrotorParams",
    "drone_mjcf",
]

G = 9.81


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
    kp_pos: float = 1.0  # 1/s: position hold when the sticks are centred
    # The brake holds where the drone stops: the hold point is taken when the braking drone's
    # speed falls under hold_capture_m_s (at its predicted stopping point), or after
    # hold_capture_s of braking if gusts keep it from ever being that slow.
    hold_capture_m_s: float = 0.05
    hold_capture_s: float = 0.5
    kp_alt: float = 1.5
    max_hold_speed_m_s: float = 2.0
    max_tilt: float = math.radians(35.0)
    att_omega: float = 14.0  # rad/s natural frequency of the attitude loop
    att_zeta: float = 0.75
    # Yaw is the slow axis of a quadrotor (rotor drag torque only): a lower bandwidth, well
    # damped, so the rotor lag (motor_tau_s) does not turn a yaw-rate step into an overshoot.
    yaw_omega: float = 7.0
    yaw_zeta: float = 1.0
    takeoff_speed_m_s: float = 2.0
    land_speed_m_s: float = 1.0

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
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if not 0 < self.max_tilt < math.radians(70):
            raise ValueError("max_tilt must be in (0, 70 deg)")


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
    pos_noise_m: float = 0.02
    yaw_noise: float = math.radians(0.1)
    gimbal_noise: float = math.radians(0.05)


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalParams:
    pitch_rate: float = math.radians(90.0)
    min_pitch: float = math.radians(-90.0)
    max_pitch: float = math.radians(30.0)
    jitter_std: float = math.radians(0.03)  # residual of the stabilisation
    jitter_time_s: float = 0.2


@dataclass(frozen=True, kw_only=True, slots=True)
class BatteryParams:
    capacity_wh: float = 81.3  # Phantom 4 battery
    hover_power_w: float = 174.0  # 81.3 Wh / 28 min
    reserve_frac: float = 0.0  # forced landing when the charge falls to this

    def __post_init__(self) -> None:
        if self.capacity_wh <= 0 or self.hover_power_w <= 0:
            raise ValueError("capacity_wh and hover_power_w must be > 0")


class Gusts:
    """Turbulence as independent first-order Gauss-Markov processes per axis (exact discrete
    update), std ``std_m_s`` horizontally, ``vertical_frac`` of it vertically."""

    def __init__(
        self, std_m_s: float, time_s: float, vertical_frac: float, rng: np.random.Generator
    ) -> None:
        self.std = np.array([std_m_s, std_m_s, std_m_s * vertical_frac])
        self.time_s = time_s
        self.rng = rng
        self.value = self.std * rng.standard_normal(3)

        self._dt: float | None = None
        self._coef = (1.0, 0.0)
        self._v = self.value.tolist()
        self._std = self.std.tolist()

    def set_dt(self, dt_s: float) -> None:
        a = math.exp(-dt_s / self.time_s)
        self._coef = (a, math.sqrt(1.0 - a * a))

    def step_with(self, n0: float, n1: float, n2: float) -> list[float]:
        """Advance one step with the given standard normals; returns the gust (m/s, ENU)."""
        a, k = self._coef
        v, sd = self._v, self._std
        v[0] = a * v[0] + k * sd[0] * n0
        v[1] = a * v[1] + k * sd[1] * n1
        v[2] = a * v[2] + k * sd[2] * n2
        return v


def drone_mjcf(p: QuadrotorParams, name: str = "drone") -> tuple[str, str]:
    """MJCF fragments (worldbody body, actuators) for the airframe; visual geoms in group 3."""
    a = p.arm_m / math.sqrt(2.0)
    ix, iy, iz = p.inertia_kg_m2
    rotors = []
    acts = []
    # X layout: front-left, back-left, back-right, front-right; spin alternates.
    for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        spin = 1.0 if i % 2 == 0 else -1.0
        x, y = sx * a, sy * a
        rotors.append(
            f'<site name="rotor{i}" pos="{x} {y} 0.03" size="0.01"/>'
            f'<geom type="cylinder" size="0.12 0.004" pos="{x} {y} 0.035" rgba="0.8 0.8 0.8 0.5" '
            f'contype="0" conaffinity="0" group="3" mass="0"/>'
            f'<geom type="capsule" fromto="0 0 0 {x} {y} 0.01" size="0.012" rgba="0.95 0.95 0.95 1" '
            f'contype="0" conaffinity="0" group="3" mass="0"/>'
        )
        acts.append(
            f'<general name="{name}_rotor{i}" site="rotor{i}" gear="0 0 1 0 0 {spin * p.yaw_moment_m}" '
            f'dyntype="filter" dynprm="{p.motor_tau_s}" ctrllimited="true" '
            f'ctrlrange="0 {p.max_thrust_n}"/>'
        )
    h = p.leg_height_m
    legs = "".join(
        f'<geom type="sphere" size="0.015" pos="{lx} {ly} {-h + 0.015}" group="3" mass="0" '
        f'rgba="0.3 0.3 0.3 1" friction="1.0 0.01 0.001"/>'
        for lx, ly in ((0.09, 0.08), (0.09, -0.08), (-0.09, 0.08), (-0.09, -0.08))
    )
    body = (
        f'<body name="{name}" pos="0 0 {h}">'
        f'<freejoint name="{name}_free"/>'
        f'<inertial pos="0 0 0" mass="{p.mass_kg}" diaginertia="{ix} {iy} {iz}"/>'
        f'<geom type="box" size="0.1 0.07 0.05" rgba="0.95 0.95 0.95 1" group="3" mass="0"/>'
        f"{''.join(rotors)}{legs}"
        f'<site name="{name}_camera" pos="{" ".join(str(v) for v in p.camera_offset_in_body)}" '
        f'size="0.01"/>'
        f"</body>"
    )
    return body, "".join(acts)


def _quat_to_mat(w: float, x: float, y: float, z: float) -> NDArray[np.float64]:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _quat_to_rows(w: float, x: float, y: float, z: float) -> list[list[float]]:
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def _ramp(current: float, target: float, max_step: float) -> float:
    d = target - current
    if d > max_step:
        return current + max_step
    if d < -max_step:
        return current - max_step
    return target


@dataclass(kw_only=True, slots=True)
class _Setpoint:
    forward: float = 0.0
    left: float = 0.0
    up: float = 0.0
    yaw_rate: float = 0.0  # CCW


@dataclass(kw_only=True, slots=True)
class _State:
    armed: bool = False
    landing: bool = False
    forced_landing: bool = False
    takeoff_alt: float | None = None
    cmd: _Setpoint = field(default_factory=_Setpoint)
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
    gimbal_jitter: list[float] = field(default_factory=lambda: [0.0, 0.0])
    pos_bias: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    pos_bias_raw: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_bias: float = 0.0


class Quadrotor:
    """The drone inside a MuJoCo model: controller, wind, estimator, gimbal, battery.

    ``step()`` advances one physics step. All randomness comes from ``rng``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        rng: np.random.Generator,
        params: QuadrotorParams | None = None,
        controller: ControllerParams | None = None,
        errors: ExecutionErrorParams | None = None,
        estimator: EstimatorParams | None = None,
        gimbal: GimbalParams | None = None,
        battery: BatteryParams | None = None,
        wind_mean_in_world: NDArray[np.float64] | None = None,
        gust_std_m_s: float = 0.0,
        gust_time_s: float = 3.0,
        gust_vertical_frac: float = 0.3,
        name: str = "drone",
        control_every: int = 2,
    ) -> None:
        self.model = model
        self.data = data
        self.rng = rng
        self.p = params or QuadrotorParams()
        self.c = controller or ControllerParams()
        self.e = errors or ExecutionErrorParams()
        self.est = estimator or EstimatorParams()
        self.g = gimbal or GimbalParams()
        self.b = battery or BatteryParams()
        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_free")
        self.qpos_adr = int(model.jnt_qposadr[jid])
        self.qvel_adr = int(model.jnt_dofadr[jid])
        self.act_ids = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_rotor{i}")
            for i in range(4)
        ]
        self.dt = float(model.opt.timestep)
        if control_every < 1:
            raise ValueError(f"control_every must be >= 1, got {control_every}")
        self.control_every = control_every
        self.dt_control = self.dt * control_every
        self._k = 0
        self.wind_mean = (
            np.zeros(3) if wind_mean_in_world is None else np.asarray(wind_mean_in_world, float)
        )
        self.gusts = Gusts(gust_std_m_s, gust_time_s, gust_vertical_frac, rng)
        self.gusts.set_dt(self.dt_control)
        self._wind_mean = self.wind_mean.tolist()
        w0 = self.wind_mean + self.gusts.value
        self._wind = (float(w0[0]), float(w0[1]), float(w0[2]))
        self.s = _State()
        self.s.pos_bias = (
            rng.standard_normal(3)
            * [self.est.pos_bias_std_m, self.est.pos_bias_std_m, self.est.alt_bias_std_m]
        ).tolist()
        self.s.pos_bias_raw = list(self.s.pos_bias)
        self.s.yaw_bias = float(rng.standard_normal()) * self.est.yaw_bias_std
        self._build_mixer()
        self._act_adr = [int(self.model.actuator_actadr[a]) for a in self.act_ids]
        self._noise: list[list[float]] = []
        self._noise_i = 0
        a = math.exp(-self.dt_control / self.est.pos_bias_time_s)
        ay = math.exp(-self.dt_control / self.est.yaw_bias_time_s)
        self._bias_lp = 1.0 - math.exp(-self.dt_control / self.est.pos_bias_smooth_s)
        self._est_coef = (a, math.sqrt(1 - a * a), ay, math.sqrt(1 - ay * ay))
        aj = math.exp(-self.dt_control / self.g.jitter_time_s)
        self._jit_coef = (aj, math.sqrt(1 - aj * aj))
        self._tan_tilt = math.tan(self.c.max_tilt)
        self._kr = self.c.att_omega**2
        self._kw = 2.0 * self.c.att_zeta * self.c.att_omega
        self._kr_yaw = self.c.yaw_omega**2
        self._yaw_lp = 1.0 - math.exp(-self.dt_control / self.c.yaw_rate_tau_s)
        self._motor_lp = 1.0 - math.exp(-self.dt_control / self.p.motor_tau_s)
        self._kw_yaw = 2.0 * self.c.yaw_zeta * self.c.yaw_omega

    # --- setup -----------------------------------------------------------------------------
    def _build_mixer(self) -> None:
        a = self.p.arm_m / math.sqrt(2.0)
        rows = []
        for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
            spin = 1.0 if i % 2 == 0 else -1.0
            x, y = sx * a, sy * a
            # thrust, roll torque (y*f), pitch torque (-x*f), yaw torque (spin*k*f)
            rows.append([1.0, y, -x, spin * self.p.yaw_moment_m])
        self.mix_inv = np.linalg.inv(np.array(rows).T)
        self._mix = self.mix_inv.tolist()

    def place(self, position_in_world: NDArray[np.float64], yaw: float) -> None:
        """Put the landed drone at a ground position (z is set from the legs) and heading."""
        q = self.qpos_adr
        self.data.qpos[q : q + 3] = [
            position_in_world[0],
            position_in_world[1],
            self.p.leg_height_m,
        ]
        self.data.qpos[q + 3 : q + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        self.data.qvel[self.qvel_adr : self.qvel_adr + 6] = 0.0
        self.s.yaw_ref = yaw + self.s.yaw_bias
        self._reset_yaw_model()
        mujoco.mj_forward(self.model, self.data)

    @property
    def wind_now(self) -> NDArray[np.float64]:
        """Air velocity at the drone now (m/s, ENU): mean wind plus gust."""
        return np.array(self._wind)

    # --- true state ------------------------------------------------------------------------
    @property
    def position(self) -> NDArray[np.float64]:
        q = self.qpos_adr
        return self.data.qpos[q : q + 3].copy()

    @property
    def velocity(self) -> NDArray[np.float64]:
        v = self.qvel_adr
        return self.data.qvel[v : v + 3].copy()

    @property
    def rotation(self) -> NDArray[np.float64]:
        q = self.qpos_adr
        w, x, y, z = self.data.qpos[q + 3 : q + 7]
        return _quat_to_mat(w, x, y, z)

    @property
    def omega_body(self) -> NDArray[np.float64]:
        v = self.qvel_adr
        return self.data.qvel[v + 3 : v + 6].copy()

    @property
    def yaw(self) -> float:
        r = self.rotation
        return math.atan2(r[1, 0], r[0, 0])

    def pitch_roll(self) -> tuple[float, float]:
        """Body pitch (nose up +) and roll (right wing down +), radians."""
        r = self.rotation
        pitch = -math.asin(max(-1.0, min(1.0, r[2, 0])))
        roll = math.atan2(r[2, 1], r[2, 2])
        return pitch, roll

    @property
    def height_agl_m(self) -> float:
        return float(self.data.qpos[self.qpos_adr + 2]) - self.p.leg_height_m

    @property
    def in_air(self) -> bool:
        return self.height_agl_m > 0.05

    @property
    def armed(self) -> bool:
        return self.s.armed

    # --- estimate (what the drone believes) -------------------------------------------------
    @property
    def position_estimate(self) -> NDArray[np.float64]:
        return self.position + np.asarray(self.s.pos_bias)

    @property
    def yaw_estimate(self) -> float:
        return self.yaw + self.s.yaw_bias

    # --- commands --------------------------------------------------------------------------
    def arm(self) -> None:
        self.s.armed = True
        self.s.landing = False
        self.s.integ = [0.0, 0.0, 0.0]
        self.s.yaw_ref = self.yaw_estimate
        self._reset_yaw_model()
        self.s.hold_xy = None
        self.s.brake_s = 0.0
        self.s.hold_z = None

    def _reset_yaw_model(self) -> None:
        s = self.s
        s.ref_r = s.yaw_acc_m = s.yaw_rate_m = 0.0
        s.yaw_m = s.yaw_ref

    def command_takeoff(self, height_m: float) -> None:
        self.arm()
        self.s.takeoff_alt = height_m + self.p.leg_height_m + self.s.pos_bias[2]
        self.s.cmd = _Setpoint()
        self._distort(self.s.cmd)

    def command_land(self) -> None:
        self.s.landing = True
        self.s.takeoff_alt = None
        self.s.cmd = _Setpoint()
        self._distort(self.s.cmd)

    def set_setpoint(self, forward: float, left: float, up: float, yaw_rate: float) -> None:
        """Body-heading-frame velocity setpoint (FLU, m/s) and CCW yaw rate (rad/s), clamped."""
        c = self.c
        sp = math.hypot(forward, left)
        if sp > c.max_speed_xy_m_s:
            forward, left = forward * c.max_speed_xy_m_s / sp, left * c.max_speed_xy_m_s / sp
        up = min(max(up, -c.max_down_m_s), c.max_up_m_s)
        yaw_rate = min(max(yaw_rate, -c.max_yaw_rate), c.max_yaw_rate)
        self.s.cmd = _Setpoint(forward=forward, left=left, up=up, yaw_rate=yaw_rate)
        if forward or left or up:
            self.s.takeoff_alt = None
        self._distort(self.s.cmd)

    def _distort(self, cmd: _Setpoint) -> None:
        """Draw this command's execution error (std grows with its intensity)."""
        e = self.e
        speed = math.sqrt(cmd.forward**2 + cmd.left**2 + cmd.up**2)
        gain = 1.0 + self.rng.normal(0.0, e.gain_base + e.gain_per_m_s * speed)
        ang = self.rng.normal(0.0, e.dir_base + e.dir_per_m_s * speed)
        ca, sa = math.cos(ang), math.sin(ang)
        self.s.eff_fwd = gain * (ca * cmd.forward - sa * cmd.left)
        self.s.eff_left = gain * (sa * cmd.forward + ca * cmd.left)
        self.s.eff_up = gain * cmd.up
        ygain = 1.0 + self.rng.normal(
            0.0, e.yaw_gain_base + e.yaw_gain_per_rad_s * abs(cmd.yaw_rate)
        )
        self.s.eff_yaw_rate = ygain * cmd.yaw_rate

    def set_gimbal(self, pitch: float, yaw: float = 0.0) -> None:
        self.s.gimbal_pitch_target = min(max(pitch, self.g.min_pitch), self.g.max_pitch)
        self.s.gimbal_yaw = yaw

    @property
    def holding(self) -> bool:
        """The autopilot's hover state: braked to its hold point, yaw reference at rest."""
        s = self.s
        return s.hold_xy is not None and abs(s.ref_r) < 1e-3 and abs(s.yaw_rate_m) < 1e-3

    @property
    def gimbal_settled(self) -> bool:
        return abs(self.s.gimbal_pitch - self.s.gimbal_pitch_target) < 1e-6

    # --- the step --------------------------------------------------------------------------
    # The hot path is written with Python floats: numpy's per-call overhead on 3-vectors would
    # make the physics slower than 50x real time.
    def _normals(self) -> list[float]:
        """Nine standard normals for this step, drawn from the rng in blocks (deterministic)."""
        if self._noise_i >= len(self._noise):
            self._noise = self.rng.standard_normal((512, 9)).tolist()
            self._noise_i = 0
        row = self._noise[self._noise_i]
        self._noise_i += 1
        return row

    def step(self) -> None:
        """One MuJoCo step; the controller, wind, estimator, gimbal and battery update every
        ``control_every`` steps (zero-order hold in between, like a real flight controller)."""
        s = self.s
        if self._k % self.control_every == 0:
            self._control_tick()
        self._k += 1
        mujoco.mj_step(self.model, self.data)
        if (
            s.landing
            and self.height_agl_m < 0.02
            and abs(float(self.data.qvel[self.qvel_adr + 2])) < 0.2
        ):
            s.armed = False
            s.landing = False

    def _control_tick(self) -> None:
        dt = self.dt_control
        s = self.s
        n = self._normals()
        self._update_estimator(n)
        self._update_gimbal(dt, n)
        if s.battery_frac <= self.b.reserve_frac and s.armed and not s.forced_landing:
            s.forced_landing = True
            self.command_land()
        qa, va = self.qpos_adr, self.qvel_adr
        qpos = self.data.qpos[qa : qa + 7].tolist()
        qvel = self.data.qvel[va : va + 6].tolist()
        r = _quat_to_rows(qpos[3], qpos[4], qpos[5], qpos[6])
        if s.armed:
            thrusts = self._control(dt, qpos, qvel, r)
        else:
            thrusts = [0.0, 0.0, 0.0, 0.0]
            s.integ = [0.0, 0.0, 0.0]
        ctrl = self.data.ctrl
        for i, a in enumerate(self.act_ids):
            ctrl[a] = thrusts[i]
        self._apply_drag(n, qvel, r)
        if s.armed:
            # Battery: induced power grows as thrust^1.5 (momentum theory); hover = rated power.
            act = self.data.act
            t = sum(float(act[i]) for i in self._act_adr)
            ratio = max(t, 0.0) / (self.p.mass_kg * G)
            power = self.b.hover_power_w * (0.95 * ratio**1.5 + 0.05)
            s.energy_used_wh += power * dt / 3600.0
            s.battery_frac = max(0.0, 1.0 - s.energy_used_wh / self.b.capacity_wh)

    def _update_estimator(self, n: list[float]) -> None:
        s = self.s
        a, k, ay, ky = self._est_coef
        est = self.est
        # A Gauss-Markov bias seen through a low-pass (the estimator filters its GNSS input):
        # it wanders smoothly instead of jittering from step to step.
        raw = s.pos_bias_raw
        raw[0] = a * raw[0] + k * n[0] * est.pos_bias_std_m
        raw[1] = a * raw[1] + k * n[1] * est.pos_bias_std_m
        raw[2] = a * raw[2] + k * n[2] * est.alt_bias_std_m
        f = self._bias_lp
        b = s.pos_bias
        b[0] += f * (raw[0] - b[0])
        b[1] += f * (raw[1] - b[1])
        b[2] += f * (raw[2] - b[2])
        s.yaw_bias = ay * s.yaw_bias + ky * n[3] * est.yaw_bias_std

    def _update_gimbal(self, dt: float, n: list[float]) -> None:
        s = self.s
        s.gimbal_pitch = _ramp(s.gimbal_pitch, s.gimbal_pitch_target, self.g.pitch_rate * dt)
        a, k = self._jit_coef
        j = s.gimbal_jitter
        j[0] = a * j[0] + k * self.g.jitter_std * n[4]
        j[1] = a * j[1] + k * self.g.jitter_std * n[5]

    def _apply_drag(self, n: list[float], qvel: list[float], r: list[list[float]]) -> None:
        gv = self.gusts.step_with(n[6], n[7], n[8])
        wm = self._wind_mean
        wx, wy, wz = wm[0] + gv[0], wm[1] + gv[1], wm[2] + gv[2]
        self._wind = (wx, wy, wz)
        dx, dy, dz = qvel[0] - wx, qvel[1] - wy, qvel[2] - wz
        # relative air velocity in the body frame (R^T d)
        bx = r[0][0] * dx + r[1][0] * dy + r[2][0] * dz
        by = r[0][1] * dx + r[1][1] * dy + r[2][1] * dz
        bz = r[0][2] * dx + r[1][2] * dy + r[2][2] * dz
        speed = math.sqrt(bx * bx + by * by + bz * bz)
        q = -0.5 * self.p.air_density_kg_m3 * speed
        fx, fy, fz = (
            q * self.p.cd_area_xy_m2 * bx,
            q * self.p.cd_area_xy_m2 * by,
            q * self.p.cd_area_z_m2 * bz,
        )
        xf = self.data.xfrc_applied[self.body_id]
        xf[0] = r[0][0] * fx + r[0][1] * fy + r[0][2] * fz
        xf[1] = r[1][0] * fx + r[1][1] * fy + r[1][2] * fz
        xf[2] = r[2][0] * fx + r[2][1] * fy + r[2][2] * fz

    def _control(
        self, dt: float, qpos: list[float], qvel: list[float], r: list[list[float]]
    ) -> list[float]:
        s, c, p = self.s, self.c, self.p
        b = s.pos_bias
        px, py, pz = qpos[0] + b[0], qpos[1] + b[1], qpos[2] + b[2]  # the drone's estimate
        vx, vy, vz = qvel[0], qvel[1], qvel[2]  # velocity estimate: unbiased (IMU + doppler)
        yaw_true = math.atan2(r[1][0], r[0][0])
        yaw_est = yaw_true + s.yaw_bias
        height = qpos[2] - p.leg_height_m
        in_air = height > 0.05
        # --- references ---
        cy, sy = math.cos(yaw_est), math.sin(yaw_est)
        if s.landing:
            tgt_vx = tgt_vy = 0.0
            tgt_vz = -c.land_speed_m_s if height > 1.0 else -0.5 * c.land_speed_m_s
            yaw_rate_cmd = 0.0
        else:
            tgt_vx = cy * s.eff_fwd - sy * s.eff_left
            tgt_vy = sy * s.eff_fwd + cy * s.eff_left
            tgt_vz = s.eff_up
            yaw_rate_cmd = s.eff_yaw_rate
        step_xy = c.accel_xy_m_s2 * dt
        p0x, p0y, p0z = s.ref_vx, s.ref_vy, s.ref_vz
        s.ref_vx = _ramp(s.ref_vx, tgt_vx, step_xy)
        s.ref_vy = _ramp(s.ref_vy, tgt_vy, step_xy)
        s.ref_vz = _ramp(s.ref_vz, tgt_vz, c.accel_z_m_s2 * dt)
        dr = min(max(self._yaw_lp * (yaw_rate_cmd - s.ref_r), -c.yaw_accel * dt), c.yaw_accel * dt)
        s.ref_r += dr
        s.yaw_ref += s.ref_r * dt
        # Feed-forward yaw acceleration; the feedback tracks the reference as the rotors, lagging
        # by motor_tau_s, can deliver it (else every yaw stick overshot its stop by ~0.4 deg).
        rdot = dr / dt
        s.yaw_acc_m += self._motor_lp * (rdot - s.yaw_acc_m)
        s.yaw_rate_m += s.yaw_acc_m * dt
        s.yaw_m += s.yaw_rate_m * dt
        ax_ff, ay_ff, az_ff = (s.ref_vx - p0x) / dt, (s.ref_vy - p0y) / dt, (s.ref_vz - p0z) / dt
        rvx, rvy, rvz = s.ref_vx, s.ref_vy, s.ref_vz
        # Position hold once the horizontal setpoint has ramped to zero and the drone is slow.
        if tgt_vx == 0.0 and tgt_vy == 0.0 and s.ref_vx == 0.0 and s.ref_vy == 0.0:
            if s.hold_xy is None:
                # Until then the velocity loop brakes (reference 0). Hold where it stops: a
                # hold point taken while it still moves pulls it back over seconds.
                s.brake_s += dt
                speed = math.hypot(vx, vy)
                if speed < c.hold_capture_m_s or s.brake_s >= c.hold_capture_s:
                    k = 0.5 * speed / c.accel_xy_m_s2  # stopping distance v |v| / (2 a)
                    s.hold_xy = (px + k * vx, py + k * vy)
            if s.hold_xy is not None:
                hx = c.kp_pos * (s.hold_xy[0] - px)
                hy = c.kp_pos * (s.hold_xy[1] - py)
                nn = math.hypot(hx, hy)
                if nn > c.max_hold_speed_m_s:
                    hx, hy = hx * c.max_hold_speed_m_s / nn, hy * c.max_hold_speed_m_s / nn
                rvx, rvy = hx, hy
        else:
            s.hold_xy = None
            s.brake_s = 0.0
        if s.takeoff_alt is not None and not s.landing:
            rvz = min(
                max(c.kp_alt * (s.takeoff_alt - pz), -c.takeoff_speed_m_s), c.takeoff_speed_m_s
            )
            az_ff = 0.0
        elif tgt_vz == 0.0 and s.ref_vz == 0.0 and not s.landing:
            if s.hold_z is None and abs(vz) < 0.2:
                s.hold_z = pz
            if s.hold_z is not None:
                rvz = min(max(c.kp_alt * (s.hold_z - pz), -1.0), 1.0)
        else:
            s.hold_z = None
        # --- velocity loop (PI) ---
        ex, ey, ez = rvx - vx, rvy - vy, rvz - vz
        integ = s.integ
        if in_air:
            lim = 3.0 / c.ki_vel
            integ[0] = min(max(integ[0] + ex * dt, -lim), lim)
            integ[1] = min(max(integ[1] + ey * dt, -lim), lim)
            integ[2] = min(max(integ[2] + ez * dt, -lim), lim)
        m = p.mass_kg
        fx = m * (c.kp_vel * ex + c.ki_vel * integ[0] + ax_ff)
        fy = m * (c.kp_vel * ey + c.ki_vel * integ[1] + ay_ff)
        fz = m * (c.kp_vel * ez + c.ki_vel * integ[2] + az_ff + G)
        fz = max(fz, 0.2 * m * G)
        fxy = math.hypot(fx, fy)
        lim = fz * self._tan_tilt
        if fxy > lim:
            fx, fy = fx * lim / fxy, fy * lim / fxy
        # --- attitude: geometric PD on SO(3) (the drone steers its estimated heading) ---
        yaw_cmd = s.yaw_m - s.yaw_bias
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        z0, z1, z2 = fx / fn, fy / fn, fz / fn
        c0, c1 = math.cos(yaw_cmd), math.sin(yaw_cmd)
        # yd = zd x xc, xc = (c0, c1, 0)
        y0, y1, y2 = -z2 * c1, z2 * c0, z0 * c1 - z1 * c0
        yn = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        y0, y1, y2 = y0 / yn, y1 / yn, y2 / yn
        # xd = yd x zd
        x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0
        rd = ((x0, y0, z0), (x1, y1, z1), (x2, y2, z2))  # rows of R_d
        # A = R_d^T R ; e_R = 0.5 vee(A - A^T)
        r0, r1, r2 = r
        d0, d1, d2 = rd

        def a_(i: int, j: int) -> float:
            return d0[i] * r0[j] + d1[i] * r1[j] + d2[i] * r2[j]

        a21, a12, a02, a20, a10, a01 = a_(2, 1), a_(1, 2), a_(0, 2), a_(2, 0), a_(1, 0), a_(0, 1)
        er0 = 0.5 * (a21 - a12)
        er1 = 0.5 * (a02 - a20)
        er2 = 0.5 * (a10 - a01)
        # desired body rate: R^T R_d (0, 0, r_ref) = A^T (0, 0, r_ref)
        wr = s.yaw_rate_m
        a22 = a_(2, 2)
        wd0, wd1, wd2 = a20 * wr, a21 * wr, a22 * wr
        w0, w1, w2 = qvel[3], qvel[4], qvel[5]
        kr, kw = self._kr, self._kw
        ix, iy, iz = p.inertia_kg_m2
        # Without the acceleration feed-forward a yaw-rate step leaves the PD loop behind the
        # reference and it overshoots the stop by ~0.5 deg (a 2 deg stick peaked at 2.5 deg).
        t0 = ix * (-kr * er0 - kw * (w0 - wd0) + a20 * rdot)
        t1 = iy * (-kr * er1 - kw * (w1 - wd1) + a21 * rdot)
        t2 = iz * (-self._kr_yaw * er2 - self._kw_yaw * (w2 - wd2) + a22 * rdot)
        thrust = fx * r[0][2] + fy * r[1][2] + fz * r[2][2]
        if not in_air and s.landing:
            thrust = min(thrust, 0.5 * m * G)
        out = []
        fmax = p.max_thrust_n
        for row in self._mix:
            f = row[0] * thrust + row[1] * t0 + row[2] * t1 + row[3] * t2
            out.append(0.0 if f < 0.0 else (fmax if f > fmax else f))
        return out

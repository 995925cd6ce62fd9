"""The simulated quadrotor inside a MuJoCo model: wind and drag, state estimate, gimbal,
battery, commands, and the step that runs the autopilot (autopilot.py) at its own rate."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from orbitscan.sim.drone.autopilot import VelocityAutopilot, ramp
from orbitscan.sim.drone.params import (
    BatteryParams,
    ControllerParams,
    EstimatorParams,
    ExecutionErrorParams,
    G,
    GimbalParams,
    QuadrotorParams,
)
from orbitscan.sim.drone.state import DroneState, Setpoint

__all__ = ["Gusts", "Quadrotor"]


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


def _quat_to_rows(w: float, x: float, y: float, z: float) -> list[list[float]]:
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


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
        self.s = DroneState()
        self.s.pos_bias = (
            rng.standard_normal(3)
            * [self.est.pos_bias_std_m, self.est.pos_bias_std_m, self.est.alt_bias_std_m]
        ).tolist()
        self.s.pos_bias_raw = list(self.s.pos_bias)
        self.s.yaw_bias = (
            self.est.yaw_bias_mean + float(rng.standard_normal()) * self.est.yaw_bias_std
        )
        self.autopilot = VelocityAutopilot(self.p, self.c, self.dt_control)
        self._act_adr = [int(self.model.actuator_actadr[a]) for a in self.act_ids]
        self._noise: list[list[float]] = []
        self._noise_i = 0
        a = math.exp(-self.dt_control / self.est.pos_bias_time_s)
        ay = math.exp(-self.dt_control / self.est.yaw_bias_time_s)
        self._bias_lp = 1.0 - math.exp(-self.dt_control / self.est.pos_bias_smooth_s)
        self._est_t_s = 0.0  # time the estimator has run (its compass's drift)
        self._est_coef = (a, math.sqrt(1 - a * a), ay, math.sqrt(1 - ay * ay))
        aj = math.exp(-self.dt_control / self.g.jitter_time_s)
        self._jit_coef = (aj, math.sqrt(1 - aj * aj))

    # --- setup -----------------------------------------------------------------------------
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
        return np.array(_quat_to_rows(w, x, y, z))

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
        return self.height_agl_m > self.c.in_air_height_m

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
        self.s.cmd = Setpoint()
        self._distort(self.s.cmd)

    def command_land(self) -> None:
        self.s.landing = True
        self.s.takeoff_alt = None
        self.s.cmd = Setpoint()
        self._distort(self.s.cmd)

    def set_setpoint(self, forward: float, left: float, up: float, yaw_rate: float) -> None:
        """Body-heading-frame velocity setpoint (FLU, m/s) and CCW yaw rate (rad/s), clamped."""
        c = self.c
        sp = math.hypot(forward, left)
        if sp > c.max_speed_xy_m_s:
            forward, left = forward * c.max_speed_xy_m_s / sp, left * c.max_speed_xy_m_s / sp
        up = min(max(up, -c.max_down_m_s), c.max_up_m_s)
        yaw_rate = min(max(yaw_rate, -c.max_yaw_rate), c.max_yaw_rate)
        new = Setpoint(forward=forward, left=left, up=up, yaw_rate=yaw_rate)
        # The same setpoint sent again (a link that streams its setpoint, as MAVLink offboard
        # and DJI virtual stick want) is the same command: its error is not drawn anew.
        same = new == self.s.cmd and not self.s.landing
        self.s.cmd = new
        if forward or left or up:
            self.s.takeoff_alt = None
        self._distort(self.s.cmd, keep=same)

    def _distort(self, cmd: Setpoint, *, keep: bool = False) -> None:
        """Draw this command's execution error (std grows with its intensity); ``keep``: the
        draws are made (the random stream stays the same) but the error in force is kept."""
        e = self.e
        speed = math.sqrt(cmd.forward**2 + cmd.left**2 + cmd.up**2)
        gain = 1.0 + self.rng.normal(0.0, e.gain_base + e.gain_per_m_s * speed)
        ang = self.rng.normal(0.0, e.dir_base + e.dir_per_m_s * speed)
        ygain = 1.0 + self.rng.normal(
            0.0, e.yaw_gain_base + e.yaw_gain_per_rad_s * abs(cmd.yaw_rate)
        )
        if keep:
            return
        ca, sa = math.cos(ang), math.sin(ang)
        self.s.eff_fwd = gain * (ca * cmd.forward - sa * cmd.left)
        self.s.eff_left = gain * (sa * cmd.forward + ca * cmd.left)
        self.s.eff_up = gain * cmd.up
        self.s.eff_yaw_rate = ygain * cmd.yaw_rate

    def set_gimbal(self, pitch: float, yaw: float = 0.0) -> None:
        self.s.gimbal_pitch_target = min(max(pitch, self.g.min_pitch), self.g.max_pitch)
        self.s.gimbal_yaw = yaw
        self.s.gimbal_world_yaw = self.yaw + yaw

    def set_gimbal_rates(self, pitch_rate: float, yaw_rate: float) -> None:
        """Rates (rad/s) the gimbal's pitch and yaw setpoints move on at after each command
        (the angular-velocity feed-forward of a gimbal manager), pitch rate within its limit."""
        r = self.g.pitch_rate
        self.s.gimbal_rates = (min(max(pitch_rate, -r), r), yaw_rate)

    @property
    def holding(self) -> bool:
        """The autopilot's hover state: braked to its hold point, yaw reference at rest."""
        s = self.s
        return s.hold_xy is not None and abs(s.ref_r) < 1e-3 and abs(s.yaw_rate_m) < 1e-3

    @property
    def gimbal_pitch_rate(self) -> float:
        """The gimbal's pitch rate over the coming control tick (rad/s)."""
        s, dt, g = self.s, self.dt_control, self.g
        target = min(max(s.gimbal_pitch_target + s.gimbal_rates[0] * dt, g.min_pitch), g.max_pitch)
        return (ramp(s.gimbal_pitch, target, g.pitch_rate * dt) - s.gimbal_pitch) / dt

    def gimbal_yaw_rate(self, heading_rate: float) -> float:
        """The gimbal's yaw rate relative to the body (rad/s) while the body's heading turns
        at ``heading_rate``: the fed-forward rate; held, plus the heading reference's rate
        less the heading's."""
        s = self.s
        return s.gimbal_rates[1] + (s.yaw_rate_m - heading_rate if self.g.yaw_hold else 0.0)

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
            and self.height_agl_m < self.c.touchdown_height_m
            and abs(float(self.data.qvel[self.qvel_adr + 2])) < self.c.touchdown_speed_m_s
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
            thrusts = self.autopilot.thrusts(s, dt, qpos, qvel, r)
        else:
            thrusts = [0.0, 0.0, 0.0, 0.0]
            s.integ = [0.0, 0.0, 0.0]
        ctrl = self.data.ctrl
        for i, a in enumerate(self.act_ids):
            ctrl[a] = thrusts[i]
        self._apply_drag(n, qvel, r)
        if s.armed:
            self._drain_battery(dt)

    def _drain_battery(self, dt: float) -> None:
        # Induced power grows as thrust^1.5 (momentum theory); hover = rated power.
        s, b = self.s, self.b
        act = self.data.act
        t = sum(float(act[i]) for i in self._act_adr)
        ratio = max(t, 0.0) / (self.p.mass_kg * G)
        power = b.hover_power_w * (b.induced_power_frac * ratio**1.5 + b.constant_power_frac)
        s.energy_used_wh += power * dt / 3600.0
        s.battery_frac = max(0.0, 1.0 - s.energy_used_wh / b.capacity_wh)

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
        mean_before = est.yaw_bias_mean + est.yaw_bias_rate * self._est_t_s
        self._est_t_s += self.dt_control
        mean = est.yaw_bias_mean + est.yaw_bias_rate * self._est_t_s
        s.yaw_bias = mean + ay * (s.yaw_bias - mean_before) + ky * n[3] * est.yaw_bias_std

    def _update_gimbal(self, dt: float, n: list[float]) -> None:
        s = self.s
        pr, yr = s.gimbal_rates  # the setpoints move on at the fed-forward rates
        if pr:
            lo, hi = self.g.min_pitch, self.g.max_pitch
            s.gimbal_pitch_target = min(max(s.gimbal_pitch_target + pr * dt, lo), hi)
        if self.g.yaw_hold:
            # the yaw motor turns with the autopilot's heading reference (the turn the body
            # was asked for), not with the body's wobble about it
            s.gimbal_world_yaw += (yr + s.yaw_rate_m) * dt
            s.gimbal_yaw = math.remainder(s.gimbal_world_yaw - self.yaw, math.tau)
        elif yr:
            s.gimbal_yaw += yr * dt
        s.gimbal_pitch = ramp(s.gimbal_pitch, s.gimbal_pitch_target, self.g.pitch_rate * dt)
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

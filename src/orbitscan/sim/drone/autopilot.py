"""The velocity-mode autopilot of the simulated drone (DJI Phantom 4 P-mode class).

One control tick, in order: the stick setpoint (already distorted by its execution error) turned
into world velocity targets, rate-limited into references; position hold when the sticks are
centred (at the point where the drone stopped braking) and altitude hold; a PI velocity loop on
the drone's own (biased) estimate turned into a thrust vector within the tilt limit; a geometric
PD attitude law on SO(3) with the yaw-rate reference fed forward; the mixer to rotor thrusts.

The hot path is written with Python floats: numpy's per-call overhead on 3-vectors would make
the physics slower than 50x real time.
"""

from __future__ import annotations

import math

from orbitscan.sim.drone.airframe import mixer_inverse
from orbitscan.sim.drone.params import ControllerParams, G, QuadrotorParams
from orbitscan.sim.drone.state import DroneState

__all__ = ["VelocityAutopilot", "ramp"]

Vec3 = tuple[float, float, float]
Rows = list[list[float]]


def ramp(current: float, target: float, max_step: float) -> float:
    """``current`` moved towards ``target`` by at most ``max_step``."""
    d = target - current
    if d > max_step:
        return current + max_step
    if d < -max_step:
        return current - max_step
    return target


class VelocityAutopilot:
    """Rotor thrusts for a drone state, every control period ``dt_s``."""

    def __init__(self, params: QuadrotorParams, controller: ControllerParams, dt_s: float) -> None:
        c = controller
        self.p = params
        self.c = controller
        self.mix_inv = mixer_inverse(params)
        self._mix = self.mix_inv.tolist()
        self._tan_tilt = math.tan(c.max_tilt)
        self._kr = c.att_omega**2
        self._kw = 2.0 * c.att_zeta * c.att_omega
        self._kr_yaw = c.yaw_omega**2
        self._yaw_lp = 1.0 - math.exp(-dt_s / c.yaw_rate_tau_s)
        self._motor_lp = 1.0 - math.exp(-dt_s / params.motor_tau_s)
        self._kw_yaw = 2.0 * c.yaw_zeta * c.yaw_omega

    def thrusts(
        self, s: DroneState, dt: float, qpos: list[float], qvel: list[float], r: Rows
    ) -> list[float]:
        """Rotor thrusts (N) from the true state (MuJoCo qpos, qvel; body rotation rows ``r``);
        updates the references and holds in ``s``."""
        c, p = self.c, self.p
        b = s.pos_bias
        pos = (qpos[0] + b[0], qpos[1] + b[1], qpos[2] + b[2])  # the drone's estimate
        vel = (qvel[0], qvel[1], qvel[2])  # velocity estimate: unbiased (IMU + doppler)
        yaw_true = math.atan2(r[1][0], r[0][0])
        yaw_est = yaw_true + s.yaw_bias
        height = qpos[2] - p.leg_height_m
        in_air = height > c.in_air_height_m
        target = self._velocity_target(s, height, yaw_est)
        ax_ff, ay_ff, az_ff, rdot = self._ramp_references(s, dt, target)
        rvx, rvy = self._hold_xy(s, dt, pos, vel, target)
        rvz, az_ff = self._hold_z(s, pos[2], vel[2], target[2], az_ff)
        error = (rvx - vel[0], rvy - vel[1], rvz - vel[2])
        fx, fy, fz = self._force(s, dt, in_air, error, (ax_ff, ay_ff, az_ff))
        t0, t1, t2 = self._torques(s, (fx, fy, fz), r, qvel, rdot)
        thrust = fx * r[0][2] + fy * r[1][2] + fz * r[2][2]
        if not in_air and s.landing:
            thrust = min(thrust, c.ground_thrust_frac * p.mass_kg * G)
        out = []
        fmax = p.max_thrust_n
        for row in self._mix:
            f = row[0] * thrust + row[1] * t0 + row[2] * t1 + row[3] * t2
            out.append(0.0 if f < 0.0 else (fmax if f > fmax else f))
        return out

    def _velocity_target(
        self, s: DroneState, height: float, yaw_est: float
    ) -> tuple[float, float, float, float]:
        """World velocity target (m/s) and CCW yaw-rate command: the stick, or the landing."""
        c = self.c
        cy, sy = math.cos(yaw_est), math.sin(yaw_est)
        if s.landing:
            tgt_vx = tgt_vy = 0.0
            fast = height > c.land_slow_height_m
            tgt_vz = -c.land_speed_m_s if fast else -c.land_slow_frac * c.land_speed_m_s
            return tgt_vx, tgt_vy, tgt_vz, 0.0
        tgt_vx = cy * s.eff_fwd - sy * s.eff_left
        tgt_vy = sy * s.eff_fwd + cy * s.eff_left
        return tgt_vx, tgt_vy, s.eff_up, s.eff_yaw_rate

    def _ramp_references(
        self, s: DroneState, dt: float, target: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float]:
        """Rate-limit the references towards the target; returns the feed-forward accelerations
        (m/s^2, world) and the yaw-rate reference's rate of change."""
        c = self.c
        tgt_vx, tgt_vy, tgt_vz, yaw_rate_cmd = target
        step_xy = c.accel_xy_m_s2 * dt
        p0x, p0y, p0z = s.ref_vx, s.ref_vy, s.ref_vz
        s.ref_vx = ramp(s.ref_vx, tgt_vx, step_xy)
        s.ref_vy = ramp(s.ref_vy, tgt_vy, step_xy)
        s.ref_vz = ramp(s.ref_vz, tgt_vz, c.accel_z_m_s2 * dt)
        dr = min(max(self._yaw_lp * (yaw_rate_cmd - s.ref_r), -c.yaw_accel * dt), c.yaw_accel * dt)
        s.ref_r += dr
        s.yaw_ref += s.ref_r * dt
        # Feed-forward yaw acceleration; the feedback tracks the reference as the rotors, lagging
        # by motor_tau_s, can deliver it (else every yaw stick overshot its stop by ~0.4 deg).
        rdot = dr / dt
        s.yaw_acc_m += self._motor_lp * (rdot - s.yaw_acc_m)
        s.yaw_rate_m += s.yaw_acc_m * dt
        s.yaw_m += s.yaw_rate_m * dt
        return (s.ref_vx - p0x) / dt, (s.ref_vy - p0y) / dt, (s.ref_vz - p0z) / dt, rdot

    def _hold_xy(
        self,
        s: DroneState,
        dt: float,
        pos: Vec3,
        vel: Vec3,
        target: tuple[float, float, float, float],
    ) -> tuple[float, float]:
        """Horizontal velocity reference: the ramped one, or position hold once the horizontal
        setpoint has ramped to zero and the drone has braked."""
        c = self.c
        px, py = pos[0], pos[1]
        vx, vy = vel[0], vel[1]
        if not (target[0] == 0.0 and target[1] == 0.0 and s.ref_vx == 0.0 and s.ref_vy == 0.0):
            s.hold_xy = None
            s.brake_s = 0.0
            return s.ref_vx, s.ref_vy
        if s.hold_xy is None:
            # Until then the velocity loop brakes (reference 0). Hold where it stops: a
            # hold point taken while it still moves pulls it back over seconds.
            s.brake_s += dt
            speed = math.hypot(vx, vy)
            if speed < c.hold_capture_m_s or s.brake_s >= c.hold_capture_s:
                k = 0.5 * speed / c.accel_xy_m_s2  # stopping distance v |v| / (2 a)
                s.hold_xy = (px + k * vx, py + k * vy)
        if s.hold_xy is None:
            return s.ref_vx, s.ref_vy
        hx = c.kp_pos * (s.hold_xy[0] - px)
        hy = c.kp_pos * (s.hold_xy[1] - py)
        nn = math.hypot(hx, hy)
        if nn > c.max_hold_speed_m_s:
            hx, hy = hx * c.max_hold_speed_m_s / nn, hy * c.max_hold_speed_m_s / nn
        return hx, hy

    def _hold_z(
        self, s: DroneState, pz: float, vz: float, tgt_vz: float, az_ff: float
    ) -> tuple[float, float]:
        """Vertical velocity reference and feed-forward: climb to the take-off height, hold the
        altitude with the stick centred, or follow the ramped reference."""
        c = self.c
        if s.takeoff_alt is not None and not s.landing:
            rvz = min(
                max(c.kp_alt * (s.takeoff_alt - pz), -c.takeoff_speed_m_s), c.takeoff_speed_m_s
            )
            return rvz, 0.0
        rvz = s.ref_vz
        if tgt_vz == 0.0 and s.ref_vz == 0.0 and not s.landing:
            if s.hold_z is None and abs(vz) < c.alt_hold_capture_m_s:
                s.hold_z = pz
            if s.hold_z is not None:
                hold = c.max_alt_hold_m_s
                rvz = min(max(c.kp_alt * (s.hold_z - pz), -hold), hold)
        else:
            s.hold_z = None
        return rvz, az_ff

    def _force(self, s: DroneState, dt: float, in_air: bool, e: Vec3, a_ff: Vec3) -> Vec3:
        """The velocity loop (PI, integral capped, frozen on the ground): the thrust vector (N,
        world), at least the thrust floor and within the tilt limit."""
        c = self.c
        ex, ey, ez = e
        integ = s.integ
        if in_air:
            lim = c.integral_accel_m_s2 / c.ki_vel
            integ[0] = min(max(integ[0] + ex * dt, -lim), lim)
            integ[1] = min(max(integ[1] + ey * dt, -lim), lim)
            integ[2] = min(max(integ[2] + ez * dt, -lim), lim)
        m = self.p.mass_kg
        fx = m * (c.kp_vel * ex + c.ki_vel * integ[0] + a_ff[0])
        fy = m * (c.kp_vel * ey + c.ki_vel * integ[1] + a_ff[1])
        fz = m * (c.kp_vel * ez + c.ki_vel * integ[2] + a_ff[2] + G)
        fz = max(fz, c.min_thrust_frac * m * G)
        fxy = math.hypot(fx, fy)
        lim = fz * self._tan_tilt
        if fxy > lim:
            fx, fy = fx * lim / fxy, fy * lim / fxy
        return fx, fy, fz

    def _torques(self, s: DroneState, f: Vec3, r: Rows, qvel: list[float], rdot: float) -> Vec3:
        """Attitude: geometric PD on SO(3) towards the thrust direction and the commanded
        heading (the drone steers its estimated heading); body torques (N m)."""
        fx, fy, fz = f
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
        ix, iy, iz = self.p.inertia_kg_m2
        # Without the acceleration feed-forward a yaw-rate step leaves the PD loop behind the
        # reference and it overshoots the stop by ~0.5 deg (a 2 deg stick peaked at 2.5 deg).
        t0 = ix * (-kr * er0 - kw * (w0 - wd0) + a20 * rdot)
        t1 = iy * (-kr * er1 - kw * (w1 - wd1) + a21 * rdot)
        t2 = iz * (-self._kr_yaw * er2 - self._kw_yaw * (w2 - wd2) + a22 * rdot)
        return t0, t1, t2

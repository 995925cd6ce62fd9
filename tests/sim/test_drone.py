"""Quadrotor model: mixer, hover, brake/hold, yaw steps, execution error vs intensity, gusts,
parameter checks."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from orbitscan.sim.drone.airframe import drone_mjcf
from orbitscan.sim.drone.params import (
    BatteryParams,
    ControllerParams,
    EstimatorParams,
    ExecutionErrorParams,
    G,
    GimbalParams,
    QuadrotorParams,
)
from orbitscan.sim.drone.quadrotor import Gusts, Quadrotor


def _model(hz: float = 200.0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    body, acts = drone_mjcf(QuadrotorParams())
    xml = (
        f'<mujoco><option timestep="{1 / hz}"/><worldbody><geom type="plane" size="50 50 .1"/>'
        f"{body}</worldbody><actuator>{acts}</actuator></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def test_mixer_inverts_the_rotor_geometry() -> None:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(0))
    # pure yaw torque: equal thrust pairs, total unchanged
    f = q.autopilot.mix_inv @ np.array([4 * 3.0, 0.0, 0.0, 0.01])
    assert f.sum() == pytest.approx(12.0)
    assert f[0] == pytest.approx(f[2]) and f[1] == pytest.approx(f[3])
    assert f[0] > f[1]


def test_hover_holds_altitude_with_weight_supported() -> None:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(1))
    q.place(np.zeros(3), 0.3)
    q.command_takeoff(2.0)
    for _ in range(int(8.0 / q.dt)):
        q.step()
    thrust = float(np.sum(d.act))
    assert thrust == pytest.approx(QuadrotorParams().mass_kg * G, rel=0.02)
    assert q.height_agl_m == pytest.approx(2.0, abs=0.25)
    assert abs(q.yaw - 0.3) < math.radians(3)  # compass bias ~0.5 deg
    pitch, roll = q.pitch_roll()
    assert abs(pitch) < 0.01 and abs(roll) < 0.01


_EXACT = ExecutionErrorParams(
    gain_base=0, gain_per_m_s=0, dir_base=0, dir_per_m_s=0, yaw_gain_base=0, yaw_gain_per_rad_s=0
)
# no estimator bias wander: what is left is the autopilot's own response
_NO_BIAS = EstimatorParams(pos_bias_std_m=0.0, alt_bias_std_m=0.0, yaw_bias_std=0.0)


def _hovering(seed: int = 5) -> Quadrotor:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(seed), errors=_EXACT, estimator=_NO_BIAS)
    q.place(np.zeros(3), 0.0)
    q.command_takeoff(3.0)
    _fly(q, 6.0)
    q.set_setpoint(0.0, 0.0, 0.0, 0.0)
    _fly(q, 2.0)
    return q


def _fly(q: Quadrotor, seconds: float) -> None:
    for _ in range(round(seconds / q.dt)):
        q.step()


def _until_stopped(q: Quadrotor, timeout_s: float = 3.0) -> None:
    """Step until the horizontal speed first falls under 1 cm/s."""
    t = 0.0
    while t < timeout_s and float(np.linalg.norm(q.velocity[:2])) >= 0.01:
        q.step()
        t += q.dt
    assert t < timeout_s


def test_brake_holds_where_the_drone_stops() -> None:
    """A 12.5 cm sideways stick (0.3 m/s): the hold point is where the brake stopped it, not a
    point it passed while still moving (which pulled it back 1-2 cm over seconds)."""
    q = _hovering()
    p0 = q.position.copy()
    q.set_setpoint(0.0, 0.3, 0.0, 0.0)
    _fly(q, 0.125 / 0.3)
    q.set_setpoint(0.0, 0.0, 0.0, 0.0)
    _until_stopped(q)
    assert q.s.hold_xy is not None
    stopped = q.position.copy()
    _fly(q, 3.0)
    moved = float(np.linalg.norm((stopped - p0)[:2]))
    assert 0.11 < moved < 0.17  # the stick's 12.5 cm plus the velocity loop's lag/overshoot
    assert float(np.linalg.norm((q.position - stopped)[:2])) < 0.005


@pytest.mark.parametrize(("deg", "deg_s"), [(2.0, 10.0), (0.4, 20.0), (-3.0, 10.0)])
def test_yaw_stick_turns_by_rate_times_duration(deg: float, deg_s: float) -> None:
    """Also a stick shorter than rate / yaw_accel; and no overshoot past where it stops."""
    q = _hovering()
    y0 = q.yaw
    rate = math.copysign(math.radians(deg_s), deg)
    q.set_setpoint(0.0, 0.0, 0.0, rate)
    _fly(q, abs(deg) / deg_s)
    q.set_setpoint(0.0, 0.0, 0.0, 0.0)
    peak = 0.0
    for _ in range(round(1.5 / q.dt)):
        q.step()
        peak = max(peak, abs(math.degrees(q.yaw - y0)))
    turned = math.degrees(q.yaw - y0)
    assert turned == pytest.approx(deg, abs=0.2 * max(1.0, abs(deg) / 2))
    assert peak < abs(deg) + 0.15


def test_execution_error_grows_with_intensity() -> None:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(2))

    def spread(speed: float, yaw_rate: float) -> tuple[float, float]:
        gains, yaw_gains = [], []
        for _ in range(400):
            q.set_setpoint(0.0, 0.0, 0.0, 0.0)  # a new command each time (a repeat keeps its)
            q.set_setpoint(speed, 0.0, 0.0, yaw_rate)
            gains.append(math.hypot(q.s.eff_fwd, q.s.eff_left) / speed)
            yaw_gains.append(q.s.eff_yaw_rate / yaw_rate)
        return float(np.std(gains)), float(np.std(yaw_gains))

    slow, slow_yaw = spread(0.3, 0.1)
    fast, fast_yaw = spread(5.0, 2.0)
    e = ExecutionErrorParams()
    assert slow == pytest.approx(e.gain_base + e.gain_per_m_s * 0.3, rel=0.2)
    assert fast == pytest.approx(e.gain_base + e.gain_per_m_s * 5.0, rel=0.2)
    assert fast > 4 * slow and fast_yaw > 4 * slow_yaw


def test_the_same_setpoint_sent_again_keeps_its_error() -> None:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(4))
    q.set_setpoint(8.0, 1.0, 0.5, 0.3)
    first = (q.s.eff_fwd, q.s.eff_left, q.s.eff_up, q.s.eff_yaw_rate)
    for _ in range(20):  # streamed at the link's rate: the same command
        q.set_setpoint(8.0, 1.0, 0.5, 0.3)
        assert (q.s.eff_fwd, q.s.eff_left, q.s.eff_up, q.s.eff_yaw_rate) == first
    q.set_setpoint(8.0, 1.2, 0.5, 0.3)  # a changed one is a new command, with its own error
    assert (q.s.eff_fwd, q.s.eff_left) != first[:2]
    assert q.s.eff_left == pytest.approx(1.2, abs=1.5)


def test_the_gimbal_pans_on_at_its_fed_forward_rates() -> None:
    m, d = _model()
    q = Quadrotor(m, d, rng=np.random.default_rng(5))
    q.set_gimbal(math.radians(-40.0), math.radians(5.0))
    for _ in range(100):
        q.step()
    q.set_gimbal_rates(math.radians(-10.0), math.radians(20.0))
    for _ in range(q.control_every * 50):  # 50 control ticks
        q.step()
    t = 50 * q.dt_control
    assert math.degrees(q.s.gimbal_pitch) == pytest.approx(-40.0 - 10.0 * t, abs=0.2)
    assert math.degrees(q.s.gimbal_yaw) == pytest.approx(5.0 + 20.0 * t, abs=0.2)
    assert math.degrees(q.gimbal_pitch_rate) == pytest.approx(-10.0, abs=1e-6)
    q.set_gimbal_rates(math.radians(-500.0), 0.0)  # within the gimbal's rate limit
    assert q.s.gimbal_rates[0] == pytest.approx(-q.g.pitch_rate)


def test_a_yaw_holding_gimbal_turns_with_the_heading_reference() -> None:
    m, d = _model()
    for hold in (False, True):
        q = Quadrotor(m, d, rng=np.random.default_rng(6), gimbal=GimbalParams(yaw_hold=hold))
        q.place(np.zeros(3), 0.0)
        q.command_takeoff(3.0)
        for _ in range(800):
            q.step()
        q.set_gimbal(math.radians(-30.0), math.radians(10.0))
        world0 = q.yaw + q.s.gimbal_yaw
        q.set_setpoint(0.0, 0.0, 0.0, math.radians(40.0))
        for _ in range(200):  # 1 s of a 40 deg/s body turn
            q.step()
        turned = math.degrees(q.yaw + q.s.gimbal_yaw - world0)
        # the camera turns with the body's heading reference; held, without the wobble about it
        ref_turned = math.degrees(q.s.yaw_m - q.s.yaw_bias - world0 + math.radians(10.0))
        assert turned > 20.0
        if hold:
            assert turned == pytest.approx(ref_turned, abs=0.5)


def test_setpoints_are_clamped_to_the_autopilot_limits() -> None:
    m, d = _model()
    q = Quadrotor(
        m,
        d,
        rng=np.random.default_rng(3),
        errors=ExecutionErrorParams(
            gain_base=0,
            gain_per_m_s=0,
            dir_base=0,
            dir_per_m_s=0,
            yaw_gain_base=0,
            yaw_gain_per_rad_s=0,
        ),
    )
    c = ControllerParams()
    q.set_setpoint(30.0, 30.0, 20.0, 10.0)
    assert math.hypot(q.s.eff_fwd, q.s.eff_left) == pytest.approx(c.max_speed_xy_m_s)
    assert q.s.eff_up == pytest.approx(c.max_up_m_s)
    assert q.s.eff_yaw_rate == pytest.approx(c.max_yaw_rate)


def test_gusts_have_the_stated_std_and_correlation_time() -> None:
    rng = np.random.default_rng(4)
    g = Gusts(2.0, 3.0, 0.5, rng)
    dt = 0.05
    g.set_dt(dt)
    n = 60000
    noise = rng.standard_normal((n, 3))
    x = np.array([list(g.step_with(*row)) for row in noise])
    assert x[:, 0].std() == pytest.approx(2.0, rel=0.1)
    assert x[:, 2].std() == pytest.approx(1.0, rel=0.1)
    lag = round(3.0 / dt)
    r = np.corrcoef(x[:-lag, 1], x[lag:, 1])[0, 1]
    assert r == pytest.approx(math.exp(-1), abs=0.08)


def test_params_validate() -> None:
    with pytest.raises(ValueError, match="max_thrust_n"):
        QuadrotorParams(max_thrust_n=2.0)
    with pytest.raises(ValueError, match="max_tilt"):
        ControllerParams(max_tilt=2.0)
    with pytest.raises(ValueError, match="gain_base"):
        ExecutionErrorParams(gain_base=-1.0)
    with pytest.raises(ValueError, match="yaw_rate_tau_s"):
        ControllerParams(yaw_rate_tau_s=0.0)
    with pytest.raises(ValueError, match="min_thrust_frac"):
        ControllerParams(min_thrust_frac=1.0)
    with pytest.raises(ValueError, match="touchdown_speed_m_s"):
        ControllerParams(touchdown_speed_m_s=0.0)
    with pytest.raises(ValueError, match="min_pitch < max_pitch"):
        GimbalParams(min_pitch=0.5, max_pitch=0.0)
    with pytest.raises(ValueError, match="pos_bias_time_s"):
        EstimatorParams(pos_bias_time_s=0.0)
    with pytest.raises(ValueError, match="induced_power_frac"):
        BatteryParams(induced_power_frac=-0.1)

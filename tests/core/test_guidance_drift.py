"""The servo's gust drift estimate (core/guidance/drift.py) on simulated distance errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from orbitscan.core.guidance.drift import DriftMemory, DriftParams, update_drift


def _fly(drift_m_s: float, command_m_s: float, noise_m: float, seed: int = 0) -> float:
    """A vehicle that follows its forward command with the model's lag and drifts by
    ``drift_m_s`` (towards the trajectory); the estimate after 20 s of 4 Hz frames."""
    p = DriftParams()
    rng = np.random.default_rng(seed)
    dt, error, speed, m = 0.25, 0.0, 0.0, None
    for k in range(80):
        m = update_drift(m, error + noise_m * rng.standard_normal(), k * dt, p).commanded(
            command_m_s
        )
        # exact first-order lag over the interval, mean speed used for the move
        new = command_m_s + (speed - command_m_s) * math.exp(-dt / p.vehicle_lag_s)
        error -= (0.5 * (speed + new) + drift_m_s) * dt
        speed = new
    assert m is not None
    return m.drift_m_s


def test_a_steady_drift_is_measured() -> None:
    assert _fly(0.15, 0.0, 0.0) == pytest.approx(0.15, abs=0.005)
    assert _fly(-0.1, 0.2, 0.0) == pytest.approx(-0.1, abs=0.01)


def test_the_commanded_motion_is_not_drift() -> None:
    assert abs(_fly(0.0, 0.3, 0.0)) < 0.01


def test_frame_noise_is_averaged() -> None:
    got = [_fly(0.1, 0.0, 0.02, seed=s) for s in range(20)]
    assert abs(np.mean(got) - 0.1) < 0.02 and np.std(got) < 0.06


def test_gaps_and_bad_errors_start_again() -> None:
    p = DriftParams()
    m = update_drift(None, 0.0, 0.0, p).commanded(0.0)
    m = update_drift(m, -0.1, 0.25, p).commanded(0.0)
    assert m.drift_m_s > 0
    assert update_drift(m, -0.1, 5.0, p).drift_m_s == 0.0  # a gap
    assert update_drift(m, math.nan, 0.5, p).drift_m_s == 0.0
    jump = update_drift(m, 5.0, 0.5, p)  # a jump of the estimate is clipped, not believed
    assert abs(jump.drift_m_s - m.drift_m_s) <= p.max_drift_m_s


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="gain"):
        DriftParams(gain=1.5)
    with pytest.raises(ValueError, match="time_constant_s"):
        DriftParams(time_constant_s=0.0)


def _gate(
    disturbance_m_s: float, seconds: float = 30.0, seed: int = 0, p: DriftParams | None = None
) -> DriftMemory:
    """The memory after ``seconds`` of 4 Hz frames of a vehicle on a circle of 4 m at 0.5 m/s,
    commanded nothing forward, whose odometry (2 cm noise) shows a gust of amplitude
    ``disturbance_m_s`` towards the centre (a 3 s sine)."""
    p = p or DriftParams()
    rng = np.random.default_rng(seed)
    m, inward = None, 0.0
    for k in range(int(seconds * 4)):
        t = 0.25 * k
        inward += disturbance_m_s * math.sin(2 * math.pi * t / 3.0) * 0.25
        yaw = 0.5 / 4.0 * t  # facing the centre, moving sideways
        east = (4.0 - inward) * -math.cos(yaw) + rng.normal(0, 0.02)
        north = (4.0 - inward) * -math.sin(yaw) + rng.normal(0, 0.02)
        m = update_drift(m, 0.0, t, p, position_m=(east, north), yaw=yaw).commanded(0.0)
    assert m is not None
    return m


def test_the_feedback_waits_for_gusts_measured_by_the_odometry() -> None:
    calm = _gate(0.0)
    assert calm.activity_m_s < DriftParams().off_m_s and not calm.active
    assert calm.feedback_m_s(DriftParams()) == 0.0
    gusty = _gate(0.5)
    assert gusty.activity_m_s > DriftParams().on_m_s and gusty.active
    # hysteresis: between the two thresholds the switch stays where it was
    p = DriftParams(on_m_s=0.5, off_m_s=0.01)
    assert not _gate(0.3, p=p).active
    held = _gate(0.3, p=replace(p, on_m_s=0.0, off_m_s=0.0))  # on from the first frame
    assert held.active and held.feedback_m_s(p) == p.gain * held.drift_m_s
    gap = update_drift(held, 0.0, 1000.0, p)  # a gap starts the drift again, keeps the switch
    assert gap.active and gap.drift_m_s == 0.0


def test_no_odometry_no_feedback() -> None:
    """Without a position estimate nothing is known of the air: the drift is estimated but
    not fed back."""
    p = DriftParams()
    m = update_drift(None, 0.0, 0.0, p).commanded(0.0)
    for k in range(1, 40):
        m = update_drift(m, 0.05 * k, 0.25 * k, p).commanded(0.0)
    assert m.drift_m_s < -0.1 and m.feedback_m_s(p) == 0.0

"""The runner's integral of the vehicle's velocity (app/loop.py), on which upper levels fly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.app.loop import VelocityOdometry
from orbitscan.core.telemetry import Telemetry


def _tel(t: float, pos, vel) -> Telemetry:
    return Telemetry(
        t_s=t,
        position_in_world=np.array([*pos, 5.0]),
        velocity_in_world=np.array([*vel, 0.0]),
        yaw=0.0,
    )


def test_velocity_odometry_integrates_from_the_first_estimate_and_ignores_the_bias():
    odo = VelocityOdometry()
    # a circle of 5 m at 1 rad/5 s; the position estimate carries a growing bias
    r, w = 5.0, 0.2
    out = None
    for k in range(0, 301):
        t = 0.1 * k
        pos = (r * math.cos(w * t) + 0.01 * t, r * math.sin(w * t))  # 0.3 m of bias at 30 s
        vel = (-r * w * math.sin(w * t), r * w * math.cos(w * t))
        out = odo.update(_tel(t, pos, vel))
    assert out is not None
    assert out == pytest.approx((r * math.cos(w * 30.0), r * math.sin(w * 30.0)), abs=0.01)
    # a frame without a finite velocity keeps the last integral
    nan = _tel(30.1, (0.0, 0.0), (math.nan, 0.0))
    assert odo.update(nan) == out
    assert VelocityOdometry().update(_tel(0.0, (math.nan, 0.0), (0.0, 0.0))) is None

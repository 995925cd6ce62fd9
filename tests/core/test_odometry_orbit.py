"""Upper levels on the vehicle's own reckoning: the integrated velocity before the biased
position estimate (core/mission/odometry_orbit.py)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from test_mission import obs_at

from orbitscan.core.mission import MissionParams, Velocity, initial_state
from orbitscan.core.mission.odometry_orbit import fly_odometry, record_orbit_point


def _level2(xy):
    s = replace(initial_state(), level=2, phase="orbit", images=5, heading_at_shot=-1.0)
    return replace(s, shoot=replace(s.shoot, orbit_xy=xy, odometry_level=2))


def test_an_upper_level_steers_on_the_integrated_velocity_not_the_biased_estimate():
    p = MissionParams(marker_radius_m=0.1, levels=2, shots_per_round=12)
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    s = _level2(tuple((4.5 * math.cos(t), 4.5 * math.sin(t)) for t in a))
    angle = -math.pi / 2
    on_circle = (4.5 * math.cos(angle), 4.5 * math.sin(angle))
    biased = (on_circle[0] + 0.4, on_circle[1] - 0.3)  # the estimate 0.5 m off
    o = replace(obs_at(angle, t=10.0, markers_uv=np.empty((0, 2))), position_m=biased)
    _, on_estimate = fly_odometry(s, o, p)
    _, on_odometry = fly_odometry(s, replace(o, odometry_m=on_circle), p)
    v_est, v_odo = on_estimate[0], on_odometry[0]
    assert isinstance(v_est, Velocity) and isinstance(v_odo, Velocity)
    # on its own reckoning the drone is on the circle facing the centre: no correction
    assert abs(v_odo.forward_m_s) < 0.05 and v_odo.left_m_s < 0
    assert abs(v_est.forward_m_s) > 0.05 or v_est.left_m_s == 0.0
    # the first level's photo positions are recorded on the same reckoning
    s1 = replace(initial_state(), level=1)
    s1 = record_orbit_point(s1, replace(o, odometry_m=on_circle), p)
    assert s1.shoot.orbit_xy == (on_circle,)
    s1 = record_orbit_point(s1, o, p)  # without odometry: the estimate
    assert s1.shoot.orbit_xy[-1] == biased

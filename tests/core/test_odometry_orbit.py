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
    # the orbit's speed ramped up long ago (FramingParams.odometry_ramp_s)
    return replace(s, shoot=replace(s.shoot, orbit_xy=xy, odometry_level=2, odometry_ramp_t_s=0.0))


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


def test_an_upper_level_ramps_its_speed_up_from_rest_on_its_circle():
    """A step from a hover to full speed between two frames is a trapezoid the velocity's
    integral gets wrong (0.2 m on the tower): the speed ramps up over odometry_ramp_s."""
    p = MissionParams(marker_radius_m=0.1, levels=2, shots_per_round=12)
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    s = _level2(tuple((4.5 * math.cos(t), 4.5 * math.sin(t)) for t in a))
    s = replace(s, shoot=replace(s.shoot, odometry_ramp_t_s=math.nan))  # just arrived
    angle = -math.pi / 2
    on_circle = (4.5 * math.cos(angle), 4.5 * math.sin(angle))
    o = replace(obs_at(angle, t=10.0, markers_uv=np.empty((0, 2))), odometry_m=on_circle)

    def left(state, t):
        state, cmds = fly_odometry(state, replace(o, t_s=t), p)
        v = cmds[0]
        assert isinstance(v, Velocity)
        return state, v.left_m_s

    s, v0 = left(s, 10.0)
    assert v0 == 0.0 and s.shoot.odometry_ramp_t_s == 10.0
    ramp = p.framing.odometry_ramp_s
    _, v_half = left(s, 10.0 + ramp / 2)
    _, v_full = left(s, 10.0 + ramp)
    _, v_later = left(s, 10.0 + 3 * ramp)
    assert v_full < 0 and v_later == v_full
    assert math.isclose(v_half, v_full / 2, rel_tol=1e-9)
    # off its circle (the cap's transfer inward) the ramp starts again
    far = (on_circle[0], on_circle[1] - 2.0)
    s2, cmds = fly_odometry(s, replace(o, t_s=20.0, odometry_m=far), p)
    assert s2.shoot.odometry_ramp_t_s == 20.0
    assert isinstance(cmds[0], Velocity) and cmds[0].left_m_s == 0.0

"""The latency lead (core/mission/latency.py): the drone's motion from a frame to the instant
its command acts, predicted from velocity and yaw rate; and where the mission and the loop use
it (only over a link: in-process there is none)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from orbitscan.app.loop import _lead
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.guidance.geometry import moved_points
from orbitscan.core.mission import MissionParams, Observation
from orbitscan.core.mission.latency import (
    Rates,
    arc_motion,
    compose_motion,
    lead_motion,
    rates_in_heading,
)
from orbitscan.core.mission.step import _odometry
from orbitscan.core.telemetry import Telemetry

speeds = st.floats(-5.0, 5.0)
yaw_rates = st.floats(-1.0, 1.0)
times = st.floats(0.0, 2.0)
rates = st.builds(Rates, forward_m_s=speeds, left_m_s=speeds, yaw_rate=yaw_rates)


@given(rates, times, times)
def test_two_arcs_at_the_same_rates_are_one(r: Rates, a: float, b: float) -> None:
    np.testing.assert_allclose(
        compose_motion(arc_motion(r, a), arc_motion(r, b)), arc_motion(r, a + b), atol=1e-9
    )


@given(rates, times)
def test_the_arc_is_the_integral_of_the_rates(r: Rates, t: float) -> None:
    """Against 2000 small straight steps turned by the yaw so far (no closed form involved)."""
    n = 2000
    yaw = r.yaw_rate * (np.arange(n) + 0.5) * t / n
    dx = np.sum(np.cos(yaw) * r.forward_m_s - np.sin(yaw) * r.left_m_s) * t / n
    dy = np.sum(np.sin(yaw) * r.forward_m_s + np.cos(yaw) * r.left_m_s) * t / n
    np.testing.assert_allclose(arc_motion(r, t), (dx, dy, r.yaw_rate * t), atol=1e-6)


@given(st.floats(2.0, 50.0), st.floats(0.1, 3.0), times)
def test_on_an_orbit_the_centre_stays_ahead(radius: float, speed: float, t: float) -> None:
    """Flying sideways (right) at v while turning left at v / R keeps the orbit's centre R
    straight ahead: the moved ground points (as the estimator moves them) show no change, so a
    steady orbit gets no correction from the lead."""
    r = Rates(forward_m_s=0.0, left_m_s=-speed, yaw_rate=speed / radius)
    moved = moved_points(np.array([[radius, 0.0]]), arc_motion(r, t))
    np.testing.assert_allclose(moved, [[radius, 0.0]], atol=1e-9)


@given(st.floats(-4.0, 4.0), st.floats(-4.0, 4.0), st.floats(-math.pi, math.pi), yaw_rates)
def test_rates_in_heading_turn_the_velocity_only(e: float, n: float, yaw: float, w: float) -> None:
    r = rates_in_heading(e, n, yaw, w)
    assert math.hypot(r.forward_m_s, r.left_m_s) == pytest.approx(math.hypot(e, n), abs=1e-9)
    back = (
        math.cos(yaw) * r.forward_m_s - math.sin(yaw) * r.left_m_s,
        math.sin(yaw) * r.forward_m_s + math.cos(yaw) * r.left_m_s,
    )
    np.testing.assert_allclose(back, (e, n), atol=1e-9)
    assert r.yaw_rate == w


@given(rates, times, times)
def test_steady_rates_lead_over_the_age_and_the_delay(r: Rates, age: float, delay: float) -> None:
    np.testing.assert_allclose(lead_motion(r, r, age, delay), arc_motion(r, age + delay), atol=1e-9)


def test_the_frames_age_flies_the_mean_rates() -> None:
    still = Rates(forward_m_s=0.0, left_m_s=0.0, yaw_rate=0.0)
    going = Rates(forward_m_s=1.0, left_m_s=0.0, yaw_rate=0.0)
    assert lead_motion(still, going, 0.2, 0.0) == pytest.approx((0.1, 0.0, 0.0))
    assert lead_motion(still, going, 0.2, 0.1) == pytest.approx((0.2, 0.0, 0.0))


@pytest.mark.parametrize(
    ("call", "says"),
    [
        (lambda: arc_motion(Rates(forward_m_s=1.0, left_m_s=0.0, yaw_rate=0.0), -0.1), "duration_s"),
        (lambda: lead_motion(*[Rates(forward_m_s=0, left_m_s=0, yaw_rate=0)] * 2, math.nan, 0), "age_s"),
        (lambda: lead_motion(*[Rates(forward_m_s=0, left_m_s=0, yaw_rate=0)] * 2, 0, -1), "delay_s"),
        (lambda: Rates(forward_m_s=math.inf, left_m_s=0.0, yaw_rate=0.0), "forward_m_s"),
    ],
)  # fmt: skip
def test_bad_numbers_are_refused_by_name(call, says) -> None:
    with pytest.raises(ValueError, match=says):
        call()


# --- where it is used ------------------------------------------------------------------------
def _obs(**kw) -> Observation:
    k = CameraIntrinsics(fx=374.5, fy=380.8, cx=319.5, cy=239.5, width_px=640, height_px=480)
    base = Observation(t_s=1.0, markers_uv=np.zeros((0, 2)), intrinsics=k, height_m=3.0,
                       gimbal_pitch=-0.5, yaw=0.0)  # fmt: skip
    return replace(base, **kw)


def test_the_mission_moves_the_estimate_by_the_lead_unshrunk() -> None:
    params = MissionParams()
    lead = (0.01, -0.02, 0.001)  # below the odometry's noise: the odometry would be shrunk to 0
    assert _odometry(_obs(motion=lead), params) == (0.0, 0.0, 0.0)
    assert _odometry(_obs(motion=lead, lead=lead), params) == lead
    assert _odometry(_obs(), params) is None  # in-process: no motion, no lead
    off = replace(params, odometry=replace(params.odometry, latency_compensation=False))
    assert _odometry(_obs(lead=lead), off) is None


def _tel(t_s: float, east: float, yaw: float, yaw_rate: float) -> Telemetry:
    return Telemetry(
        t_s=t_s, position_in_world=np.zeros(3), velocity_in_world=np.array([east, 0.0, 0.0]),
        yaw=yaw, pitch=0.0, roll=0.0, yaw_rate=yaw_rate, gimbal_pitch=-0.5, gimbal_yaw=0.0,
        height_agl_m=3.0, battery_frac=1.0, armed=True, in_air=True,
    )  # fmt: skip


class _Link:
    """A vehicle that says how long its commands take to act (as the MAVLink backend does)."""

    def __init__(self, delay: float | None) -> None:
        self.delay = delay

    def command_lead_s(self) -> float | None:
        return self.delay


def test_the_loop_leads_only_over_a_link_that_says_so() -> None:
    then, now = _tel(10.0, 1.0, 0.0, 0.0), _tel(10.2, 1.0, 0.0, 0.0)
    assert _lead(object(), then, now) is None  # in-process vehicles have no command_lead_s
    assert _lead(_Link(None), then, now) is None  # MavlinkParams(latency_lead=False)
    assert _lead(_Link(0.1), then, now) == pytest.approx((0.3, 0.0, 0.0))  # 0.2 s age + 0.1 s
    nan = _tel(10.2, math.nan, 0.0, 0.0)
    assert _lead(_Link(0.1), then, nan) is None


def test_the_mavlink_backend_says_how_late_its_commands_act() -> None:
    """Before any telemetry the lead is the configured delay alone; off, there is none."""
    from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

    url = "udpin://127.0.0.1:9"  # never connected: the lead needs no link to be read
    assert MavlinkVehicle(url, MavlinkParams(command_delay_s=0.07)).command_lead_s() == 0.07
    assert MavlinkVehicle(url, MavlinkParams(latency_lead=False)).command_lead_s() is None
    with pytest.raises(ValueError, match="command_delay_s must be in"):
        MavlinkParams(command_delay_s=math.nan)

"""The servo's photos on station in gusty air (core/mission/servo.py: ``station_heading``,
``shot_due``): a due photo goes early while the frame's distance error is within the tolerance,
waits while it is not, at most a fraction of a step; calm air shoots as before."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_mission import obs_at, params

from orbitscan.core.guidance.drift import DriftMemory
from orbitscan.core.mission import Capture, MissionParams, MissionState, Velocity, initial_state
from orbitscan.core.mission import step as mission_step
from orbitscan.core.mission.params import ServoParams
from orbitscan.core.mission.servo import servo_speed_m_s, shot_due, station_heading

FRAME_S = 0.25
RATE = math.radians(3.0)  # yaw rate (rad/s) of the orbit
STEP = math.radians(7.5)  # 48 shots a round


def station_params(**servo: float) -> MissionParams:
    return params(
        controller="servo",
        shots_per_round=48,
        control_period_s=FRAME_S,
        servo=ServoParams(**servo),
    )


def fly_trace(
    p: MissionParams, errors: list[float | None], early: bool = True
) -> tuple[float, float, float]:
    """Frames ``FRAME_S`` apart at ``RATE`` from one photo (heading 0, t 0) to the next, the
    frame's distance error from ``errors`` (None: unknown), ``early`` as in gusty air: the next
    photo's time and heading (the frame's plus its delay at the yaw rate), and its scheduled
    heading."""
    s = replace(MissionState(), phase="orbit", images=1, t_last_photo_s=0.0, heading_at_shot=0.0)
    for k, err in enumerate(errors):
        t = k * FRAME_S
        s = replace(s, t_s=t, heading_total=RATE * t)
        s2, wait = shot_due(s, obs_at(-math.pi / 2, t=t), p, RATE, err, early)
        if wait is not None:
            assert s2.images == 2 and 0 <= wait < FRAME_S
            return t + wait, RATE * (t + wait), s2.heading_at_shot
    raise AssertionError("no photo in the trace")


def due_time() -> float:
    return STEP / RATE  # 2.5 s: past the camera's 2 s interval


def test_station_heading_moves_the_due_heading_by_the_window():
    p = ServoParams(station_tolerance_m=0.05, station_window=0.4)
    assert station_heading(0.05, STEP, p) == pytest.approx(-0.4 * STEP)  # on station: early
    assert station_heading(-0.051, STEP, p) == pytest.approx(0.4 * STEP)  # off: late
    assert station_heading(None, STEP, p) == 0.0
    assert station_heading(math.nan, STEP, p) == 0.0
    assert station_heading(0.2, STEP, ServoParams(station_window=0.0)) == 0.0


def test_without_an_error_or_early_on_station_it_shoots_at_the_due_heading():
    for errors, early in (([None] * 20, True), ([0.03] * 20, False)):
        t, heading, scheduled = fly_trace(station_params(), errors, early)
        assert t == pytest.approx(due_time())
        assert heading == pytest.approx(STEP) and scheduled == pytest.approx(STEP)
    # the window off: a photo off station is not held
    t, _, _ = fly_trace(station_params(station_window=0.0), [0.3] * 20)
    assert t == pytest.approx(due_time())


def test_on_station_shoots_early_but_not_before_the_camera_is_ready():
    p = station_params(station_window=0.4)
    t, heading, scheduled = fly_trace(p, [0.01] * 20)
    # 0.4 step early is 1.5 s, but the camera's interval allows 2.0 s at the earliest
    assert t == pytest.approx(p.camera.min_photo_interval_s)
    assert heading == pytest.approx(RATE * 2.0)
    assert scheduled == pytest.approx(STEP)  # the next one is due a step after the schedule
    # with a slower camera interval the window's start binds
    p1 = replace(p, camera=replace(p.camera, min_photo_interval_s=1.0))
    t1, heading1, _ = fly_trace(p1, [0.01] * 20)
    assert heading1 == pytest.approx(0.6 * STEP) and t1 == pytest.approx(0.6 * due_time())


def test_off_station_waits_for_the_first_frame_back_on_station():
    # off station (8 cm) until 3.0 s, 0.5 s past the due time, then back within 5 cm
    trace = [0.08 if k * FRAME_S < 3.0 else -0.02 for k in range(30)]
    t, heading, scheduled = fly_trace(station_params(station_window=0.4), trace)
    assert t == pytest.approx(3.0)  # at that frame, not at the due time (2.5 s)
    assert heading == pytest.approx(RATE * 3.0) and scheduled == pytest.approx(STEP)


def test_off_station_waits_at_most_the_window():
    for early in (True, False):  # calm air waits off station too
        t, heading, _ = fly_trace(station_params(station_window=0.4), [-0.09] * 40, early)
        assert heading == pytest.approx(1.4 * STEP)  # timed to the window's end
        assert t == pytest.approx(1.4 * due_time())


def test_the_first_photo_waits_to_be_on_station():
    p = station_params()
    s, cmds = mission_step(initial_state(), obs_at(-math.pi / 2), p)
    assert s.images == 1  # the start frame is on station: shot at once
    # a start frame 10 cm off the held distance (the baseline measured on a good one)
    s0 = replace(s, images=0, heading_total=0.0, level_start_heading=0.0, t_last_photo_s=-9.0)
    s1, cmds = mission_step(s0, obs_at(-math.pi / 2, radius=4.6, t=0.25), p)
    assert s1.images == 0 and not any(isinstance(c, Capture) for c in cmds)
    s2, cmds = mission_step(s1, obs_at(-math.pi / 2, radius=4.51, t=0.5), p)
    assert s2.images == 1 and any(isinstance(c, Capture) for c in cmds)
    # still off station once station_first_steps of heading have turned: shot, and the round
    # counts from it
    turned = p.servo.station_first_steps * STEP
    s3 = replace(s0, heading_total=turned + 1e-6)
    s3, cmds = mission_step(s3, obs_at(-math.pi / 2, radius=4.6, t=0.25), p)
    assert s3.images == 1 and s3.level_start_heading == pytest.approx(turned, abs=1e-5)


def test_station_params_are_checked():
    with pytest.raises(ValueError, match="station_window"):
        ServoParams(station_window=0.5)
    with pytest.raises(ValueError, match="station_tolerance_m"):
        ServoParams(station_tolerance_m=-0.01)
    with pytest.raises(ValueError, match="station_slack"):
        ServoParams(station_slack=-0.1)
    with pytest.raises(ValueError, match="station_first_steps"):
        ServoParams(station_first_steps=-1.0)


def orbit_step(p: MissionParams, drift: DriftMemory | None, off_m: float):
    """A servo step on the orbit ``off_m`` (m) farther out than the held distance."""
    s, _ = mission_step(initial_state(), obs_at(-math.pi / 2), p)
    s = replace(s, drift=drift)
    return mission_step(s, obs_at(-math.pi / 2, radius=4.5 + off_m, t=0.25), p)


def test_gusty_air_flies_the_orbit_slower_and_the_log_says_when_off_station():
    p = station_params(station_slack=0.3)
    gusty = DriftMemory(active=True)
    calm_s, calm_cmds = orbit_step(p, None, 0.1)
    gust_s, gust_cmds = orbit_step(p, gusty, 0.1)
    (calm_v,) = [c for c in calm_cmds if isinstance(c, Velocity)]
    (gust_v,) = [c for c in gust_cmds if isinstance(c, Velocity)]
    ratio = np.hypot(gust_v.forward_m_s, gust_v.left_m_s) / np.hypot(
        calm_v.forward_m_s, calm_v.left_m_s
    )
    # the tangential speed is most of it: planned on a 1.33 instead of 1.03 photo interval
    assert ratio == pytest.approx(1.03 / 1.33, rel=0.05)
    assert "off station" in gust_s.decision and "off station" in calm_s.decision
    assert "off station" not in orbit_step(p, gusty, 0.02)[0].decision
    assert servo_speed_m_s(p, 4.5, 4.0, 2.0, slack=0.3) == pytest.approx(
        servo_speed_m_s(p, 4.5, 4.0, 2.0) * 1.03 / 1.33
    )
    assert not any(isinstance(c, Capture) for c in gust_cmds)

"""The move to a planned standoff before the first photo (core/mission/approach.py): the drone
backs off or closes in along its camera axis until the markers put the ring at the plan's
distance, then the round is shot there; a plan far off the ring holds, then lands."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_mission import obs_at

from orbitscan.core.mission import Capture, Hover, Land, MissionParams, Velocity, initial_state
from orbitscan.core.mission.approach import usable_standoff
from orbitscan.core.mission.params import StandoffParams
from orbitscan.core.mission.step import step

START = -math.pi / 2  # the ring (radius 2.5 m) is 2.0 m away from obs_at's 4.5 m orbit


def _params(standoff_m: float | None, **kw) -> MissionParams:
    return MissionParams(marker_radius_m=0.1, standoff=StandoffParams(standoff_m=standoff_m, **kw))


def test_without_a_plan_the_start_distance_is_held_and_shot_at_once():
    s, cmds = step(initial_state(), obs_at(START), _params(None))
    assert s.phase == "orbit" and any(isinstance(c, Capture) for c in cmds)
    assert s.baseline.target_distance_m == pytest.approx(2.0, abs=0.01)


def test_too_near_it_backs_off_then_shoots_the_round_at_the_plan():
    p = _params(2.3)
    s, cmds = step(initial_state(), obs_at(START, t=0.0), p)
    assert s.phase == "start" and s.images == 0 and s.decision.startswith("approach")
    (v,) = cmds
    assert isinstance(v, Velocity) and v.forward_m_s < 0  # away from the ring
    assert v.forward_m_s >= -p.standoff.approach_max_m_s and v.left_m_s == 0.0
    # arrived (the markers say 2.3 m): the first photo, and the orbit holds the plan
    s, cmds = step(s, obs_at(START, radius=4.8, t=1.0), p)
    assert s.phase == "orbit" and s.images == 1 and any(isinstance(c, Capture) for c in cmds)
    assert s.baseline.target_distance_m == 2.3


def test_too_far_it_closes_in():
    s, cmds = step(initial_state(), obs_at(START), _params(1.85))
    (v,) = cmds
    assert s.phase == "start" and isinstance(v, Velocity) and v.forward_m_s > 0


def test_a_plan_whose_ring_ahead_is_below_the_frame_is_not_flown_to():
    # 4 m up at -34 deg on this camera (64 deg high) the ring nearer than 1.72 m straight ahead
    # is below the frame (1.80 m with the 1 deg margin): the start view cannot see it, the
    # orbit holds the start's distance and the map may measure it again
    p = _params(1.6)
    assert usable_standoff(obs_at(START), p) is None
    assert usable_standoff(obs_at(START), _params(1.85)) == 1.85
    s, _cmds = step(initial_state(), obs_at(START), p)
    assert s.phase == "orbit" and s.images == 1
    assert s.baseline.target_distance_m == pytest.approx(2.0, abs=0.01)
    assert not s.baseline.planned
    s, _cmds = step(initial_state(), obs_at(START), _params(2.03))
    assert s.baseline.planned


def test_within_the_tolerance_it_shoots_at_once_and_the_orbit_corrects_the_rest():
    s, _cmds = step(initial_state(), obs_at(START), _params(2.03))  # 1.5 % off, tolerance 2 %
    assert s.phase == "orbit" and s.images == 1
    assert s.baseline.target_distance_m == 2.03


def test_a_plan_far_off_the_ring_holds_then_lands():
    s, cmds = step(initial_state(), obs_at(START), _params(4.5))
    assert [type(c) for c in cmds] == [Hover, Land] and s.phase == "landing"
    assert "planned standoff is 4.50 m" in s.land_reason and "2.00 m away" in s.land_reason


def test_not_there_in_time_it_lands():
    p = _params(2.3, approach_timeout_s=10.0)
    s, _ = step(initial_state(), obs_at(START, t=0.0), p)
    s, cmds = step(s, obs_at(START, t=5.0), p)
    assert s.phase == "start" and isinstance(cmds[0], Velocity)
    s, cmds = step(s, obs_at(START, t=10.5), p)
    assert s.phase == "landing" and "not reached in 10 s" in s.land_reason


def test_a_resumed_sortie_keeps_the_distance_it_flew():
    s = initial_state()
    s = replace(s, baseline=replace(s.baseline, target_distance_m=2.0))
    s, _cmds = step(s, obs_at(START), _params(2.3))
    assert s.phase == "orbit" and s.baseline.target_distance_m == 2.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("standoff_m", 0.1),
        ("standoff_m", 500.0),
        ("standoff_tolerance_frac", 0.0),
        ("standoff_max_move_frac", 0.0),
        ("approach_gain_per_s", 0.0),
        ("approach_max_m_s", 9.0),
        ("approach_timeout_s", 0.5),
        ("standoff_edge_margin", -0.1),
    ],
)
def test_bad_standoff_params_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        StandoffParams(**{field: value})

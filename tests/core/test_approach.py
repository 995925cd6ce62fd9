"""The move to a planned standoff before the first photo (core/mission/approach.py): the drone
backs off or closes in along its camera axis until the markers put the ring at the plan's
distance, then the round is shot there; a plan far off the ring holds, then lands."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_mission import obs_at

from orbitscan.core.mission import Capture, Hover, Land, MissionParams, Velocity, initial_state
from orbitscan.core.mission.approach import guidance_pitch, ring_ahead_in_view, usable_standoff
from orbitscan.core.mission.params import FramingParams, StandoffParams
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
        ("guidance_tilt_margin", 0.5),
        ("guidance_tilt_margin", 0.0),  # inside the edge margin
        ("max_guidance_tilt", -0.1),
        ("max_guidance_tilt", math.nan),
    ],
)
def test_bad_standoff_params_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        StandoffParams(**{field: value})


VFOV = math.radians(64.0)
PITCH_GIVEN = math.radians(-34.0)


@pytest.mark.parametrize("standoff", [0.8, 1.0, 1.31, 1.6, 1.75])
def test_a_plan_below_the_frame_tilts_the_guidance_until_the_ring_is_in_view(standoff):
    p = StandoffParams(standoff_m=standoff)
    pitch = guidance_pitch(3.9, PITCH_GIVEN, VFOV, p)
    assert pitch is not None and pitch < PITCH_GIVEN
    # the ring straight ahead is then the tilt's margin inside the bottom edge, no more
    assert ring_ahead_in_view(3.9, pitch, VFOV, standoff, p.guidance_tilt_margin - 1e-6)
    assert not ring_ahead_in_view(3.9, pitch, VFOV, standoff, p.guidance_tilt_margin + 1e-3)


def test_a_plan_in_view_or_none_keeps_the_pitch_given():
    for p in (StandoffParams(standoff_m=2.0), StandoffParams()):
        assert guidance_pitch(3.9, PITCH_GIVEN, VFOV, p) == PITCH_GIVEN


def test_a_tilt_beyond_its_limit_is_refused():
    # 0.3 m from the ring at 3.9 m: 85.6 deg down, 23.6 deg past the frame's edge
    assert guidance_pitch(3.9, PITCH_GIVEN, VFOV, StandoffParams(standoff_m=0.3)) is None
    never = StandoffParams(standoff_m=1.31, max_guidance_tilt=0.0)
    assert guidance_pitch(3.9, PITCH_GIVEN, VFOV, never) is None


def test_with_the_guidance_tilted_the_photos_are_taken_at_the_pitch_given():
    tilted = math.radians(-44.0)
    p = replace(_params(None), framing=FramingParams(photo_pitch_fixed=PITCH_GIVEN))
    _s, cmds = step(initial_state(), obs_at(START, gimbal_pitch=tilted), p)
    (shot,) = [c for c in cmds if isinstance(c, Capture)]
    assert shot.gimbal_pitch == PITCH_GIVEN
    # at the photos' pitch already (or without one) no tilt is asked for
    _s, cmds = step(initial_state(), obs_at(START, gimbal_pitch=PITCH_GIVEN), p)
    assert all(c.gimbal_pitch is None for c in cmds if isinstance(c, Capture))
    _s, cmds = step(initial_state(), obs_at(START, gimbal_pitch=tilted), _params(None))
    assert all(c.gimbal_pitch is None for c in cmds if isinstance(c, Capture))


@pytest.mark.parametrize("value", [math.nan, -2.0, 1.0])
def test_a_bad_fixed_photo_pitch_is_refused_by_name(value):
    with pytest.raises(ValueError, match="photo_pitch_fixed"):
        FramingParams(photo_pitch_fixed=value)

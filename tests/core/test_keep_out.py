"""The keep-out check: a single-level orbit on the marker map holds, then lands, once the
drone's own position estimate is nearer a well-seen ball than half its standoff
(core/mission/recovery.py::keep_out)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_mission import obs_at

from orbitscan.core.markermap.model import Ball, map_from_balls
from orbitscan.core.mission import Hover, Land, MissionParams, initial_state
from orbitscan.core.mission.params import SafetyParams
from orbitscan.core.mission.recovery import check_safety, keep_out

RING_M, STANDOFF_M = 9.0, 6.0


def _flying(sightings: int = 1000, **state):
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    balls = [
        Ball(x_m=RING_M * math.cos(t), y_m=RING_M * math.sin(t), sigma_m=0.01, sightings=1)
        for t in a
    ]
    s = initial_state(map_from_balls(balls, sightings=sightings))
    s = replace(s, phase="orbit", level=1, **state)
    return replace(s, baseline=replace(s.baseline, target_distance_m=STANDOFF_M))


def _at(radius: float, angle: float = 0.0):  # on the line of a ball
    o = obs_at(angle, radius=radius, t=30.0, markers_uv=np.empty((0, 2)))
    return replace(o, position_m=(radius * math.cos(angle), radius * math.sin(angle)))


def test_on_its_orbit_the_drone_flies_on():
    p = MissionParams(marker_radius_m=0.1)
    s = _flying()
    for radius in (RING_M + STANDOFF_M, RING_M + 0.6 * STANDOFF_M):
        for angle in (0.0, math.radians(15)):  # on a ball's line, between two balls
            assert keep_out(s, _at(radius, angle), p) is None
            assert check_safety(s, _at(radius, angle), p, 0.25)[1] is None


def test_inside_half_its_standoff_it_holds_then_lands():
    p = MissionParams(marker_radius_m=0.1)
    s2, cmds = check_safety(_flying(), _at(RING_M + 0.4 * STANDOFF_M), p, 0.25)
    assert cmds is not None and [type(c) for c in cmds] == [Hover, Land]
    assert s2.phase == "landing" and "lost the ring" in s2.land_reason
    assert "2.4 m from a mapped ball" in s2.land_reason


@pytest.mark.parametrize(
    "why",
    ["off", "no map", "few sightings", "upper level", "start", "no standoff", "no estimate"],
)
def test_the_check_stands_aside_where_it_cannot_judge(why):
    p = MissionParams(marker_radius_m=0.1)
    s, o = _flying(), _at(RING_M + 0.2 * STANDOFF_M)
    assert keep_out(s, o, p) is not None  # the case it judges
    if why == "off":
        p = MissionParams(marker_radius_m=0.1, safety=SafetyParams(keep_out_frac=0.0))
    elif why == "no map":
        s = replace(s, marker_map=None)
    elif why == "few sightings":  # a false ball seen a few times keeps nobody out
        s = replace(_flying(sightings=9), baseline=s.baseline)
    elif why == "upper level":  # the cap flies inside the ring
        s = replace(s, level=2)
    elif why == "start":
        s = replace(s, phase="start")
    elif why == "no standoff":
        s = replace(s, baseline=replace(s.baseline, target_distance_m=math.nan))
    else:
        o = replace(o, position_m=None)
    assert keep_out(s, o, p) is None


def test_its_parameters_are_checked():
    with pytest.raises(ValueError, match="keep_out_frac"):
        SafetyParams(keep_out_frac=1.0)
    with pytest.raises(ValueError, match="keep_out_sightings"):
        SafetyParams(keep_out_sightings=0)

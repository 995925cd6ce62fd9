"""Survey planning: line spacing, triggers, crosshatch, turnarounds, concave areas."""

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from orbitscan.core.photogrammetry import footprint_at
from orbitscan.core.planning.budget import route_photos
from orbitscan.core.planning.survey import SurveyParams, plan_survey
from orbitscan.io.cameras import find_camera

P4 = find_camera("phantom4").intrinsics
RECT = [(0, 0), (100, 0), (100, 60), (0, 60)]


def test_grid_by_hand():
    # 40 m: footprint 68.37 x 50.42 m; 65 % side -> 23.93 m lines, 75 % front -> 12.60 m triggers
    s = plan_survey(P4, RECT, SurveyParams(altitude_m=40, turnaround_m=0))
    fp = footprint_at(P4, 40)
    assert s.line_spacing_m == pytest.approx(fp.width_m * 0.35)
    assert s.trigger_distance_m == pytest.approx(fp.height_m * 0.25)
    assert s.line_spacing_m == pytest.approx(23.93, abs=0.01)
    assert s.lines == 3  # ceil(60 / 23.93)
    ys = sorted({round(w.position_in_world[1], 6) for w in s.route.waypoints})
    assert np.allclose(np.diff(ys), s.line_spacing_m)  # centred, equally spaced
    assert ys[0] == pytest.approx((60 - 2 * s.line_spacing_m) / 2)
    # 8 photos a line: at 0, 12.6, ..., 88.2 m of the 100 m line
    assert len(route_photos(s.route)) == 3 * 8


def test_lines_alternate_and_turnarounds_extend_them():
    s = plan_survey(P4, RECT, SurveyParams(altitude_m=40, turnaround_m=10))
    wps = s.route.waypoints
    assert len(wps) == 3 * 4
    first = [w.position_in_world[0] for w in wps[:4]]
    assert first == pytest.approx([-10, 0, 100, 110])
    second = [w.position_in_world[0] for w in wps[4:8]]
    assert second == pytest.approx([110, 100, 0, -10])
    assert [w.trigger_distance_m for w in wps[:4]] == [None, s.trigger_distance_m, 0.0, None]


def test_crosshatch_adds_the_perpendicular_pass():
    s = plan_survey(P4, RECT, SurveyParams(altitude_m=40, crosshatch=True))
    assert s.lines == 3 + 5  # ceil(100 / 23.93) = 5 north-south lines
    yaws = {round(abs(math.cos(w.yaw)), 6) for w in s.route.waypoints}
    assert yaws == {0.0, 1.0}


def test_gsd_sets_the_height():
    s = plan_survey(P4, RECT, SurveyParams(gsd_m=0.02))
    assert s.altitude_m == pytest.approx(0.02 * P4.fx)
    assert all(w.position_in_world[2] == pytest.approx(s.altitude_m) for w in s.route.waypoints)
    assert all(w.gimbal_pitch == pytest.approx(-math.pi / 2) for w in s.route.waypoints)


def test_concave_area_photos_stay_inside():
    u = [(0, 0), (120, 0), (120, 100), (80, 100), (80, 30), (40, 30), (40, 100), (0, 100)]
    s = plan_survey(P4, u, SurveyParams(altitude_m=30, angle_rad=0.0))  # east-west lines
    poly = Polygon(u).buffer(1e-6)
    shots = route_photos(s.route)
    assert shots
    assert all(poly.contains(Point(sh.position_in_world[:2])) for sh in shots)
    assert s.lines > math.ceil(100 / s.line_spacing_m)  # lines above y = 30 split in two


def test_bad_inputs():
    with pytest.raises(ValueError, match="not a valid polygon"):
        plan_survey(P4, [(0, 0), (10, 10), (10, 0), (0, 10)], SurveyParams(altitude_m=30))
    with pytest.raises(ValueError, match="exactly one of gsd_m and altitude_m"):
        SurveyParams(gsd_m=0.01, altitude_m=30)
    with pytest.raises(ValueError, match="side_overlap"):
        SurveyParams(altitude_m=30, side_overlap=1.2)

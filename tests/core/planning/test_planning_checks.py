"""The core planning checks refuse NaN, infinities and oversized jobs for callers that are not the
CLI: every float field of every parameter class, the ceiling, the photo and grid caps."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.photogrammetry import AngleParams, HeightParams, best_shooting_angle
from orbitscan.core.planning.avoid.aco import AcoParams
from orbitscan.core.planning.avoid.apf import ApfParams
from orbitscan.core.planning.avoid.default import plan_avoid
from orbitscan.core.planning.avoid.grid import grid_cells, occupancy_grid
from orbitscan.core.planning.avoid.legs import PhotoLimits
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.planners import plan_route
from orbitscan.core.planning.avoid.rrt3d import OmplParams, blocked_height_map
from orbitscan.core.planning.avoid.world import Cylinder, Prism, World
from orbitscan.core.planning.budget import BudgetParams, route_photos
from orbitscan.core.planning.orbit import OrbitParams, orbit_photo_count, plan_orbit
from orbitscan.core.planning.route import GeodeticOrigin, Waypoint
from orbitscan.core.planning.survey import SurveyParams, plan_survey, survey_photo_count
from orbitscan.io.cameras import find_camera

P4 = find_camera("phantom4").intrinsics
BAD = st.sampled_from([math.nan, math.inf, -math.inf])

# A valid instance of each parameter class; every float field is then replaced by NaN or +-inf.
VALID: list[tuple[type, dict[str, Any]]] = [
    (HeightParams, {"gsd_max_m": 0.02, "gsd_min_m": 0.01}),
    (AngleParams, {"height_m": 30.0, "speed_m_s": 5.0}),
    (OrbitParams, {"standoff_m": 10.0, "gsd_m": 0.002, "altitude_m": 20.0}),
    (SurveyParams, {"altitude_m": 40.0, "speed_m_s": 5.0}),
    (AvoidParams, {}),
    (ApfParams, {}),
    (AcoParams, {}),
    (OmplParams, {}),
    (BudgetParams, {}),
    (PhotoLimits, {}),
    (World, {}),
    (Cylinder, {"center_xy_m": (0.0, 0.0), "radius_m": 1.0, "height_m": 10.0}),
    (GeodeticOrigin, {"lat_deg": 45.0, "lon_deg": 9.0}),
    (Waypoint, {"position_in_world": (0.0, 0.0, 10.0), "yaw": 0.0, "gimbal_pitch": -0.5,
                "speed_m_s": 5.0, "trigger_distance_m": 3.0}),
]  # fmt: skip
CASES = [
    (cls, f.name)
    for cls, kwargs in VALID
    for f in dataclasses.fields(cls)
    if f.type in ("float", "float | None") and (f.name in kwargs or f.type == "float")
]


def test_every_valid_instance_is_accepted() -> None:
    for cls, kwargs in VALID:
        cls(**kwargs)
    assert len(CASES) > 60  # the test below covers every float field


@pytest.mark.parametrize(("cls", "field"), CASES, ids=[f"{c.__name__}.{n}" for c, n in CASES])
@settings(max_examples=3, deadline=None)
@given(bad=BAD)
def test_nan_and_infinity_are_never_accepted(cls: type, field: str, bad: float) -> None:
    kwargs = dict(next(kw for c, kw in VALID if c is cls))
    kwargs[field] = bad
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


@settings(max_examples=40, deadline=None)
@given(
    xy=st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True)),
    h=st.floats(allow_nan=True),
)
def test_obstacles_accept_only_finite_values_in_range(xy: tuple[float, float], h: float) -> None:
    ok = all(math.isfinite(v) and abs(v) <= 50_000 for v in xy) and 0 < h <= 1000
    try:
        Cylinder(center_xy_m=xy, radius_m=1.0, height_m=h)
        dx = 1.0 if xy[0] < 0 else -1.0  # the other corners stay inside when xy is
        dy = 1.0 if xy[1] < 0 else -1.0
        Prism(footprint_xy_m=(xy, (xy[0] + dx, xy[1]), (xy[0], xy[1] + dy)), height_m=h)
    except ValueError:
        assert not ok
    else:
        assert ok


def test_world_extent_and_counts() -> None:
    with pytest.raises(ValueError, match=r"bounds_m .* within \+-50000 m"):
        World(bounds_xy_m=(0.0, 0.0, 1e9, 1e9))
    with pytest.raises(ValueError, match="z_max_m <= 500"):
        World(z_max_m=math.inf)
    towers = tuple(
        Cylinder(center_xy_m=(float(i), 0.0), radius_m=0.1, height_m=5.0) for i in range(501)
    )
    with pytest.raises(ValueError, match="at most 500 obstacles"):
        World(obstacles=towers)


def test_height_range_nan_obstacle_no_longer_lowers_the_floor() -> None:
    # 4 mm required GSD: the finest useful GSD (2 mm) alone allows 4.68 m, obstacle 0 m +
    # clearance 5 m lifts the floor to 5 m. A NaN clearance used to drop it back to 4.68 m.
    ok = HeightParams(gsd_max_m=0.004)
    from orbitscan.core.photogrammetry import plan_height_range

    assert plan_height_range(P4, ok).low_m == pytest.approx(5.0)
    for field in ("clearance_m", "obstacle_height_m", "terrain_relief_m"):
        with pytest.raises(ValueError, match=field):
            HeightParams(gsd_max_m=0.004, **{field: math.nan})


def test_angle_sweep_is_capped() -> None:
    with pytest.raises(ValueError, match="pitch sweep would need about .* more than the limit"):
        AngleParams(height_m=30, speed_m_s=5, step_rad=1e-9)
    with pytest.raises(ValueError, match="samples must be from 2 to 200"):
        AngleParams(height_m=30, speed_m_s=5, samples=100_000)
    assert best_shooting_angle(P4, AngleParams(height_m=30, speed_m_s=5))


def test_orbit_photo_estimate_equals_the_plan() -> None:
    for params, footprint in (
        (OrbitParams(standoff_m=12, object_height_m=20, levels="auto", top_cap=True), None),
        (OrbitParams(shape="ellipse", object_radius_m=6, object_semi_minor_m=2, standoff_m=5,
                     side_overlap=0.8, angle_step_rad=None, levels=3), None),
        (OrbitParams(shape="polygon", standoff_m=8, object_height_m=6), [(0, 0), (10, 0), (0, 7)]),
    ):  # fmt: skip
        plan = plan_orbit(P4, params, footprint=footprint)
        cap_is_one_shot = params.top_cap and plan.levels[-1].shots == 1
        expected = plan.route.photo_count + (params.cap_shots - 1 if cap_is_one_shot else 0)
        assert orbit_photo_count(P4, params, footprint=footprint) == expected


@pytest.mark.timeout(20)
def test_orbit_refuses_huge_jobs_before_building_them() -> None:
    with pytest.raises(
        ValueError, match=r"about 6\.28e\+11 photos .* more than the limit of 50000"
    ):
        plan_orbit(P4, OrbitParams(standoff_m=10, angle_step_rad=1e-11))
    with pytest.raises(ValueError, match="more than the limit of 50000"):
        plan_orbit(P4, OrbitParams(standoff_m=10, object_height_m=100, levels=100_000))


def test_orbit_and_survey_stay_below_the_ceiling() -> None:
    with pytest.raises(ValueError, match="altitude_m 5000 is above the ceiling of 120 m"):
        OrbitParams(standoff_m=10, altitude_m=5000)
    with pytest.raises(ValueError, match="flies up to .* above the ceiling of 120 m"):
        plan_orbit(P4, OrbitParams(standoff_m=10, object_height_m=119, top_cap=True))
    high = plan_orbit(P4, OrbitParams(standoff_m=10, altitude_m=130, ceiling_m=150))
    assert high.route.positions[:, 2].max() == pytest.approx(130)
    area = [(0, 0), (100, 0), (100, 60), (0, 60)]
    with pytest.raises(ValueError, match="altitude_m 130 is above the ceiling of 120 m"):
        SurveyParams(altitude_m=130)
    with pytest.raises(ValueError, match="flight height 140.4 m is above the ceiling of 120 m"):
        plan_survey(P4, area, SurveyParams(gsd_m=0.06))


@pytest.mark.timeout(20)
def test_survey_refuses_huge_jobs_and_estimates_close() -> None:
    area = [(0, 0), (400, 0), (400, 250), (0, 250)]
    params = SurveyParams(altitude_m=30, crosshatch=True)
    actual = len(route_photos(plan_survey(P4, area, params).route))
    assert survey_photo_count(P4, area, params) == pytest.approx(actual, rel=0.1)
    with pytest.raises(ValueError, match="survey would need about .* more than the limit of 50000"):
        plan_survey(P4, area, SurveyParams(gsd_m=1e-4))
    with pytest.raises(ValueError, match="turnaround_m"):
        SurveyParams(altitude_m=30, turnaround_m=math.nan)
    with pytest.raises(ValueError, match="angle_rad"):
        SurveyParams(altitude_m=30, angle_rad=math.nan)


def test_grids_are_refused_before_allocation() -> None:
    assert grid_cells((0, 0, 1e5, 1e5), 1.0) == 1e10
    with pytest.raises(ValueError, match=r"1 m planning grid would need about 1e\+10 cells"):
        occupancy_grid((), (0, 0, 1e5, 1e5), 1.0, 1.0)
    w = World(obstacles=(Cylinder(center_xy_m=(10, 10), radius_m=2, height_m=30),))
    with pytest.raises(ValueError, match="height map would need about"):
        blocked_height_map(w, (0, 0, 1e5, 1e5), 0.5, 1.0)


@pytest.mark.timeout(60)
def test_big_worlds_fail_cleanly() -> None:
    wall = Prism(footprint_xy_m=((-5, -20_000), (5, -20_000), (5, 20_000), (-5, 20_000)),
                 height_m=50)  # fmt: skip
    big = World(obstacles=(wall,), bounds_xy_m=(-40_000, -40_000, 40_000, 40_000))
    with pytest.raises(ValueError, match="planning grid would need about 6.4e\\+09 cells"):
        plan_avoid(big, (-100, 0, 10), (100, 0, 10))
    # the straight line needs no grid: a long clear route still plans
    assert plan_avoid(big, (100, 0, 10), (30_000, 100, 10))
    # the default planner stops halving at the cap and says so
    tight = World(obstacles=(wall,), bounds_xy_m=(-100, -100, 100, 100))
    r = plan_avoid(tight, (-50, 0, 10), (50, 0, 10), AvoidParams(max_grid_cells=50_000))
    assert not r and any("finer grids not tried: 0.5 m cells" in n for n in r.trace.notes)
    # ... and its 3D fallback too, with a failure instead of an allocation
    r = plan_route(tight, (-50, 0, 10), (50, 0, 10))
    assert r.ok  # over the wall, in 3D
    huge = World(obstacles=(wall,), bounds_xy_m=(-1500, -1500, 1500, 1500))
    with pytest.raises(ValueError, match="planning grid would need about 9e\\+06 cells"):
        plan_route(huge, (-50, 0, 10), (50, 0, 10))

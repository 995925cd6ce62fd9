"""Default obstacle-avoidance planner: world parsing, exact clearances, routes that are valid
against the true obstacles, and clear errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.planning.avoid.clearance import (
    CompiledObstacles,
    batch_segment_clearance_planar,
    clearance_at,
)
from orbitscan.core.planning.avoid.default import plan_avoid
from orbitscan.core.planning.avoid.grid import astar_grid, grid_shortest_path
from orbitscan.core.planning.avoid.legs import plan_leg_settings
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.planners import plan_route
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.smoothing import fillet_corners
from orbitscan.core.planning.avoid.validate import heading_changes, validate_path
from orbitscan.core.planning.avoid.world import (
    Cylinder,
    Prism,
    World,
    box_footprint,
    world_from_mapping,
)
from orbitscan.io.cameras import find_camera


def random_world(seed: int, n: int | None = None, *, margin: float = 2.0) -> World:
    """Towers and houses scattered over 100 x 100 m, leaving the corners free."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 31)) if n is None else n
    obs: list[Cylinder | Prism] = []
    for i in range(n):
        c = (float(rng.uniform(12, 88)), float(rng.uniform(12, 88)))
        if rng.random() < 0.5:
            obs.append(
                Cylinder(
                    center_xy_m=c,
                    radius_m=float(rng.uniform(0.3, 2.5)),
                    height_m=float(rng.uniform(10, 60)),
                    name=f"tower {i}",
                )
            )
        else:
            fp = box_footprint(c, (rng.uniform(4, 12), rng.uniform(4, 12)), rng.uniform(0, math.pi))
            obs.append(
                Prism(footprint_xy_m=fp, height_m=float(rng.uniform(5, 15)), name=f"house {i}")
            )
    return World(obstacles=tuple(obs), margin_m=margin, bounds_xy_m=(0.0, 0.0, 100.0, 100.0))


def independent_min_clearance(world: World, pts: np.ndarray, step: float = 0.02) -> float:
    """Clearance by brute-force dense sampling of the route, independent of the planner's
    checks (only uses the point-distance function, itself tested against geometry below)."""
    dense = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        dense.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return float(clearance_at(world, np.concatenate(dense)).min())


# --- world model -------------------------------------------------------------------------------
def test_world_from_mapping_builds_all_obstacle_types() -> None:
    w = world_from_mapping(
        {
            "margin_m": 3,
            "z_min_m": 5,
            "z_max_m": 100,
            "bounds_m": [0, 0, 50, 50],
            "obstacles": [
                {"type": "tower", "center_m": [10, 10], "radius_m": 1.5, "height_m": 40},
                {
                    "type": "house",
                    "center_m": [30, 30],
                    "size_m": [10, 6],
                    "yaw_deg": 90,
                    "height_m": 8,
                },
                {"type": "polygon", "footprint_m": [[0, 40], [10, 40], [5, 48]], "height_m": 12},
            ],
        }
    )
    assert w.margin_m == 3 and w.z_min_m == 5 and w.bounds_xy_m == (0, 0, 50, 50)
    assert isinstance(w.obstacles[0], Cylinder) and isinstance(w.obstacles[1], Prism)
    xs = [p[0] for p in w.obstacles[1].footprint_xy_m]
    assert max(xs) - min(xs) == pytest.approx(6.0)  # rotated by 90 deg: x extent is the 6 m side


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (
            {"obstacles": [{"type": "ufo", "center_m": [0, 0], "height_m": 3}]},
            "type must be one of",
        ),
        (
            {"obstacles": [{"type": "tower", "center_m": [0, 0], "radius_m": 1}]},
            "missing 'height_m'",
        ),
        (
            {"obstacles": [{"type": "tower", "center_m": [0, 0], "radius_m": -1, "height_m": 3}]},
            "radius_m must be > 0",
        ),
        (
            {"obstacles": [{"type": "tower", "center_m": [0], "radius_m": 1, "height_m": 3}]},
            r"center_m must be \[x, y\]",
        ),
        (
            {
                "obstacles": [
                    {
                        "type": "house",
                        "center_m": [0, 0],
                        "size_m": [1, 1],
                        "height_m": 3,
                        "colour": 1,
                    }
                ]
            },
            "unknown field",
        ),
        (
            {"obstacles": [{"type": "polygon", "footprint_m": [[0, 0], [1, 1]], "height_m": 3}]},
            "at least 3 corners",
        ),
        ({"margin": 2}, "unknown key"),
        ({"z_min_m": 50, "z_max_m": 10}, "z_min_m < z_max_m"),
        ({"obstacles": {"type": "tower"}}, "must be a list"),
        ({"margin_m": "wide"}, "margin_m must be a number"),
    ],
)
def test_malformed_world_raises_clear_error(data: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        world_from_mapping(data)


# --- exact geometry ----------------------------------------------------------------------------
@given(
    x=st.floats(-20, 20),
    y=st.floats(-20, 20),
    z=st.floats(0, 40),
    r=st.floats(0.2, 5),
    h=st.floats(1, 30),
)
def test_cylinder_clearance_matches_geometry(
    x: float, y: float, z: float, r: float, h: float
) -> None:
    w = World(obstacles=(Cylinder(center_xy_m=(0.0, 0.0), radius_m=r, height_m=h),), margin_m=0)
    dh = math.hypot(x, y) - r
    dv = z - h
    if dh > 0 and dv > 0:
        expected = math.hypot(dh, dv)
    elif dh > 0 or dv > 0:
        expected = max(dh, dv)
    else:
        expected = max(dh, dv)  # inside: distance to the nearest face, negative
    assert clearance_at(w, [[x, y, z]])[0] == pytest.approx(expected, abs=1e-9)


def test_prism_clearance_inside_outside_and_above() -> None:
    w = World(
        obstacles=(Prism(footprint_xy_m=box_footprint((0, 0), (10, 4)), height_m=6),), margin_m=0
    )
    d = clearance_at(w, [[8, 0, 1], [0, 0, 1], [0, 0, 10], [8, 5, 9]])
    assert d[0] == pytest.approx(3.0)
    assert d[1] == pytest.approx(-2.0)  # 2 m from the long walls
    assert d[2] == pytest.approx(4.0)
    assert d[3] == pytest.approx(math.sqrt(3**2 + 3**2 + 3**2))  # dh = hypot(3, 3), dv = 3


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_batch_segment_clearance_is_exact(seed: int) -> None:
    """Exact segment clearance lies between the dense-sample minimum minus half the step and
    that minimum (the distance field is 1-Lipschitz)."""
    rng = np.random.default_rng(seed)
    w = random_world(seed, 6)
    comp = CompiledObstacles.of(w.obstacles)
    a = rng.uniform(0, 100, (5, 2))
    b = rng.uniform(0, 100, (5, 2))
    exact = batch_segment_clearance_planar(comp, a, b)
    for i in range(5):
        t = np.linspace(0, 1, 4001)[:, None]
        pts = a[i] + t * (b[i] - a[i])
        sampled = max(float(comp.signed_distance(pts, planar=True).min()), 0.0)
        step = float(np.linalg.norm(b[i] - a[i])) / 4000
        assert sampled - step / 2 - 1e-9 <= exact[i] <= sampled + 1e-9
        assert exact[i] == pytest.approx(comp.segment_clearance_planar(a[i], b[i]), abs=1e-9)


# --- the default planner -----------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_default_routes_are_valid_against_true_obstacles(seed: int) -> None:
    w = random_world(seed)
    start, goal = (3.0, 3.0, 10.0), (97.0, 97.0, 12.0)
    r = plan_avoid(w, start, goal)
    assert r, r.reason
    assert r.route is not None and r.check is not None
    p = r.route.positions
    assert np.allclose(p[0], start) and np.allclose(p[-1], goal)
    assert independent_min_clearance(w, p) >= w.margin_m - 1e-3
    assert heading_changes(p).max(initial=0) <= math.radians(45) + 1e-9
    assert r.route.length_m >= math.dist(start, goal) - 1e-9
    assert validate_path(w, p)


def test_single_tower_route_is_close_to_the_analytic_shortest() -> None:
    """Around one cylinder the shortest path is tangent - arc - tangent."""
    w = World(margin_m=1.0, obstacles=(Cylinder(center_xy_m=(10, 0), radius_m=2, height_m=30),))
    r = plan_avoid(w, (0, 0, 10), (20, 0, 10))
    assert r
    rho, d = 3.0, 10.0
    tangent = math.sqrt(d**2 - rho**2)
    optimum = 2 * tangent + rho * (math.pi - 2 * math.acos(rho / d))
    assert optimum <= r.length_m + 1e-6  # nothing can beat the optimum (with margin)
    assert r.length_m <= 1.01 * optimum


def test_narrow_gap_is_found() -> None:
    """Two houses leave a 5 m gap; with a 2 m margin a 1 m wide corridor remains."""
    wall_a = Prism(footprint_xy_m=((45, -100), (55, -100), (55, -2.5), (45, -2.5)), height_m=20)
    wall_b = Prism(footprint_xy_m=((45, 2.5), (55, 2.5), (55, 100), (45, 100)), height_m=20)
    w = World(obstacles=(wall_a, wall_b), margin_m=2.0, bounds_xy_m=(0, -100, 100, 100))
    r = plan_avoid(w, (10, 30, 10), (90, -30, 10))
    assert r, r.reason
    assert r.route is not None
    assert independent_min_clearance(w, r.route.positions) >= 2.0 - 1e-3


def test_start_or_goal_inside_obstacle_is_a_clear_error() -> None:
    w = World(obstacles=(Cylinder(center_xy_m=(10, 10), radius_m=2, height_m=30),), margin_m=2)
    with pytest.raises(ValueError, match="start .* inside an obstacle"):
        plan_avoid(w, (10, 10, 5), (50, 50, 5))
    with pytest.raises(ValueError, match="goal .* within the safety margin"):
        plan_avoid(w, (50, 50, 5), (13.5, 10, 5))
    with pytest.raises(ValueError, match="outside the allowed band"):
        plan_avoid(w, (50, 50, 500), (0, 0, 5))


def test_unreachable_goal_is_reported_not_returned() -> None:
    """A goal walled in by buildings taller than the ceiling."""
    ring = tuple(
        Prism(
            footprint_xy_m=box_footprint(
                (50 + 12 * math.cos(a), 50 + 12 * math.sin(a)), (10, 3), a + math.pi / 2
            ),
            height_m=200,
        )
        for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
    )
    w = World(obstacles=ring, margin_m=1.0, bounds_xy_m=(0, 0, 100, 100), z_max_m=120)
    r = plan_avoid(w, (5, 5, 10), (50, 50, 10))
    assert not r and r.route is None and "no route" in r.reason
    r2 = plan_route(w, (5, 5, 10), (50, 50, 10))
    assert not r2 and r2.route is None


def test_fillets_limit_heading_change_and_keep_endpoints() -> None:
    pts = np.array([[0, 0, 5], [10, 0, 5], [10, 10, 5], [0, 10, 5]], dtype=float)
    out, radii = fillet_corners(pts, 3.0, max_step_rad=math.radians(22.5))
    assert np.allclose(out[0], pts[0]) and np.allclose(out[-1], pts[-1])
    assert heading_changes(out).max() <= math.radians(22.5) + 1e-9
    assert np.allclose(radii, 3.0)


def test_grid_search_variants_agree() -> None:
    rng = np.random.default_rng(3)
    free = rng.random((40, 50)) > 0.3
    free[0, 0] = free[-1, -1] = True
    a = astar_grid(free, (0, 0), (39, 49))
    b = grid_shortest_path(free, (0, 0), (39, 49))
    assert bool(a) == bool(b)
    if a:
        assert a.cost == pytest.approx(b.cost)


def test_leg_settings_keep_gsd_and_blur_limits() -> None:
    cam = find_camera("phantom4")
    w = World(obstacles=(Cylinder(center_xy_m=(50, 0), radius_m=2, height_m=60),), margin_m=3)
    r = plan_avoid(w, (0, 0, 30), (100, 0, 30), AvoidParams(cruise_speed_m_s=10))
    assert r and r.route is not None
    legs = plan_leg_settings(r.route, cam)
    for leg in legs:
        # GSD = D * sensor_w / (image_w * f) at nadir from the leg height
        gsd = leg.height_m * cam.sensor_width_mm / (cam.width_px * cam.focal_mm)
        assert leg.gsd_m == pytest.approx(gsd, rel=1e-3)
        assert leg.blur_px <= 1.0 + 1e-9
        assert leg.speed_m_s <= 10 + 1e-9
        assert leg.ok == (leg.gsd_m <= 0.03)


def test_validate_path_names_the_rule_a_route_breaks() -> None:
    w = World(
        obstacles=(Cylinder(center_xy_m=(10, 0), radius_m=1, height_m=30),),
        margin_m=2,
        z_min_m=2,
        z_max_m=50,
        bounds_xy_m=(-5, -20, 30, 20),
    )
    single = validate_path(w, [(0, 0, 5)])
    assert not single and "at least two points" in single.reason
    assert math.isnan(single.min_clearance_m)
    nan = validate_path(w, [(0, 0, 5), (math.nan, 0, 5)])
    assert not nan and "non-finite" in nan.reason
    through = validate_path(w, [(0, 0, 5), (20, 0, 5)])
    assert not through and "below the safety margin" in through.reason
    assert through.min_clearance_m == 0.0  # the segment crosses the tower
    high = validate_path(w, [(0, 10, 5), (20, 10, 60)])
    assert not high and "leaves the band" in high.reason
    outside = validate_path(w, [(0, 10, 5), (40, 10, 5)])
    assert not outside and "leaves the bounds" in outside.reason
    sharp = validate_path(w, [(0, 10, 5), (5, 10, 5), (5, 15, 5)])
    assert not sharp and "heading change 90.0 deg exceeds 45.0 deg" in sharp.reason
    ok = validate_path(w, [(0, 10, 5), (20, 10, 5)])
    assert ok and ok.reason == "ok" and ok.min_clearance_m == pytest.approx(9.0, abs=0.05)


def test_failed_result_is_falsy_with_no_route() -> None:
    r = AvoidResult.failed("x: no route", "x", trace=AvoidTrace(notes=("tried",)))
    assert not r and r.route is None and r.check is None and math.isnan(r.length_m)
    assert r.reason == "x: no route" and r.trace.notes == ("tried",)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fillet_check_step_m": 0.0}, "fillet_check_step_m must be in"),
        ({"min_fillet_radius_m": 0.0}, "min_fillet_radius_m must be > 0"),
        ({"spike_turn_rad": 4.0}, "spike_turn_rad must be in"),
        ({"min_speed_m_s": 0.0}, "min_speed_m_s must be > 0"),
    ],
)
def test_smoothing_params_validated(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AvoidParams(**kwargs)


def test_corner_speeds_never_go_below_the_floor() -> None:
    """A slow floor above every corner speed is the speed of every leg that turns."""
    w = World(obstacles=(Cylinder(center_xy_m=(10, 0), radius_m=2, height_m=30),), margin_m=1)
    fast = plan_avoid(w, (0, 0, 10), (20, 0, 10))
    assert fast and fast.route is not None
    speeds = [wp.speed_m_s for wp in fast.route.waypoints]
    slowest = min(s for s in speeds if s is not None)
    assert slowest < 8.0  # the corners slow the drone down
    floored = plan_avoid(w, (0, 0, 10), (20, 0, 10), AvoidParams(min_speed_m_s=7.9))
    assert floored.route is not None
    assert min(wp.speed_m_s or 0.0 for wp in floored.route.waypoints) == pytest.approx(
        max(slowest, 7.9)
    )

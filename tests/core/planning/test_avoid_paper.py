"""The seed paper's planners (APF of §7.1, ACO of the appendix) and the OMPL 3D planner: every
returned route is valid against the true obstacles; failures come back as failures."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from orbitscan.core.planning.avoid.aco import AcoParams, plan_avoid_aco, run_colony
from orbitscan.core.planning.avoid.apf import ApfParams, plan_avoid_apf
from orbitscan.core.planning.avoid.clearance import clearance_at
from orbitscan.core.planning.avoid.planners import plan_route
from orbitscan.core.planning.avoid.rrt3d import OmplParams, blocked_height_map, plan_avoid_3d
from orbitscan.core.planning.avoid.validate import heading_changes
from orbitscan.core.planning.avoid.world import Cylinder, Prism, World, box_footprint


def dense_clearance(world: World, pts: np.ndarray, step: float = 0.02) -> float:
    parts = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        parts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return float(clearance_at(world, np.concatenate(parts)).min())


THREE_TOWERS = World(
    obstacles=(
        Cylinder(center_xy_m=(5, 4), radius_m=0.8, height_m=30),
        Cylinder(center_xy_m=(11, 9), radius_m=0.8, height_m=30),
        Cylinder(center_xy_m=(17, 16), radius_m=0.8, height_m=30),
    ),
    margin_m=1.0,
    bounds_xy_m=(-2, -2, 24, 24),
)


def assert_valid(world: World, result) -> None:
    assert result.route is not None and result.check is not None
    p = result.route.positions
    assert dense_clearance(world, p) >= world.margin_m - 1e-3
    assert heading_changes(p).max(initial=0) <= math.radians(45) + 1e-9


def test_apf_reaches_goal_in_the_papers_three_obstacle_scene() -> None:
    """Seed 003 Fig. 7.5/7.6: from (2, 1) to (19, 19) past obstacles at (5,4), (11,9), (17,16)."""
    r = plan_avoid_apf(THREE_TOWERS, (2, 1, 5), (19, 19, 5))
    assert r, r.reason
    assert_valid(THREE_TOWERS, r)
    assert r.route is not None and r.route.length_m < 1.15 * math.dist((2, 1), (19, 19))


def test_apf_trap_is_reported_as_failure() -> None:
    """A U-shaped house opening towards the start traps a classic potential field; with too few
    escapes allowed the planner must say so instead of returning a route."""
    u = Prism(
        footprint_xy_m=(
            (20, -10),
            (24, -10),
            (24, 10),
            (20, 10),
            (20, 8),
            (22, 8),
            (22, -8),
            (20, -8),
        ),
        height_m=20,
    )
    w = World(obstacles=(u,), margin_m=1.0, bounds_xy_m=(-10, -30, 50, 30))
    r = plan_avoid_apf(w, (0, 0, 5), (40, 0, 5), apf=ApfParams(max_escapes=0))
    assert not r and r.route is None and "local minimum" in r.reason
    # with the boundary-following escape it gets out of the pocket
    r2 = plan_avoid_apf(w, (0, 0, 5), (40, 0, 5))
    assert r2, r2.reason
    assert_valid(w, r2)


def test_apf_params_validated() -> None:
    with pytest.raises(ValueError, match="k_att"):
        ApfParams(k_att=0)
    with pytest.raises(ValueError, match="gradient_step_m must be > 0"):
        ApfParams(gradient_step_m=0.0)
    with pytest.raises(ValueError, match="escape_push_off must be >= 0"):
        ApfParams(escape_push_off=-0.1)


def test_ompl_params_validated() -> None:
    with pytest.raises(ValueError, match="simplify_time_s must be >= 0"):
        OmplParams(simplify_time_s=-1.0)
    with pytest.raises(ValueError, match="shortcut_step_m must be > 0"):
        OmplParams(shortcut_step_m=0.0)


def test_aco_finds_a_valid_path_on_a_small_grid() -> None:
    aco = AcoParams(iterations=15, ants=20, cell_m=1.0, seed=2)
    r = plan_avoid_aco(THREE_TOWERS, (2, 1, 5), (19, 19, 5), aco=aco)
    assert r, r.reason
    assert_valid(THREE_TOWERS, r)


def test_aco_colony_on_open_grid_gets_near_the_octile_optimum() -> None:
    free = np.ones((12, 12), dtype=bool)
    path, length, per_iter, arrived = run_colony(free, 0, 143, AcoParams(iterations=20, ants=30))
    assert path is not None and path[0] == 0 and path[-1] == 143
    assert length >= 11 * math.sqrt(2) - 1e-9
    assert length <= 1.3 * 11 * math.sqrt(2)
    assert np.isfinite(per_iter).any() and arrived.max() > 0


def test_aco_params_validated() -> None:
    with pytest.raises(ValueError, match="rho"):
        AcoParams(rho=0)


def test_ompl_3d_route_is_valid_and_can_fly_over_houses() -> None:
    """The goal is boxed in by 20 m houses; flying over them (ceiling 60 m) is the only way."""
    ring = tuple(
        Prism(
            footprint_xy_m=box_footprint(
                (30 + 8 * math.cos(a), 30 + 8 * math.sin(a)), (8, 2), a + math.pi / 2
            ),
            height_m=20,
        )
        for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)
    )
    w = World(obstacles=ring, margin_m=1.5, z_min_m=2, z_max_m=60, bounds_xy_m=(0, 0, 60, 60))
    r = plan_avoid_3d(w, (5, 5, 10), (30, 30, 10), ompl_params=OmplParams(time_budget_s=0.5))
    assert r, r.reason
    assert_valid(w, r)
    assert r.route is not None and r.route.positions[:, 2].max() > 20 + 1.5
    r2 = plan_route(w, (5, 5, 10), (30, 30, 10))  # default falls back to 3D
    assert r2, r2.reason
    assert_valid(w, r2)


def test_height_map_is_conservative() -> None:
    w = World(obstacles=(Cylinder(center_xy_m=(10, 10), radius_m=1, height_m=20),), margin_m=2)
    hm = blocked_height_map(w, (0, 0, 20, 20), 0.5, 2.0)
    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [rng.uniform(0, 20, 4000), rng.uniform(0, 20, 4000), rng.uniform(0, 30, 4000)]
    )
    c = np.floor(pts[:, 0] / 0.5).astype(int)
    r = np.floor(pts[:, 1] / 0.5).astype(int)
    valid = pts[:, 2] >= hm.top_m[r, c]
    assert np.all(clearance_at(w, pts[valid]) >= 2.0 - 1e-9)

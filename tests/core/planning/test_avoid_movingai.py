"""Moving AI benchmark format: parsing, and A* costs equal to the published optimal lengths."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.planning.avoid.grid import astar_grid, grid_shortest_path
from orbitscan.core.planning.movingai import parse_map, parse_scenarios, run_scenarios

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "benchmarks" / "movingai"


def test_parse_map_and_scenarios() -> None:
    m = parse_map("type octile\nheight 3\nwidth 4\nmap\n.@..\n.T.G\n....\n", name="t")
    assert m.free.shape == (3, 4)
    assert m.free.tolist() == [[True, False, True, True], [True, False, True, True], [True] * 4]
    sc = parse_scenarios("version 1\n0\tt.map\t4\t3\t0\t0\t3\t0\t6.41421356\n//citation\nx\n")
    assert len(sc) == 1 and sc[0].start_xy == (0, 0) and sc[0].goal_xy == (3, 0)
    (res,) = run_scenarios(m, sc)
    assert res.ok and res.cost == pytest.approx(5 + math.sqrt(2), abs=1e-6)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("type octile\nheight 2\nwidth 2\n", "no 'map' line"),
        ("type octile\nheight 2\nwidth 2\n..\n..\n", "unexpected header line"),
        ("type hex\nheight 1\nwidth 1\nmap\n.\n", "only 'octile'"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n", "expected 2 rows"),
        ("type octile\nheight 1\nwidth 2\nmap\n.x\n", "unknown terrain"),
    ],
)
def test_malformed_map_is_rejected(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_map(text)


def test_malformed_scenario_is_rejected() -> None:
    with pytest.raises(ValueError, match="expected 9 fields"):
        parse_scenarios("version 1\n0 a.map 3 3 0 0\n")


def test_no_corner_cutting() -> None:
    """A diagonal between two blocked cells is not allowed (Moving AI convention)."""
    free = np.array([[True, False], [False, True]])
    assert not astar_grid(free, (0, 0), (1, 1))
    free = np.array([[True, True], [False, True]])
    assert astar_grid(free, (0, 0), (1, 1)).cost == pytest.approx(2.0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 100_000), density=st.floats(0.0, 0.45))
def test_astar_equals_dijkstra(seed: int, density: float) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((15, 20)) > density
    free[0, 0] = free[-1, -1] = True
    a = astar_grid(free, (0, 0), (14, 19))
    b = grid_shortest_path(free, (0, 0), (14, 19))
    assert bool(a) == bool(b)
    if a:
        assert a.cost == pytest.approx(b.cost, abs=1e-9)
        steps = np.abs(np.diff(np.array(a.cells), axis=0))
        assert steps.max() <= 1 and np.all(steps.sum(axis=1) >= 1)


@pytest.mark.skipif(not DATA.is_dir(), reason="Moving AI data not available next to the repo")
@pytest.mark.parametrize("name", ["arena", "rmtst01"])
def test_astar_cost_equals_movingai_optimal(name: str) -> None:
    grid = parse_map((DATA / f"{name}.map").read_text(), name=name)
    scenarios = parse_scenarios((DATA / f"{name}.map.scen").read_text())
    if name == "rmtst01":  # keep the test short: every 4th scenario, all buckets
        scenarios = scenarios[::4]
    results = run_scenarios(grid, scenarios)
    bad = [(r.scenario, r.cost) for r in results if not r.ok]
    assert not bad, bad[:3]
    assert len(results) >= 100

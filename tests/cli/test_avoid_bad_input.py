"""`orbitscan avoid` on bad input (issue 21): exit 2 with one line naming the option or the file
and what is accepted, within seconds, never a traceback or a machine-sized allocation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import refused as _refused

from orbitscan.cli import main

TOWER = '[[obstacles]]\ntype = "tower"\ncenter_m = [30, 30]\nradius_m = 2.0\nheight_m = 40\n'
WALL = (
    '[[obstacles]]\ntype = "building"\nheight_m = 50\n'
    "footprint_m = [[-5, -20000], [5, -20000], [5, 20000], [-5, 20000]]\n"
)


def _world(tmp_path: Path, text: str, name: str = "w.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _avoid(world: str, start: str = "5,5,10", goal: str = "55,55,10", *more: str) -> list[str]:
    return ["avoid", "--world", world, "--start", start, "--goal", goal, *more]


@pytest.mark.timeout(30)
def test_far_goal_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # an unbounded world: the grid around start and goal was 10,000,019^2 cells (91 TiB)
    w = _world(tmp_path, TOWER)
    _refused(capsys, _avoid(w, goal="1e7,1e7,10"), "--goal '1e7,1e7,10'", "within +-50000 m")


@pytest.mark.timeout(30)
def test_huge_bounds_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    w = _world(tmp_path, "bounds_m = [0, 0, 1e9, 1e9]\n" + TOWER)
    _refused(capsys, _avoid(w), "w.toml", "bounds_m", "within +-50000 m")


def test_one_coordinate_point_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was an IndexError
    data = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {
        "radius_m": 1, "height_m": 10}, "geometry": {"type": "Point", "coordinates": [9.0]}}]}  # fmt: skip
    w = _world(tmp_path, json.dumps(data), "w.geojson")
    _refused(capsys, _avoid(w), "w.geojson: features[0]", "[lon, lat]")


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("planner", "expected"),
    [
        ("default", "the 1 m planning grid would need about 1.6e+09 cells"),
        ("aco", "the 2 m ant-colony grid over 40000 x 40000 m would need about 4e+08 cells"),
        ("rrt", "the 0.5 m 3D height map over 40000 x 40000 m would need about 6.4e+09 cells"),
    ],
)
def test_grids_too_large_are_refused_with_the_estimate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], planner: str, expected: str
) -> None:
    w = _world(tmp_path, "bounds_m = [-20000, -20000, 20000, 20000]\n" + WALL)
    _refused(capsys, _avoid(w, "-100,0,10", "100,0,10", "--planner", planner),
             expected, "more than the limit")  # fmt: skip


def test_a_long_clear_line_still_plans_without_a_grid(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    w = _world(tmp_path, "bounds_m = [-20000, -20000, 20000, 20000]\n" + WALL)
    assert main([*_avoid(w, "100,0,10", "15000,100,10"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["length_m"] > 14_900


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--speed", "inf"], "--speed inf"),
        (["--speed", "0"], "--speed 0"),
        (["--max-blur-px", "nan"], "--max-blur-px nan"),
        (["--max-gsd", "5m"], "--max-gsd '5m'"),
        (["--margin", "1km"], "--margin '1km'"),
        (["--planner", "magic"], "unknown planner 'magic'"),
        (["--export", "r.gpx"], "accepted: .plan, .kml, .csv, .geojson"),
    ],
)
def test_bad_options_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    _refused(capsys, _avoid(_world(tmp_path, TOWER), "5,5,10", "55,55,10", *args), expected)


def test_goal_outside_the_altitude_band(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, _avoid(_world(tmp_path, TOWER), goal="55,55,500"), "z from 2 to 120 m")
    _refused(capsys, _avoid(_world(tmp_path, TOWER), goal="55,55,inf"), "--goal '55,55,inf'")


@pytest.mark.parametrize(
    ("map_text", "scen_text", "expected"),
    [
        ("type octile\nheight 99999\nwidth 99999\nmap\n..\n", "version 1\n",
         "m.map: a 99999 x 99999 map is not accepted"),
        ("type octile\nheight 1\nwidth 2\nmap\n..\n", "version 1\n0\tm.map\t2\t1\t0\t0\t1\t0\tnan\n",
         "m.scen:2: optimal length nan"),
        ("type octile\nheight 1\nwidth 2\nmap\n..\n", "version 1\n0\tm.map\t2\t1\t0\t0\t5\t0\t5\n",
         "m.scen:2: goal (5, 0) is outside the 2 x 1 map"),
    ],
)  # fmt: skip
def test_bad_movingai_files_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], map_text: str, scen_text: str, expected: str
) -> None:
    m, s = tmp_path / "m.map", tmp_path / "m.scen"
    m.write_text(map_text)
    s.write_text(scen_text)
    _refused(capsys, ["avoid", "--movingai", str(m), "--scen", str(s)], expected)
    m.write_bytes(b"\xff\xd8\xff\xe0 not a map")
    _refused(capsys, ["avoid", "--movingai", str(m), "--scen", str(s)], "m.map is not UTF-8 text")


def test_benchmark_mode_checks_every_option_and_takes_no_route_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # found by the fuzz suite: the benchmark mode ignored --max-blur-px nan and --world
    m, s = tmp_path / "m.map", tmp_path / "m.scen"
    m.write_text("type octile\nheight 1\nwidth 2\nmap\n..\n")
    s.write_text("version 1\n0\tm.map\t2\t1\t0\t0\t1\t0\t1\n")
    bench = ["avoid", "--movingai", str(m), "--scen", str(s)]
    _refused(capsys, [*bench, "--max-blur-px", "nan"], "--max-blur-px nan")
    _refused(capsys, [*bench, "--world", _world(tmp_path, TOWER), "--goal", "5,5,10"],
             "--world, --goal: not used by the Moving AI benchmark")  # fmt: skip
    assert main(bench) == 0

"""`orbitscan plan ...` on bad input (issue 21): exit 2 with one line naming the option and what
is accepted, within seconds, never a traceback, a hang or a silent wrong answer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import refused as _refused

from orbitscan.cli import main

# 100 x 60 m near Milan and the same size at 45 deg N (where --center 0,0 is 5,000 km away)
AREA = {"type": "Polygon", "coordinates": [[[9.19, 45.47], [9.1915, 45.47], [9.192, 45.4708],
                                            [9.1905, 45.4712], [9.19, 45.47]]]}  # fmt: skip
AREA_45N = {"type": "Polygon", "coordinates": [[[9.0, 45.0], [9.00127, 45.0],
                                                [9.00127, 45.00054], [9.0, 45.00054]]]}  # fmt: skip
HALF_EARTH = {"type": "Polygon", "coordinates": [[[-90, -40], [90, -40], [90, 40], [-90, 40]]]}
ORBIT = ["plan", "orbit", "--camera", "phantom4", "--center", "45.47,9.19", "--radius", "4",
         "--gsd", "2mm"]  # fmt: skip
HEIGHT = ["plan", "height", "--camera", "phantom4", "--gsd", "4mm"]


def _file(tmp_path: Path, name: str, data: dict) -> str:
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return str(p)


def _survey(tmp_path: Path, area: dict = AREA) -> list[str]:
    return [
        "plan",
        "survey",
        "--camera",
        "phantom4",
        "--polygon",
        _file(tmp_path, "a.geojson", area),
    ]


def _json(capsys: pytest.CaptureFixture[str], args: list[str]) -> dict:
    assert main([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


# --- the tracebacks of the issue -----------------------------------------------------------------
@pytest.mark.timeout(30)
def test_orbit_tiny_angle_step_is_refused_with_the_estimate(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # was a MemoryError (2.6 TiB)
    _refused(capsys, [*ORBIT, "--angle-step-deg", "1e-9"],
             "the orbit would need about 3.6e+11 photos", "limit of 50000", "--angle-step-deg")  # fmt: skip


def test_survey_nan_angle_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # was a GEOSException
    _refused(capsys, [*_survey(tmp_path), "--gsd", "2cm", "--angle-deg", "nan"],
             "--angle-deg nan", "from -360 to 360 deg")  # fmt: skip


# --- the hangs of the issue ----------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_orbit_huge_level_count_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, [*ORBIT, "--levels", "100000"], "--levels 100000", "from 1 to 100")


@pytest.mark.timeout(30)
def test_survey_tiny_gsd_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, [*_survey(tmp_path), "--gsd", "0.01mm"], "--gsd", "from 0.1mm to 1m")
    _refused(capsys, [*_survey(tmp_path), "--gsd", "0.1mm"],
             "the survey would need about 1.35e+06 photos", "limit of 50000")  # fmt: skip


@pytest.mark.timeout(30)
def test_survey_of_half_the_earth_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _refused(capsys, [*_survey(tmp_path, HALF_EARTH), "--gsd", "2cm"],
             "the polygon reaches", "within 50 km of its centre")  # fmt: skip


# --- the silent wrong answers of the issue -------------------------------------------------------
@pytest.mark.parametrize("option", ["--obstacle-height", "--clearance", "--relief"])
def test_height_nan_is_refused(option: str, capsys: pytest.CaptureFixture[str]) -> None:
    # NaN slipped through `< 0`: the lowest height fell from 5.0 to 4.68 m, or the best was null
    assert _json(capsys, HEIGHT)["height_range_m"][0] == pytest.approx(5.0)
    _refused(capsys, [*HEIGHT, option, "nan"], f"{option} nan", "from 0 to 500 m")


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--turnaround", "nan", "--turnaround nan"),  # was taken as 0
        ("--ceiling", "nan", "--ceiling nan"),  # was ignored: the survey flew at any height
        ("--ceiling", "inf", "--ceiling inf"),
        ("--front-overlap", "nan", "--front-overlap nan"),
        ("--side-overlap", "100", "from 1 to 99"),
        ("--blur-px", "0", "--blur-px 0"),
        ("--finish", "hover", "accepted: rtl, land"),
    ],
)
def test_survey_bad_numbers_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, expected: str
) -> None:
    _refused(capsys, [*_survey(tmp_path), "--gsd", "2cm", option, value], expected)


def test_survey_far_center_is_refused_and_a_near_one_gives_the_same_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [*_survey(tmp_path, AREA_45N), "--gsd", "2cm"]
    plain = _json(capsys, args)
    assert (plain["lines"], plain["budget"]["photos"]) == (4, 20)
    # an origin 5,000 km away bent the flat frame: 4 lines and 12 photos
    _refused(capsys, [*args, "--center", "0,0"], "--center 0,0 is 4930", "within 10 km")
    near = _json(capsys, [*args, "--center", "45.005,9.005"])  # 670 m away
    assert (near["lines"], near["budget"]["photos"]) == (4, 20)
    assert near["line_spacing_m"] == pytest.approx(plain["line_spacing_m"])


def test_orbit_above_the_ceiling_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _refused(capsys, [*ORBIT, "--altitude", "5000"], "--altitude 5000", "to 500 m")
    _refused(capsys, [*ORBIT, "--altitude", "130"], "--altitude 130 is above the ceiling of 120 m")
    _refused(capsys, [*ORBIT, "--object-height", "300", "--levels", "auto"],
             "the orbit flies up to", "above the ceiling of 120 m")  # fmt: skip
    # a higher ceiling, given explicitly, allows it; the export holds no point above it
    plan = tmp_path / "o.plan"
    r = _json(capsys, [*ORBIT, "--altitude", "130", "--ceiling", "150", "--export", str(plan)])
    assert r["levels"][0]["altitude_m"] == 130
    items = json.loads(plan.read_text())["mission"]["items"]
    assert max(it["params"][6] for it in items if it["command"] == 16) == 130


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--rotation-deg", "nan"], "--rotation-deg nan"),
        (["--radius", "-1"], "--radius -1"),
        (["--standoff", "0"], "--standoff 0"),
        (["--semi-minor", "inf"], "--semi-minor inf"),
        (["--object-height", "inf"], "--object-height inf"),
        (["--vertical-overlap", "nan"], "--vertical-overlap nan"),
        (["--angle-step-deg", "0"], "--angle-step-deg 0"),
        (["--gimbal-cmd", "7"], "accepted: 205, 1000"),
        (["--heading", "north"], "accepted: yaw, roi"),
        (["--export", "x.gpx"], "accepted: .plan, .kml, .csv, .geojson"),
        (["--center", "95,0"], "lat_deg must be in [-90, 90]"),
        (["--standoff", "10", "--gsd", "1km"], "--gsd '1km'"),  # checked although unused
    ],
)
def test_orbit_bad_numbers_are_refused(
    capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    _refused(capsys, [*ORBIT, *args], expected)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--gsd", "2m"], "from 0.1mm to 1m"),
        (["--gsd-min", "nan"], "is not a length"),
        (["--slope-deg", "90"], "above -90 and below 90 deg"),
        (["--pitch-deg", "nan"], "--pitch-deg nan"),
        (["--horizontal", "inf"], "--horizontal inf"),
        (["--ceiling", "0"], "--ceiling 0"),
        (["--exposure", "-1"], "--exposure -1"),
    ],
)
def test_height_bad_numbers_are_refused(
    capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    _refused(capsys, [*HEIGHT, *args], expected)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--height", "nan"], "--height nan"),
        (["--speed", "inf"], "--speed inf"),
        (["--far", "1e9"], "--far 1e+09"),
        (["--near", "50", "--far", "10"], "--far > --near"),
        (["--width", "-1"], "--width -1"),
    ],
)
def test_angle_bad_numbers_are_refused(
    capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    base = ["plan", "angle", "--camera", "phantom4", "--height", "30"]
    _refused(capsys, [*base, *args], expected)

"""A compass biased by 10 deg: the servo's round on the marker map still closes where it should,
and the orbit keeps its distance (simulator, small images; the figures at 48 shots on three
scenes are benchmarks/compass_bias.py's)."""

from __future__ import annotations

import asyncio
import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_fault, parse_faults
from orbitscan.app.runner import run_flight
from orbitscan.io.flightlog import read_flight_log


def test_compass_bias_specs_parse_and_bad_ones_are_refused() -> None:
    assert parse_fault("compass-bias@10").bias_deg == 10.0
    assert parse_fault("compass-bias@-7.5").bias_deg == -7.5
    assert parse_fault("compass-bias@+3").spec == "compass-bias@3"
    for bad in ("compass-bias@181", "compass-bias@ten", "compass-bias@"):
        with pytest.raises(ValueError, match="compass-bias") as err:
            parse_fault(bad)
        assert "\n" not in str(err.value)
    assert parse_fault("compass-drift@10").drift_deg_min == 10.0
    assert parse_fault("compass-drift@-2.5").spec == "compass-drift@-2.5"
    for bad in ("compass-drift@61", "compass-drift@nan", "compass-drift@", "compass-drift@1e9"):
        with pytest.raises(ValueError, match="compass-drift") as err:
            parse_fault(bad)
        assert "\n" not in str(err.value) and "-60 to 60" in str(err.value)


def _swept_deg(poses_csv: Path) -> tuple[float, float, float]:
    """True heading turned first to last photo, the compass's, and compass minus true (deg)."""
    with poses_csv.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    true = np.radians([float(r["true_heading_deg"]) for r in rows])
    compass = np.radians([float(r["heading_deg"]) for r in rows])
    swept_true = abs(math.degrees(float(np.ptp(np.unwrap(true)[[0, -1]]))))
    swept_compass = abs(math.degrees(float(np.ptp(np.unwrap(compass)[[0, -1]]))))
    bias = math.degrees(float(np.median(np.angle(np.exp(1j * (compass - true))))))
    return swept_true, swept_compass, bias


def _estimated_distance_error_m(flight_jsonl: Path, after_s: float = 5.0) -> float:
    """The mean distance error the servo estimated over the orbit's frames from ``after_s``
    seconds into the orbit on (m; > 0: farther than it holds)."""
    frames = [r for r in read_flight_log(flight_jsonl) if r["kind"] == "frame"]
    orbit = [f for f in frames if f["phase"] == "orbit" and f["distance_error_m"] is not None]
    start = orbit[0]["t_s"]
    return float(np.mean([f["distance_error_m"] for f in orbit if f["t_s"] > start + after_s]))


def _orbit_swept(flight_jsonl: Path) -> tuple[float, float]:
    """True heading turned over the orbit's frames, and the heading the mission counted (deg)."""
    frames = [r for r in read_flight_log(flight_jsonl) if r["kind"] == "frame"]
    orbit = [f for f in frames if f["phase"] == "orbit"]
    true = np.unwrap([f["true_heading"] for f in orbit])
    counted = [f["heading_total"] for f in orbit]
    return abs(math.degrees(true[-1] - true[0])), abs(math.degrees(counted[-1] - counted[0]))


@pytest.mark.parametrize("bias_deg", [10.0, -10.0])
def test_a_biased_compass_round_closes_on_the_true_heading(tmp_path: Path, bias_deg: float) -> None:
    cfg = load_fly_config(
        shots=16,
        detector="truth",  # the map and the count are under test, not the detector
        video_size=(160, 120),
        images="none",
        out=str(tmp_path / "run"),
        seed=1,
    )
    cfg = dataclasses.replace(cfg, faults=parse_faults([f"compass-bias@{bias_deg:g}"]))
    result = asyncio.run(run_flight(cfg))
    s = result.summary
    assert s["landed"] and s["land_reason"] == "round complete"
    swept_true, swept_compass, bias = _swept_deg(result.run_dir / "poses.csv")
    assert abs(bias - bias_deg) < 2.0, "the photos' compass headings carry the bias"
    # the photos span the round (16 shots 22.5 deg apart: the last at ~360 deg)
    assert 357.0 <= swept_true <= 372.0 and abs(swept_true - swept_compass) < 2.0
    # the heading the mission counted its round on turned as the true heading did (measured
    # 0.5 deg apart at +10 deg; a bias leaking into the count, say by the map learning it
    # after the start, would put them up to 10 deg apart), past the round's 370 deg
    orbit_true, counted = _orbit_swept(result.run_dir / "flight.jsonl")
    assert abs(orbit_true - counted) < 2.0
    assert counted >= 370.0
    # the orbit keeps its distance: the autopilot turns the body-frame speeds by its compass,
    # and the servo sends them turned back by the turn the map sees (core/mission/
    # velocity_frame.py). Before, the 16-shot round's tangential speed (0.87 m/s) got a radial
    # part that the distance loop held against with a steady error of the bias's sign: +0.15
    # m estimated at +10 deg (radial RMS 5.1 %), -0.14 m at -10 deg (2.3 %); measured after:
    # +0.020 and +0.004 m (1.2 % and 0.6 %)
    assert abs(_estimated_distance_error_m(result.run_dir / "flight.jsonl")) < 0.04
    assert s["radial_error_rms_pct"] < 2.0


def test_a_drifting_compass_round_closes_on_the_true_heading(tmp_path: Path) -> None:
    """The compass runs on 10 deg a minute (about 10 deg over the round): the map's yaw
    correction follows it, so the round is counted on the true heading, not the compass's."""
    cfg = load_fly_config(
        shots=16,
        detector="truth",
        video_size=(160, 120),
        images="none",
        out=str(tmp_path / "run"),
        seed=2,
    )
    cfg = dataclasses.replace(cfg, faults=parse_faults(["compass-drift@10"]))
    result = asyncio.run(run_flight(cfg))
    s = result.summary
    assert s["landed"] and s["land_reason"] == "round complete"
    with (result.run_dir / "poses.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    off = np.degrees(
        np.angle(
            np.exp(
                1j
                * np.radians([float(r["heading_deg"]) - float(r["true_heading_deg"]) for r in rows])
            )
        )
    )
    minutes = (float(rows[-1]["t_s"]) - float(rows[0]["t_s"])) / 60.0
    # the compass really drifts: its error grows by 10 deg a minute between the photos
    assert abs((off[-1] - off[0]) - 10.0 * minutes) < 2.0 and 10.0 * minutes > 5.0
    # and the round is counted on the truth (a count on the compass would be off by the drift)
    orbit_true, counted = _orbit_swept(result.run_dir / "flight.jsonl")
    assert abs(orbit_true - counted) < 2.0
    assert counted >= 370.0 and orbit_true < 380.0

"""`orbitscan plan markers`: the advice as tables, JSON and files, and bad input in one line."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_helpers import refused

from orbitscan.cli import main

BASE = ["plan", "markers", "--camera", "phantom4", "--center", "45.47,9.19", "--radius", "1",
        "--standoff", "3", "--height", "3", "--gimbal-pitch", "-35", "--detect-width", "640"]  # fmt: skip


def test_table_json_exports_and_colour(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(0)
    grass = np.clip(np.array([70, 120, 45]) + rng.normal(0, 9, (120, 160, 3)), 0, 255)
    ground = tmp_path / "site.jpg"
    cv2.imwrite(str(ground), grass.astype(np.uint8)[..., ::-1])
    gj, csv_path, png = tmp_path / "balls.geojson", tmp_path / "balls.csv", tmp_path / "top.png"
    assert main([*BASE, "--ground", str(ground), "--export", str(gj), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "Marker layout: feasible" in out and "balls in view" in out and "colour" in out
    assert main([*BASE, "--ground", str(ground), "--export", str(csv_path), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["feasible"] and r["count"] == len(r["balls"]) >= 3
    assert r["visible_min"] >= 2 and r["visible_margin"] == r["visible_min"] - 2
    assert len(r["visible_per_view"]) == 36  # a view every 10 degrees
    assert r["colour"]["best"] not in ("green", "yellow")
    assert r["colour"]["margin_beyond_tolerance_deg"] > 0
    features = json.loads(gj.read_text())["features"]
    assert len(features) == r["count"]
    lon, lat = features[0]["geometry"]["coordinates"]
    assert abs(lat - 45.47) < 1e-3 and abs(lon - 9.19) < 1e-3
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == r["count"] and float(rows[0]["diameter_m"]) == pytest.approx(
        r["diameter_m"]
    )
    assert png.stat().st_size > 5000


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--gimbal-pitch", "10"], "--gimbal-pitch"),
        (["--height", "nan"], "--height"),
        (["--export", "balls.kml"], "accepted: .csv, .geojson"),
        (["--colours", "red,purple"], "unknown colour"),
        (["--detect-width", "10"], "--detect-width"),
        (["--ground", "missing.jpg"], "does not exist"),
    ],
)
def test_bad_input_is_one_line(extra, says, capsys, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    args = list(BASE)
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        if flag in args:
            args[args.index(flag) + 1] = value
        else:
            args += [flag, value]
    refused(capsys, args, says)


def test_no_object_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    args = [a for a in BASE if a not in ("--radius", "1")]
    refused(capsys, args, "give the object")

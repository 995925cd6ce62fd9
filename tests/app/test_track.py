"""A short simulated tracking run (low resolution, the short route): the car is found, kept in
view and near the image centre, photographed, and the run folder is complete."""

from __future__ import annotations

import html
import json
import math

import numpy as np
import pytest

from orbitscan.app.track import TrackConfig, track
from orbitscan.core.tracking.follow import FollowParams
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.flightlog import read_flight_log


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("track") / "run"
    cfg = TrackConfig(
        route="short",
        out=str(out),
        video_size=(320, 240),
        still_size=(320, 240),
        video_fps=8.0,
        depart_after_s=12.0,
        follow=FollowParams(height_m=20.0, speed_m_s=8.0),
    )
    return track(cfg)


def test_short_run_tracks_the_car(short_run):
    s = short_run.summary
    assert s["outcome"] == "done" and s["landed"] is True
    assert s["frames"] > 50
    assert s["in_view_frac"] == 1.0
    # looser than the benchmark's floors: 320x240 video at 8 frames/s
    assert s["centre_error_rms_pct_width"] < 4.0
    assert s["centre_error_p95_pct_width"] < 8.0
    assert s["photos"] >= 1 and math.isfinite(s["target_gsd_mm"])
    assert s["errors_from"] == "simulator truth"


def test_short_run_folder(short_run):
    d = short_run.run_dir
    records = read_flight_log(d / "flight.jsonl")
    frames = [r for r in records if r["kind"] == "frame"]
    assert frames and all("detection" in r and "command" in r for r in frames)
    tracked = [r for r in frames if r["phase"] == "track"]
    # the filter's estimate is where the car is (simulator truth), within 2 m
    err = [
        np.linalg.norm(np.array(r["estimate"]["position_m"]) - np.array(r["truth"]["target_m"][:2]))
        for r in tracked
    ]
    assert np.median(err) < 2.0
    rows = read_poses_csv(d / "poses.csv")
    assert len(rows) == short_run.summary["photos"]
    assert (d / "images" / "IMG_0001.jpg").is_file()
    page = (d / "report.html").read_text(encoding="utf-8")
    assert html.escape(short_run.summary["verdict"]) in page
    for name in ("track_top_view.png", "track_angles.png", "track_error.png"):
        assert (d / "plots" / name).stat().st_size > 1000
    assert json.loads((d / "summary.json").read_text())["frames"] == short_run.summary["frames"]

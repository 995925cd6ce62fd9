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


def test_short_run_photos_record_their_shutter(short_run):
    """Shutter priority: each photo's exposure is within the camera's 1/500 s and the daylight
    limit, and its EXIF ExposureTime is the one the record gives."""
    from PIL import Image

    photos = [
        r for r in read_flight_log(short_run.run_dir / "flight.jsonl") if r["kind"] == "photo"
    ]
    assert photos
    for p in photos:
        assert 1 / 4200 <= p["shutter_s"] <= 1 / 500 + 1e-12
        with Image.open(short_run.run_dir / "images" / p["image"]) as im:
            exposure = float(im.getexif().get_ifd(0x8769)[0x829A])
        assert exposure == pytest.approx(p["shutter_s"], rel=1e-4)
    s = short_run.summary["shutter_photos_s"]
    assert s["min"] <= s["median"] <= s["max"] <= 1 / 500 + 1e-12


def _frame(t_s: float):
    from orbitscan.core.camera import CameraIntrinsics
    from orbitscan.core.telemetry import Frame, Telemetry

    k = CameraIntrinsics(fx=187.0, fy=187.0, cx=159.5, cy=119.5, width_px=320, height_px=240)
    tel = Telemetry(
        t_s=t_s,
        position_in_world=np.array([0.0, 0.0, 30.0]),
        velocity_in_world=np.array([5.0, 0.0, 0.0]),
        yaw=0.0,
        gimbal_pitch=-0.8,
        height_agl_m=30.0,
    )
    return Frame(image=np.zeros((240, 320, 3), np.uint8), t_s=t_s, intrinsics=k, telemetry=tel)


def test_a_lost_target_is_held_then_searched_never_flown_on():
    """Detections stop: within lost_hold_s the drone keeps following; then it holds position
    (zero velocity) while the camera follows the prediction; after search_s it holds and
    sweeps. It never keeps flying the last velocity."""
    from orbitscan.app.track.loop import TrackLoopState, command
    from orbitscan.core.tracking.detection import DetectionFailure
    from orbitscan.core.tracking.filter import init_filter, predict_filter

    cfg = TrackConfig()
    est = init_filter(0.0, np.array([20.0, 0.0]), 0.3, heading=0.0)
    est.mean[2] = 8.0
    state = TrackLoopState(estimate=est, last_seen_s=0.0, last_detected_s=0.0)
    phases = {}
    for t in np.arange(0.1, 6.0, 0.1):
        state.estimate = predict_filter(state.estimate, float(t))
        cmd = command(state, _frame(float(t)), DetectionFailure(reason="gone"), cfg)
        phases[round(float(t), 1)] = (cmd.phase, float(np.linalg.norm(cmd.velocity_in_world)))
    assert phases[0.3][0] == "track" and phases[0.3][1] > 0
    assert phases[1.0] == ("search", 0.0)
    assert phases[5.0] == ("sweep", 0.0)
    assert all(v == 0.0 for t, (_, v) in phases.items() if t > cfg.runner.lost_hold_s + 0.05)

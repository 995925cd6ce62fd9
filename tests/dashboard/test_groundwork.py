"""Before and after the flight on the page: settings, the calibration by a click, reconstruction."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from dashboard_helpers import fake_factory, guard_for_tests, operator_client, short_config

from orbitscan.dashboard.groundwork import ReconstructionJob
from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession
from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame


@pytest.fixture
def served(tmp_path):
    session = FlightSession(short_config(tmp_path / "run", shots=8), vehicle_factory=fake_factory)
    guard = guard_for_tests()
    with operator_client(create_app(session, guard=guard), guard) as client:
        yield session, client


def test_options_list_the_names_the_settings_accept(served):
    _, client = served
    o = client.get("/api/options").json()
    assert "default" in o["scenes"] and "tower" in o["scenes"]
    assert o["controllers"] == ["servo", "paper"]
    r = client.post("/api/settings", json={"vehicle": "udpin://0.0.0.0:14540", "side_overlap": 0.8})
    cfg = r.json()["config"]
    assert cfg["vehicle"] == "udpin://0.0.0.0:14540" and cfg["side_overlap"] == 0.8
    r = client.post("/api/settings", json={"vehicle": "simulator", "shots": 12})
    assert (
        r.json()["config"]["shots_per_round"] == 12 and r.json()["config"]["side_overlap"] is None
    )


def test_the_marker_is_picked_by_a_click_and_the_thresholds_are_editable(served):
    session, client = served
    assert client.post("/api/calibration", json={"marker_uv": [10, 10]}).status_code == 422
    shot = client.post("/api/calibration/photo").json()  # the fake vehicle's (black) photo
    assert (shot["width"], shot["height"]) == (64, 48) and shot["table"] is None
    jpeg = client.get(shot["photo"])
    assert jpeg.status_code == 200 and jpeg.content[:2] == b"\xff\xd8"
    r = client.post("/api/calibration", json={"marker_uv": [30, 20]})
    assert r.status_code == 422 and "no marker" in r.json()["error"]  # nothing red on black

    params = SyntheticParams(
        width_px=320, height_px=240, n_balls=4, n_shadowed=0, radius_px=(8.0, 10.0),
        n_distractors=0, n_specks=0,
    )  # fmt: skip
    frame = make_synthetic_frame(params, seed=1)
    session.calibration.set_photo(frame.image)
    ball = frame.balls[0]
    view = client.post("/api/calibration", json={"marker_uv": [ball.u, ball.v]}).json()
    assert view["table"]["n_pixels"] > 20
    truth = np.array([[b.u, b.v] for b in frame.balls])
    found = np.array(view["found_uv"])
    assert len(found) == len(truth)
    assert np.abs(found[:, None, :] - truth[None, :, :]).sum(-1).min(axis=1).max() < 1.5
    assert session.calibration.file is not None and session.calibration.file.is_file()
    assert client.get("/api/state").json()["config"]["calibration"] == "page"

    edited = client.post("/api/calibration", json={"edit": {"hue_tol": 20.0, "delta_max": 2.0}})
    assert edited.json()["table"]["hue_tol"] == 20.0 and edited.json()["table"]["delta_max"] == 2.0
    for body, message in [
        (b'{"edit": {"hue_tol": NaN}}', "hue_tol"),
        ({"edit": {"delta_min": 0}}, "delta_min"),
        ({"edit": {"mean_rgb": [1, 2, 3]}}, "mean_rgb"),
        ({"marker_uv": [1e9, 5]}, "outside"),
        ({"marker_uv": [1, 2], "edit": {}}, "one of them"),
        ({}, "one of them"),
    ]:
        r = client.post(
            "/api/calibration", content=body if isinstance(body, bytes) else json.dumps(body)
        )
        assert r.status_code == 422 and message in r.json()["error"], (body, r.text)


def test_reconstruction_runs_after_the_flight_with_its_state(served):
    session, client = served
    assert client.post("/api/reconstruct", json={"run": "../etc"}).status_code == 422
    assert client.post("/api/reconstruct", json={"run": "run"}).status_code == 409  # no run yet
    client.post("/api/start")
    assert client.post("/api/reconstruct", json={"run": "run"}).status_code == 409  # flying
    end = time.monotonic() + 60
    while client.get("/api/state").json()["state"] != "landed":
        assert time.monotonic() < end
        time.sleep(0.05)
    job = client.post("/api/reconstruct", json={"run": "run"}).json()
    assert job["run"] == "run" and job["state"] == "running"
    while (job := client.get("/api/state").json()["reconstruction"])["state"] == "running":
        assert time.monotonic() < end + 60
        time.sleep(0.05)
    # the fake vehicle's photos are black 64x48 frames: COLMAP registers none, and says so
    assert job["state"] == "done" and job["stage"] != "starting", job
    result = job["result"]
    assert not result["ok"] and result["images_registered"] == 0 and result["problems"]
    assert result["images_total"] == len(list((session.runs["run"] / "images").glob("*.jpg")))


def test_the_job_reports_progress(tmp_path):
    job = ReconstructionJob(run="r", run_dir=tmp_path)
    job.progress("features", 3, 8)
    v = job.view()
    assert (v["stage"], v["done"], v["total"], v["state"]) == ("features", 3, 8, "running")

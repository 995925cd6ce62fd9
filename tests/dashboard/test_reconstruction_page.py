"""The reconstruction button's successful path: a run whose photos COLMAP registers (the 16
rendered views of a textured box that the reconstruction tests use) is reconstructed from the
page API, with its progress, and the page then links to the model's report."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from dashboard_helpers import guard_for_tests, operator_client, short_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))

from test_reconstruct import make_orbit_run

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.slow


def test_a_registrable_run_is_reconstructed_from_the_page(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    make_orbit_run(runs / "box-orbit")
    session = FlightSession(short_config(runs / "next"), runs_dir=runs)
    guard = guard_for_tests()
    with operator_client(create_app(session, guard=guard), guard) as client:
        job = client.post("/api/reconstruct", json={"run": "box-orbit"}).json()
        assert job["state"] == "running"
        stages = set()
        end = time.monotonic() + 600
        while (job := client.get("/api/state").json()["reconstruction"])["state"] == "running":
            stages.add(job["stage"])
            assert time.monotonic() < end, job
            time.sleep(0.1)
        model = client.get(job["model"]) if job["model"] else None
    assert job["state"] == "done", job["error"]
    result = job["result"]
    assert result["ok"], result["problems"]
    assert result["images_registered"] == result["images_total"] == 16
    assert result["points"] > 500 and result["reprojection_error_px"] < 1.0
    assert stages & {"features", "matching", "mapping"}  # the page saw the progress
    assert model is not None and model.status_code == 200 and "reconstruction" in model.text

"""The marker map in a simulated flight: the servo steers on it, markers.csv holds the ring."""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np

from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.io.flightlog import read_flight_log
from orbitscan.io.markermap_io import load_marker_map
from orbitscan.sim.scene import load_scene


def test_servo_flight_maps_the_ring_and_steers_on_it(tmp_path):
    scene = load_scene()
    cfg = load_fly_config(
        shots=24,
        detector="truth",  # the detector's precision is tested elsewhere; this is the map
        video_size=(320, 240),
        still_size=(160, 120),
        out=str(tmp_path / "run"),
        seed=2,
    )
    cfg = dataclasses.replace(cfg, mission={**cfg.mission, "round_fraction": 0.3, "overlap": 0.0})
    result = asyncio.run(run_flight(cfg, scene=scene))
    run = result.run_dir
    assert result.summary["landed"]
    frames = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "frame"]
    models = [f["estimate_model"] for f in frames if f["phase"] == "orbit"]
    assert models.count("map") > 0.9 * len(models)
    balls = load_marker_map(run).balls()
    got = np.array([[b.x_m, b.y_m] for b in balls])
    truth = scene.markers_in_world()[:, :2]
    assert len(got) >= 5, "the start view alone shows most of the 8 balls"
    # the map frame is the drone's own estimate at the start (its GNSS bias, ~0.15 m): the
    # shape, after removing that shift, matches the true balls within centimetres
    near = np.array([truth[np.argmin(np.linalg.norm(truth - p, axis=1))] for p in got])
    assert len({tuple(n) for n in near}) == len(got), "one mapped ball per true ball"
    shift = (near - got).mean(axis=0)
    assert np.linalg.norm(shift) < 0.4
    assert np.abs(got + shift - near).max() < 0.05
    assert all(b.sigma_m < 0.05 for b in balls)
    assert (run / "plots" / "top_view.png").is_file()

"""Photo checks in a simulated flight: a blurred and a dark photo (injected by the simulator)
are judged, put aside and shot again at once; the dataset keeps the good photos only."""

from __future__ import annotations

import asyncio
import csv
import dataclasses

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.runner import run_flight
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene


def test_a_blurred_and_a_dark_photo_are_shot_again_and_put_aside(tmp_path):
    cfg = load_fly_config(
        shots=24,
        detector="truth",  # the marker detector at this resolution is tested elsewhere
        video_size=(160, 120),
        still_size=(240, 180),
        out=str(tmp_path / "run"),
        seed=1,
    )
    cfg = dataclasses.replace(
        cfg,
        mission={**cfg.mission, "round_fraction": 0.25, "overlap": 0.0},
        faults=parse_faults(["blur-photo@3", "dark-photo@5"]),
    )
    result = asyncio.run(run_flight(cfg, scene=load_scene()))
    run, s = result.run_dir, result.summary
    assert s["landed"]
    records = read_flight_log(run / "flight.jsonl")
    checks = [r for r in records if r["kind"] == "photo_check"]
    actions = [r["action"] for r in checks]
    # photos 3 and 5 of the vehicle failed (sharpness, then brightness) and were shot again
    assert actions[2] == "reshoot" and any("sharpness" in x for x in checks[2]["reasons"])
    assert actions[4] == "reshoot" and any("brightness" in x for x in checks[4]["reasons"])
    assert actions.count("reshoot") == 2 and actions.count("mark") == 0
    assert checks[3]["attempt"] == 1 and checks[3]["action"] == "keep"
    # each verdict carries its figures
    assert {"sharpness_ratio", "brightness_ratio", "blur_px", "clipped_dark", "overlap"} <= set(
        checks[2]
    )
    # the two bad photos are in images/rejected/ with why; images/ and poses.csv agree
    rejected = list(csv.DictReader((run / "images" / "rejected" / "rejected.csv").open()))
    assert [r["name"] for r in rejected] == ["REJ_0001.jpg", "REJ_0002.jpg"]
    assert all((run / "images" / "rejected" / r["name"]).is_file() for r in rejected)
    images = sorted(p.name for p in (run / "images").glob("IMG_*.jpg"))
    poses = read_poses_csv(run / "poses.csv")
    assert images == [str(r["image"]) for r in poses]
    assert len(images) == actions.count("keep") == s["images"]
    kept_t = {round(float(r["t_s"]), 3) for r in poses}
    assert not any(round(float(r["t_s"]), 3) in kept_t for r in rejected)
    # the coverage event and the report's section
    (cover,) = [r for r in records if r.get("message") == "coverage"]
    assert cover["reshots"] == 2 and cover["put_aside"] == 2
    html = (run / "report.html").read_text()
    assert "Coverage and photo checks" in html and (run / "plots" / "coverage.png").is_file()


def test_the_paper_loop_repeats_a_blurred_shot_from_the_same_viewpoint(tmp_path):
    cfg = load_fly_config(
        shots=24,
        controller="paper",
        detector="truth",
        video_size=(160, 120),
        still_size=(240, 180),
        out=str(tmp_path / "run"),
        seed=1,
    )
    cfg = dataclasses.replace(
        cfg,
        mission={**cfg.mission, "round_fraction": 0.25, "overlap": 0.0},
        faults=parse_faults(["blur-photo@3"]),
    )
    result = asyncio.run(run_flight(cfg, scene=load_scene()))
    run, s = result.run_dir, result.summary
    assert s["landed"] and s["land_reason"] == "round complete"
    checks = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "photo_check"]
    actions = [r["action"] for r in checks]
    assert actions[2] == "reshoot" and any("sharpness" in x for x in checks[2]["reasons"])
    assert actions.count("reshoot") == 1 and actions.count("mark") == 0
    # the repeat is the same shot: taken hovering at the failed one's viewpoint, and kept
    assert checks[3]["attempt"] == 1 and checks[3]["action"] == "keep"
    assert abs(checks[3]["yaw"] - checks[2]["yaw"]) < 0.01  # rad
    # the final set holds no bad photo: every kept verdict passed, the blurred one is aside
    kept = [r for r in checks if r["action"] == "keep"]
    # (the first photo has no neighbours to be judged against: its ratio is null)
    assert kept[0]["sharpness_ratio"] is None
    assert all(r["sharpness_ratio"] >= 0.6 for r in kept[1:])
    poses = read_poses_csv(run / "poses.csv")
    rejected = list(csv.DictReader((run / "images" / "rejected" / "rejected.csv").open()))
    assert len(rejected) == 1 and "sharpness" in rejected[0]["reasons"]
    kept_t = {round(float(r["t_s"]), 3) for r in poses}
    assert round(float(rejected[0]["t_s"]), 3) not in kept_t
    images = sorted(p.name for p in (run / "images").glob("IMG_*.jpg"))
    assert images == [str(r["image"]) for r in poses] and len(images) == len(kept)

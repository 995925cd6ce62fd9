"""``fly --images full|low|none``: what the run folder holds, and a flight without stills flies
photo for photo as the one with them (the still render changes neither physics nor clock)."""

from __future__ import annotations

import asyncio
import dataclasses

import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.cli import main
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene

SMALL = {"detector": "truth", "video_size": (160, 120), "still_size": (240, 180)}


def _fly(tmp_path, images: str, **extra):
    cfg = load_fly_config(shots=24, seed=1, out=str(tmp_path / images), images=images, **SMALL)
    cfg = dataclasses.replace(
        cfg, mission={**cfg.mission, "round_fraction": 0.2, "overlap": 0.0}, **extra
    )
    return asyncio.run(run_flight(cfg, scene=load_scene()))


def _without_wall(records):
    """The log records that do not depend on the machine (the summary holds wall times) nor
    on the still's pixels (a photo check without a still judges the last analysed frame)."""
    return [
        r for r in records if r["kind"] not in ("photo_check",) and r.get("message") != "summary"
    ]


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("images")
    return {mode: _fly(tmp, mode) for mode in ("full", "low", "none")}


def test_full_keeps_stills_at_the_still_size(flights):
    run = flights["full"].run_dir
    jpegs = sorted((run / "images").glob("IMG_*.jpg"))
    poses = read_poses_csv(run / "poses.csv")
    assert len(jpegs) == len(poses) == flights["full"].summary["images"] >= 4
    from PIL import Image

    assert Image.open(jpegs[0]).size == (240, 180)


def test_low_keeps_stills_at_the_video_size(flights):
    run = flights["low"].run_dir
    jpegs = sorted((run / "images").glob("IMG_*.jpg"))
    assert len(jpegs) == len(read_poses_csv(run / "poses.csv")) >= 4
    from PIL import Image

    assert Image.open(jpegs[0]).size == (160, 120)


def test_none_writes_no_still_but_poses_log_summary_and_report(flights):
    run = flights["none"].run_dir
    assert not (run / "images").exists()
    poses = read_poses_csv(run / "poses.csv")
    assert len(poses) == flights["none"].summary["images"] >= 4
    assert [p["image"] for p in poses] == [f"IMG_{i:04d}.jpg" for i in range(1, len(poses) + 1)]
    for name in ("flight.jsonl", "report.html", "geo.txt", "config.toml", "mission.json"):
        assert (run / name).is_file(), name
    checks = [r for r in read_flight_log(run / "flight.jsonl") if r["kind"] == "photo_check"]
    assert checks and all(c["judged_on"] == "analysis frame" for c in checks)
    assert 'images = "none"' in (run / "config.toml").read_text()


def test_none_flies_the_same_poses_and_metrics_as_full(flights):
    full, none = flights["full"], flights["none"]
    assert (none.run_dir / "poses.csv").read_text() == (full.run_dir / "poses.csv").read_text()
    log_full = _without_wall(read_flight_log(full.run_dir / "flight.jsonl"))
    log_none = _without_wall(read_flight_log(none.run_dir / "flight.jsonl"))
    assert log_none == log_full
    skip = {"wall_s", "run_dir"}
    assert {k: v for k, v in none.summary.items() if k not in skip} == {
        k: v for k, v in full.summary.items() if k not in skip
    }
    # the stills of the full flight were judged on themselves
    checks = [
        r for r in read_flight_log(full.run_dir / "flight.jsonl") if r["kind"] == "photo_check"
    ]
    assert checks and not any("judged_on" in c for c in checks)


def test_images_flag_refuses_an_unknown_mode(tmp_path, capsys):
    assert main(["fly", "--images", "some", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "images" in err[0] and "'none'" in err[0]


def test_resume_of_a_run_without_stills_is_refused(flights, capsys):
    assert main(["fly", "--resume", str(flights["none"].run_dir)]) == 2
    assert "images none" in capsys.readouterr().err


@pytest.mark.parametrize(("render", "fast"), [("full", False), ("fast", True)])
def test_render_key_chooses_the_simulators_frames(tmp_path, render, fast):
    """``render = "fast"`` (campaigns) reaches the simulator as frames without shadows or
    anti-aliasing; the default keeps today's frames."""
    from orbitscan.app.prepare import open_sim_vehicle

    cfg = load_fly_config(out=str(tmp_path / "r"), render=render, **SMALL)
    assert cfg.render == render
    vehicle = open_sim_vehicle(cfg, load_scene())
    try:
        assert vehicle.fast_frames is fast  # type: ignore[attr-defined]
    finally:
        asyncio.run(vehicle.close())


def test_render_key_refuses_an_unknown_value(tmp_path):
    with pytest.raises(Exception, match="render"):
        load_fly_config(out=str(tmp_path / "r"), render="cheap")

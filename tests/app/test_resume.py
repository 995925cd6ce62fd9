"""Run folders that lose nothing: a landing on the battery reserve or a killed process, then
``fly --resume`` closes the round into the same dataset (simulator, small images)."""

from __future__ import annotations

import asyncio
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.resume import plan_resume, resume_flight
from orbitscan.app.runner import run_flight
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.dataset_repair import check_dataset
from orbitscan.io.flightlog import read_flight_log
from orbitscan.io.run_folder import read_mission_state
from orbitscan.sim.scene import load_scene

SHOTS = 16
FRACTION = 0.5  # half a round: 9 photos, about 17 s of capture
SMALL = {"detector": "truth", "video_size": (160, 120), "still_size": (160, 120)}


def _cfg(out: Path, *faults: str):
    cfg = load_fly_config(shots=SHOTS, out=str(out), **SMALL)
    mission = {**cfg.mission, "round_fraction": FRACTION, "overlap": 0.0}
    return replace(cfg, mission=mission, faults=parse_faults(faults))


def _angles(run: Path, scene: str | None = None) -> np.ndarray:
    """Each photo's true camera position around the object, unwrapped (rad, CCW)."""
    centre = load_scene(scene).object_centre_in_world
    rows = read_poses_csv(run / "poses.csv")
    x = np.array([r["true_east_m"] for r in rows]) - centre[0]
    y = np.array([r["true_north_m"] for r in rows]) - centre[1]
    return np.unwrap(np.arctan2(y, x))


def _assert_one_closed_round(run: Path) -> None:
    """One dataset: images and poses.csv agree, numbered 1..N without a gap or a repeat, on one
    clock, and the photos sweep the planned part of the round at an even step."""
    check = check_dataset(run)
    assert check.ok, check
    n = len(check.committed)
    assert list(check.committed) == [f"IMG_{k:04d}.jpg" for k in range(1, n + 1)]
    rows = read_poses_csv(run / "poses.csv")
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times)
    a = _angles(run)
    step = 2 * math.pi / SHOTS
    gaps = np.diff(a)
    assert gaps.min() > 0.5 * step, f"two photos from one place: {np.degrees(gaps)}"
    assert gaps.max() < 1.5 * step, f"a hole in the round: {np.degrees(gaps)}"
    assert a[-1] - a[0] >= 2 * math.pi * FRACTION - 0.5 * step
    state = read_mission_state(run)
    assert state is not None and state["round_closed"] and state["images"] == n


def test_battery_reserve_landing_then_resume_closes_the_round(tmp_path: Path) -> None:
    run = tmp_path / "run"
    # the charge drops just above the 20 % reserve during the capture: a landing mid-round
    first = asyncio.run(run_flight(_cfg(run, "battery@20.5:12")))
    s1 = first.summary
    assert s1["landed"] and "reserve" in s1["land_reason"]
    assert 2 <= s1["images"] < SHOTS * FRACTION
    assert s1["faults_injected"][0]["fault"] == "battery@20.5:12"
    assert check_dataset(run).ok
    state = read_mission_state(run)
    assert state is not None and not state["round_closed"] and state["sortie"] == 1

    plan = plan_resume(run)
    assert plan.sortie == 2 and plan.images == s1["images"] and not plan.closed
    assert plan.remaining_deg > 0 and plan.covered_deg > 0
    second = asyncio.run(resume_flight(plan)).summary
    assert second["landed"] and second["land_reason"] == "round complete"
    assert second["sortie"] == 2 and second["images_total"] == s1["images"] + second["images"]
    _assert_one_closed_round(run)
    log = read_flight_log(run / "flight.jsonl")
    assert [r["message"] for r in log if r.get("message") in ("summary", "resume")] == [
        "summary",
        "resume",
        "summary",
    ]
    # the resumed sortie holds the orbit the first flew, not the distance where it took off
    resumed = next(r for r in log if r.get("message") == "resume")
    assert resumed["target_distance_m"] == pytest.approx(state["target_distance_m"])
    # ... and goes on from its coverage (the sectors its photos cover) and its marker map
    assert resumed["sectors_covered"] >= s1["images"] and resumed["level"] == 1
    assert (run / "markers.csv").is_file() and resumed["marker_map"] is True
    photos = [r["index"] for r in log if r["kind"] == "photo"]
    assert photos == list(range(1, len(photos) + 1))
    # nothing is left to fly: a third resume is refused in one line
    with pytest.raises(ValueError, match="already closed"):
        asyncio.run(resume_flight(plan_resume(run)))


def test_a_killed_flight_leaves_a_valid_folder_and_resumes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    config = tmp_path / "fly.toml"
    config.write_text(
        'detector = "truth"\nvideo_size = [160, 120]\nstill_size = [160, 120]\n'
        f"shots = {SHOTS}\n[mission]\nround_fraction = {FRACTION}\noverlap_deg = 0\n",
        encoding="utf-8",
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2] / "src")}
    killed = subprocess.run(
        [
            sys.executable,
            "-m",
            "orbitscan",
            "fly",
            "--config",
            str(config),
            "--out",
            str(run),
            "--fault",
            "kill@16",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert killed.returncode == 137, killed.stderr[-2000:]
    assert killed.stdout == ""  # killed: no summary
    check = check_dataset(run)
    assert check.ok and len(check.committed) >= 2, check
    state = read_mission_state(run)
    assert state is not None and state["status"] == "flying"  # it never landed
    assert state["images"] == len(check.committed)
    read_flight_log(run / "flight.jsonl")  # whole lines up to the kill
    # the same folder again without --resume is refused in one line
    again = subprocess.run(
        [sys.executable, "-m", "orbitscan", "fly", "--config", str(config), "--out", str(run)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert again.returncode == 2 and "--resume" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    resumed = subprocess.run(
        [sys.executable, "-m", "orbitscan", "fly", "--resume", str(run), "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    summary = json.loads(resumed.stdout)
    assert summary["land_reason"] == "round complete" and summary["sortie"] == 2
    _assert_one_closed_round(run)


def test_a_two_level_run_stopped_on_level_1_resumes_there_and_flies_level_2(
    tmp_path: Path,
) -> None:
    run = tmp_path / "run"
    config = tmp_path / "fly.toml"
    config.write_text(
        'scene = "tower"\nlevels = 2\nshots = 12\nseed = 2\ndetector = "truth"\n'
        "video_size = [160, 120]\nstill_size = [160, 120]\n"
        f"[mission]\nround_fraction = {FRACTION}\noverlap_deg = 0\n",
        encoding="utf-8",
    )
    cfg = replace(load_fly_config(config, out=str(run)), faults=parse_faults(["battery@20.5:20"]))
    s1 = asyncio.run(run_flight(cfg)).summary
    assert "reserve" in s1["land_reason"] and s1["images"] >= 2
    state = read_mission_state(run)
    assert state is not None and state["level"] == 1 and state["levels"] == 2
    plan = plan_resume(run)
    assert plan.level == 1 and plan.levels_total == 2 and not plan.closed
    s2 = asyncio.run(resume_flight(plan)).summary
    assert s2["land_reason"] == "round complete" and s2["sortie"] == 2
    rows = read_poses_csv(run / "poses.csv")
    heights = np.array([float(r["rel_alt_m"]) for r in rows])
    low = heights < heights[0] + 1.0
    n1 = int(low.sum())
    # level 1 went on from where it stopped (one step on, no photo twice), then level 2 above
    assert low[:n1].all() and not low[n1:].any() and len(rows) - n1 >= 5
    a = _angles(run, "tower")[:n1]
    gaps = np.diff(a)
    step = 2 * math.pi / 12
    assert 0.5 * step < gaps.min() and gaps.max() < 1.5 * step, np.degrees(gaps)
    assert a[-1] - a[0] >= 2 * math.pi * FRACTION - 0.5 * step
    after = read_mission_state(run)
    assert after is not None and after["round_closed"] and after["level"] == 2
    assert after["level_first_image"] == n1 + 1 and after["images"] == len(rows)
    check = check_dataset(run)
    assert check.ok and list(check.committed) == [
        f"IMG_{k:04d}.jpg" for k in range(1, len(rows) + 1)
    ]

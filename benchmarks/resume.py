"""Run folders that lose nothing (issue 15): a landing on the battery reserve and a killed
process, each resumed, must give one closed round that reconstructs as one model.

    python benchmarks/resume.py [--shots 48] [--seed 0] [--no-reconstruct]

Flies, through the CLI in subprocesses (a kill must really end a process):

- ``fly --fault battery@25`` (the charge drops to 25 % at take-off; the mission lands on its
  20 % reserve mid-round), then ``fly --resume``;
- ``fly --fault kill@60`` (os._exit at 60 s of vehicle time, no clean-up), then ``fly --resume``;
- the tower, 2 levels, 24 shots, ``--fault battery@20.5:40`` (a landing on level 1), then
  ``fly --resume`` (the rest of level 1, then level 2);

and prints ``name: value unit`` lines: the photos of each sortie, whether the dataset agrees
(images/ = poses.csv = side files, numbered 1..N, no repeat), the largest and smallest heading
step between neighbouring photos around the object (a hole or a doubled viewpoint at the
resume point shows there), the round closed, the battery plans (the first sortie's from the
charge at take-off, the resumed one's of what is left), and ``orbitscan reconstruct``'s images
registered in one model.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.dataset_repair import check_dataset
from orbitscan.io.run_folder import read_mission_state
from orbitscan.sim.scene import load_scene


def _cli(*args: str) -> tuple[int, dict[str, Any] | None, str]:
    p = subprocess.run(
        [sys.executable, "-m", "orbitscan", *args], capture_output=True, text=True, check=False
    )
    try:
        doc = json.loads(p.stdout) if p.stdout.strip() else None
    except json.JSONDecodeError:
        doc = None
    return p.returncode, doc, p.stderr


def _steps_deg(run: Path, scene: str | None = None) -> tuple[float, float, float]:
    """Smallest and largest step between neighbouring photos of the first level around the
    object, and its sweep (deg)."""
    centre = load_scene(scene).object_centre_in_world
    rows = read_poses_csv(run / "poses.csv")
    rows = [r for r in rows if abs(float(r["rel_alt_m"]) - float(rows[0]["rel_alt_m"])) < 1.0]
    x = np.array([r["true_east_m"] for r in rows]) - centre[0]
    y = np.array([r["true_north_m"] for r in rows]) - centre[1]
    a = np.degrees(np.unwrap(np.arctan2(y, x)))
    d = np.diff(a)
    return float(d.min()), float(d.max()), float(a[-1] - a[0])


def _case(
    name: str,
    fault: str,
    root: Path,
    shots: int,
    seed: int,
    rebuild: bool,
    scene: list[str] | None = None,
) -> None:
    run = root / name
    common = ["--json"]
    rc1, s1, _err1 = _cli("fly", "--out", str(run), "--shots", str(shots), "--seed", str(seed),
                         "--fault", fault, *(scene or []), *common)  # fmt: skip
    print(f"{name}_first_exit: {rc1} code")
    if s1 is not None and "battery_plan" in s1:
        print(f"{name}_first_plan_batteries: {s1['battery_plan']['batteries']} batteries")
    first = len(check_dataset(run).committed)
    print(f"{name}_first_photos: {first} photos")
    if s1 is not None:
        print(f"{name}_first_land_reason: {s1['land_reason']!r}")
    folder_ok = check_dataset(run).ok
    print(f"{name}_folder_valid_after_first: {int(folder_ok)} bool")
    rc2, s2, err2 = _cli("fly", "--resume", str(run), *common)
    print(f"{name}_resume_exit: {rc2} code")
    if s2 is not None and "battery_plan" in s2:
        bp = s2["battery_plan"]
        print(f"{name}_resume_plan: {bp['batteries']} batteries for {bp['photos']} photos")
    if rc2 != 0:
        print(f"{name}_resume_error: {err2.strip().splitlines()[-1:]!r}")
        return
    assert s2 is not None
    check = check_dataset(run)
    n = len(check.committed)
    numbered = list(check.committed) == [f"IMG_{k:04d}.jpg" for k in range(1, n + 1)]
    print(f"{name}_resume_photos: {s2['images']} photos")
    print(f"{name}_total_photos: {n} photos")
    print(f"{name}_dataset_agrees: {int(check.ok and numbered)} bool")
    state = read_mission_state(run) or {}
    print(f"{name}_round_closed: {int(bool(state.get('round_closed')))} bool")
    print(f"{name}_levels_closed: {s2.get('rounds')} of {state.get('levels')} levels")
    lo, hi, span = _steps_deg(run, "tower" if scene else None)
    step = 360.0 / shots
    print(f"{name}_step_min: {lo / step:.2f} steps")
    print(f"{name}_step_max: {hi / step:.2f} steps")
    print(f"{name}_swept: {span:.1f} deg")
    if rebuild:
        rc3, rec, err3 = _cli("reconstruct", str(run), "--no-dense", "--json")  # sparse: one model?
        print(f"{name}_reconstruct_exit: {rc3} code")
        if rec is None:
            print(f"{name}_reconstruct_error: {err3.strip().splitlines()[-1:]!r}")
            return
        print(f"{name}_models: {rec.get('models')} models")
        print(f"{name}_registered: {rec.get('images_registered')} of {rec.get('images_total')}")
        print(f"{name}_registered_frac: {rec.get('images_registered', 0) / max(n, 1):.3f} frac")
        print(f"{name}_camera_rmse_pct_radius: {rec.get('camera_rmse_pct_radius')} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shots", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-reconstruct", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for name, fault in (("battery25", "battery@25"), ("kill60", "kill@60")):
            _case(name, fault, Path(d), args.shots, args.seed, not args.no_reconstruct)
        # a two-level run stopped on its first level: the resume goes on there, then level 2
        small = Path(d) / "tower.toml"
        small.write_text("still_size = [800, 600]\n", encoding="utf-8")
        tower = ["--scene", "tower", "--levels", "2", "--config", str(small)]
        _case("tower2-battery", "battery@20.5:40", Path(d), 24, 2, not args.no_reconstruct,
              scene=tower)  # fmt: skip


if __name__ == "__main__":
    main()

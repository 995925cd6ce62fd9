"""Rounds with a biased compass: the servo's single-level round closes where it should.

With the servo controller on a single-level orbit the mission maps the balls and counts its
round on the compass corrected by the map (core/mission/mapped.py, rounds.py). Each scene is
flown without a bias and with ``--fault compass-bias@+B`` and ``@-B`` (the compass reads B deg
clockwise of the true heading from take-off on), 48 shots, the same seed, and judged on the
truth the simulator keeps for every photo (poses.csv):

- ``swept_true_heading_deg``: the true heading turned from the first photo to the last (the
  round is 360 deg plus the mission's overlap, 10 deg, ended at the first photo at or past it);
- ``swept_position_deg``: the drone's true angle around the object's centre over the same photos;
- ``compass_minus_true_deg``: the bias the photos' recorded headings carry (median);
- ``landed``, ``round_complete``, the radial and heading error figures of the summary.

A bias that leaked into the count would end the round early or late by up to the bias.
Prints ``name: value unit`` lines.

Run: ``.venv/bin/python benchmarks/compass_bias.py [--bias DEG] [--shots N]
[--scenes default,benchmarks/scenes/ellipse8-orange.toml,windy] [--video WxH] [--seed N]
[--biases 0,10,-10] [--keep DIR]``
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import dataclasses
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.fly import run_flight
from orbitscan.sim.scene import load_scene

SCENES = ("default", "benchmarks/scenes/ellipse8-orange.toml", "windy")


def swept_figures(poses_csv: Path, centre_xy: np.ndarray) -> dict[str, float]:
    """True heading and true angle around ``centre_xy`` turned from the first photo to the
    last (deg), and the median compass-minus-true heading of the photos (deg); NaN without
    two photos."""
    rows = []
    if poses_csv.is_file():
        with poses_csv.open(encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    if len(rows) < 2:
        nan = float("nan")
        return {
            "swept_true_heading_deg": nan,
            "swept_position_deg": nan,
            "compass_minus_true_deg": nan,
        }
    xy = np.array([[float(r["true_east_m"]), float(r["true_north_m"])] for r in rows])
    angle = np.unwrap(np.arctan2(xy[:, 1] - centre_xy[1], xy[:, 0] - centre_xy[0]))
    true = np.radians([float(r["true_heading_deg"]) for r in rows])
    compass = np.radians([float(r["heading_deg"]) for r in rows])
    heading = np.unwrap(true)
    bias = np.angle(np.exp(1j * (compass - true)))
    return {
        "swept_true_heading_deg": abs(math.degrees(heading[-1] - heading[0])),
        "swept_position_deg": abs(math.degrees(angle[-1] - angle[0])),
        "compass_minus_true_deg": math.degrees(float(np.median(bias))),
    }


def fly_once(
    scene_name: str, bias_deg: float, shots: int, video: tuple[int, int], seed: int, out: Path
) -> dict[str, Any]:
    """One flight; its summary and swept figures."""
    scene = load_scene(scene_name)
    cfg = load_fly_config(shots=shots, images="none", video_size=video, out=str(out), seed=seed)
    faults = parse_faults([f"compass-bias@{bias_deg:g}"] if bias_deg else [])
    cfg = dataclasses.replace(cfg, faults=faults)
    result = asyncio.run(run_flight(cfg, scene=scene))
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    return {**result.summary, **swept_figures(Path(result.run_dir) / "poses.csv", centre)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--bias", type=float, default=10.0, help="compass bias, deg (flown + and -)")
    ap.add_argument("--shots", type=int, default=48, help="photos per round")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scenes")
    ap.add_argument("--video", default="640x480", help="video size WxH")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--biases", default=None, help="comma-separated biases (deg) instead")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    args = ap.parse_args()
    w, h = (int(x) for x in args.video.lower().split("x"))
    biases = (
        [float(b) for b in args.biases.split(",")] if args.biases else [0.0, args.bias, -args.bias]
    )
    with tempfile.TemporaryDirectory(prefix="orbitscan-compass-") as tmp:
        root = args.keep or Path(tmp)
        for scene_name in args.scenes.split(","):
            tag = Path(scene_name).stem
            for bias in biases:
                out = root / f"{tag}_{bias:+g}"
                r = fly_once(scene_name, bias, args.shots, (w, h), args.seed, out)
                name = f"compass_bias_{tag}_{'0' if bias == 0 else f'{bias:+g}'}"
                print(f"{name}_compass_minus_true_deg: {r['compass_minus_true_deg']:.1f} deg")
                print(f"{name}_landed: {int(bool(r['landed']))}")
                print(f"{name}_round_complete: {int(r['land_reason'] == 'round complete')}")
                print(f"{name}_images: {r['images']}")
                print(f"{name}_swept_true_heading_deg: {r['swept_true_heading_deg']:.1f} deg")
                print(f"{name}_swept_position_deg: {r['swept_position_deg']:.1f} deg")
                print(f"{name}_radial_error_rms_pct: {r['radial_error_rms_pct']:.2f} %")
                print(f"{name}_heading_error_rms_deg: {r['heading_error_rms_deg']:.2f} deg")
                print(
                    f"{name}_heading_error_max_deg: {r['heading_error_max_deg']:.2f} deg",
                    flush=True,
                )


if __name__ == "__main__":
    main()

"""Marker-orbit mission benchmark: scenes x controllers in the simulator, same seeds.

Prints ``name: value unit`` lines per run and a floor check at the end:

- every run completes its round(s) and lands;
- paper controller with --analysis-latency 3: capture_s / (images - 1) within 20 % of 6 s in
  wind up to 3 m/s (the paper's conditions; in 6 m/s gusts the round and landing are the floor);
- servo controller: capture_s <= 1.2 x (images - 1) x min photo interval, radial error RMS
  <= 3 % of the standoff, heading error RMS <= 2 deg (gusty scenes included).

The full table (``--full``) is circle/ellipse rings x 8/12 markers x red/orange x wind 0/3/6 m/s
x sun high/low/backlit; ``--cover`` is a covering table in which every level of every factor
appears and both controllers fly the same scenes; the default is a representative subset that
fits a loaded 2-core machine.
``--l9`` is an orthogonal array of nine scenes (every wind x sun pair once), both controllers,
the paper loop with the 3 s analysis.
Usage: ``python benchmarks/mission.py [--full | --cover | --l9 | --faults] [--only NAME ...]
[--keep DIR] [--set KEY=VALUE ...]``; ``--set`` overrides a ``[mission]`` key of the fly config
(as written in a config file, e.g. ``--set shift_yaw=none``), values parsed as TOML.

``--faults`` (issue 15, benchmarks/mission_faults.py): the default scene at 48 shots with
``--fault blur-photo@10 --fault dark-photo@20`` against the same flight without faults (both
re-shot, 0 bad photos left, capture time <= 1.1x), and the tower at 3 levels plus the top cap
(every level closes, >= 95 % of the tower's surface seen by >= 3 sharp photos at the planned
GSD, heading RMS <= 1.5 deg, one model); ``--faults --only tower`` flies the tower cases
alone, and prints each level's heading RMS.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import tomli_w

from orbitscan.app.config import load_fly_config
from orbitscan.app.fly import run_flight
from orbitscan.sim.scene import default_scene_path, parse_scene

RED = [200, 25, 30]
# The paper's ~6 s per loop is its own figure, flown in light air; in 6 m/s gusts (std 2.1 m/s)
# a stop-and-go loop waits longer for each stick to settle, and there its floor is the round
# done and landed within one battery (the loop time is printed, not judged)
PAPER_WIND_M_S = 3.0
ORANGE = [235, 110, 20]


def scene_variant(
    *, layout: str, count: int, rgb: list[int], wind_m_s: float, sun: str, seed: int = 0
) -> Any:
    doc = tomllib.loads(default_scene_path().read_text(encoding="utf-8"))
    name = f"{layout}{count}-{'red' if rgb == RED else 'orange'}-w{wind_m_s:g}-{sun}"
    doc["name"] = name
    doc["markers"].update(count=count, rgb=rgb, layout=layout)
    if layout == "ellipse":
        doc["markers"]["semi_axes_m"] = [2.5, 1.9]
        doc["markers"].pop("distance_m", None)
    doc["wind"].update(speed_m_s=wind_m_s, gust_std_m_s=0.35 * wind_m_s, gust_time_s=3.0)
    if sun == "high":
        doc["sun"].update(elevation_deg=65.0, backlit=False)
    elif sun == "low":
        doc["sun"].update(elevation_deg=15.0, backlit=False)
    else:
        doc["sun"].update(elevation_deg=25.0, backlit=True)
    doc["seed"] = seed
    return parse_scene(tomli_w.dumps(doc), source=name)


# A covering table: every level of every factor (layout, markers, colour, wind, sun) appears in
# at least one scene, and both controllers fly every scene with the same seed. The paper loop
# flies 96 shots per round there (29 cm on the 4.5 m orbit), without analysis latency, so that
# the table runs in reasonable time and every run fits one battery: at the paper's 200-shot
# spacing the stop-and-go loop in 6 m/s gusts needed 217 shots and the whole battery (each stick
# waits for the drone to settle, ~1.5 s longer in gusts). The paper-scale runs (200 shots: the
# paper loop with and without the tablet's 3 s analysis time, then the servo) are the last three.
COVER_SCENES = [
    # (layout, markers, colour, wind, sun)
    ("circle", 8, RED, 0.0, "high"),
    ("ellipse", 12, ORANGE, 3.0, "low"),
    ("circle", 12, ORANGE, 6.0, "backlit"),
]


def cover_table() -> list[tuple[Any, ...]]:
    rows = []
    for layout, count, rgb, wind, sun in COVER_SCENES:
        rows.append((layout, count, rgb, wind, sun, "servo", 48, 0.0))
        rows.append((layout, count, rgb, wind, sun, "paper", 96, 0.0))
    rows.append(("circle", 8, RED, 0.0, "high", "paper", 200, 0.0))
    # the paper-scale run with the tablet's analysis time: ~200 images, ~6 s per loop
    rows.append(("circle", 8, RED, 1.0, "high", "paper", 200, 3.0))
    # and the servo loop at the paper's spacing: ~200 images in ~7 min
    rows.append(("circle", 8, RED, 1.0, "high", "servo", 200, 0.0))
    return rows


# An L9 orthogonal array over wind x sun (every pair of their levels once), with the layout
# and marker count on the array's other two columns (three levels folded onto two) and the
# colour alternating: nine scenes, both controllers, the paper loop with the tablet's 3 s
# analysis at 96 shots so that its loop-time floor applies to every row in light air (the six
# at 0 and 3 m/s; the three gusty ones must do their round and land).
L9 = [
    (0, 0, 0, 0),
    (0, 1, 1, 1),
    (0, 2, 2, 2),
    (1, 0, 1, 2),
    (1, 1, 2, 0),
    (1, 2, 0, 1),
    (2, 0, 2, 1),
    (2, 1, 0, 2),
    (2, 2, 1, 0),
]


def l9_table() -> list[tuple[Any, ...]]:
    rows = []
    for k, (w, sun, lay, cnt) in enumerate(L9):
        layout = ("circle", "ellipse", "circle")[lay]
        count = (8, 12, 8)[cnt]
        rgb = RED if k % 2 == 0 else ORANGE
        wind = (0.0, 3.0, 6.0)[w]
        sun_name = ("high", "low", "backlit")[sun]
        rows.append((layout, count, rgb, wind, sun_name, "servo", 48, 0.0))
        rows.append((layout, count, rgb, wind, sun_name, "paper", 96, 3.0))
    return rows


SUBSET = [
    # (layout, markers, colour, wind, sun, controller, shots, latency)
    ("circle", 8, RED, 1.0, "high", "servo", 48, 0.0),
    ("ellipse", 12, ORANGE, 6.0, "high", "servo", 48, 0.0),
    ("circle", 12, RED, 3.0, "backlit", "servo", 48, 0.0),
    ("circle", 8, RED, 1.0, "high", "paper", 200, 3.0),
    ("ellipse", 12, ORANGE, 6.0, "low", "paper", 96, 3.0),
]


def full_table() -> list[tuple[Any, ...]]:
    rows = []
    for layout, count, rgb, wind, sun in itertools.product(
        ("circle", "ellipse"), (8, 12), (RED, ORANGE), (0.0, 3.0, 6.0), ("high", "low", "backlit")
    ):
        rows.append((layout, count, rgb, wind, sun, "servo", 48, 0.0))
        rows.append((layout, count, rgb, wind, sun, "paper", 96, 3.0))
    return rows


def check(s: dict[str, Any], controller: str, latency: float, wind_m_s: float) -> list[str]:
    fails = []
    if not (s["landed"] and s["rounds"] >= 1):
        fails.append(f"round/landing ({s['land_reason']})")
    if controller == "paper" and latency == 3.0 and wind_m_s <= PAPER_WIND_M_S:
        per = s["seconds_per_image"]
        if not abs(per - 6.0) <= 0.2 * 6.0:
            fails.append(f"loop {per:.2f} s not within 20 % of 6 s")
    if controller == "servo":
        if s["capture_s"] > 1.2 * s["camera_floor_s"]:
            fails.append(
                f"capture {s['capture_s']:.1f} s > 1.2 x floor {s['camera_floor_s']:.1f} s"
            )
        if not s["radial_error_rms_pct"] <= 3.0:
            fails.append(f"radial RMS {s['radial_error_rms_pct']:.2f} % > 3 %")
        if not s["heading_error_rms_deg"] <= 2.0:
            fails.append(f"heading RMS {s['heading_error_rms_deg']:.2f} deg > 2 deg")
    return fails


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="the whole scene table (hours)")
    ap.add_argument(
        "--cover", action="store_true", help="every factor level once, both controllers"
    )
    ap.add_argument(
        "--l9", action="store_true", help="nine scenes, an orthogonal array, both controllers"
    )
    ap.add_argument("--only", nargs="*", default=None, help="run names to keep (substring)")
    ap.add_argument("--keep", type=Path, default=None, help="keep run folders here")
    ap.add_argument("--still", default="800x600", help="still size for the runs")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a [mission] key of the fly config (TOML value)",
    )
    ap.add_argument("--faults", action="store_true", help="photo checks, re-shoot, coverage")
    ap.add_argument("--no-reconstruct", action="store_true", help="--faults: no tower model")
    args = ap.parse_args()
    if args.faults:
        from mission_faults import run_faults

        still = tuple(int(x) for x in args.still.split("x"))
        tower_only = bool(args.only) and all("tower" in o for o in args.only)
        return run_faults(args.keep, still, rebuild=not args.no_reconstruct, tower_only=tower_only)
    mission: dict[str, Any] = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--set wants KEY=VALUE, got {item!r}")
        try:
            mission[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            mission[key.strip()] = value  # a bare word: a string
    rows = (
        full_table()
        if args.full
        else cover_table()
        if args.cover
        else l9_table()
        if args.l9
        else SUBSET
    )
    still = tuple(int(x) for x in args.still.split("x"))
    out_root = args.keep or Path(tempfile.mkdtemp(prefix="orbitscan-bench-"))
    results = []
    for layout, count, rgb, wind, sun, controller, shots, latency in rows:
        scene = scene_variant(layout=layout, count=count, rgb=rgb, wind_m_s=wind, sun=sun)
        name = f"{scene.name}-{controller}{shots}" + (f"-lat{latency:g}" if latency else "")
        if args.only and not any(o in name for o in args.only):
            continue
        cfg = load_fly_config(
            controller=controller,
            shots=shots,
            analysis_latency_s=latency,
            out=str(out_root / name),
            still_size=still,
            seed=0,
            mission=mission or None,
        )
        wall = time.monotonic()
        result = asyncio.run(run_flight(cfg, scene=scene))
        s = result.summary
        wall = time.monotonic() - wall
        fails = check(s, controller, latency, wind)
        results.append((name, fails))
        print(f"{name}.images: {s['images']} images")
        print(f"{name}.rounds: {s['rounds']} rounds")
        print(f"{name}.landed: {int(s['landed'])} bool")
        print(f"{name}.capture_s: {s['capture_s']:.1f} s")
        print(f"{name}.camera_floor_s: {s['camera_floor_s']:.1f} s")
        print(f"{name}.seconds_per_image: {s['seconds_per_image']:.2f} s")
        print(f"{name}.corrections: {s['corrections']} commands")
        print(f"{name}.radial_error_rms_pct: {s['radial_error_rms_pct']:.2f} %")
        print(f"{name}.radial_error_max_pct: {s['radial_error_max_pct']:.2f} %")
        print(
            f"{name}.radial_error_rms_from_first_pct: "
            f"{s.get('radial_error_rms_from_first_pct', float('nan')):.2f} %"
        )
        print(f"{name}.heading_error_rms_deg: {s['heading_error_rms_deg']:.2f} deg")
        print(f"{name}.spacing_cv: {s['spacing_cv']:.3f} ratio")
        print(f"{name}.markers_lost_events: {s['markers_lost_events']} events")
        print(
            f"{name}.rounds_from_markers: {s.get('rounds_from_markers') or float('nan'):.3f} rounds"
        )
        print(f"{name}.duration_s: {s['duration_s']:.1f} s")
        print(
            f"{name}.battery_last_frame: {100 * (s.get('battery_last_frame') or float('nan')):.0f} %"
        )
        print(f"{name}.wall_s: {wall:.1f} s")
        print(f"{name}.floors: {'met' if not fails else 'NOT met: ' + '; '.join(fails)}")
        sys.stdout.flush()
    met = sum(1 for _, f in results if not f)
    print(f"mission.floors_met: {met}/{len(results)} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

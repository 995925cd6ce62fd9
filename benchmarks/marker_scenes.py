"""Marker-guided orbits on a spread of scenes (issue 14): radial and heading error, the distance
bias, and the round count with a drifting compass.

Flies every scene of ``benchmarks/scenes/`` whose name is a layout (circle*, ellipse*,
irregular*): 8-14 balls, five colours, sun 10-65 deg, wind 0-6 m/s; servo, 48 shots, the round
closed and landed. Per scene it prints ``name: value unit`` lines:

- ``radial_rms_pct`` / ``heading_rms_deg``: the summary's radial error RMS (% of the standoff)
  and heading error RMS against the true normal of the spline through the true balls;
- ``distance_bias_m``: the median over the orbit's frames of (estimated distance - true
  distance) along the camera axis to that true curve (what the guidance believes minus truth);
- ``radial_mean_m``: the mean signed radial error of the photos (< 0: inside the orbit);
- ``swept_deg``: the camera's true heading swept from the first photo to the last (the plan is
  one round plus the overlap);

and, flown again with the compass drifting by ``--drift-deg`` over the round (the mission reads
a yaw that runs ahead of the truth):

- ``drift.round_turned_deg``: the true heading turned from the round's first photo to the frame
  that ended it; ``drift.count_error_deg`` the mission's count of that turn minus the truth, and
  ``drift.count_error_max_deg`` its worst on any frame of the round;
- ``drift.rounds_ok``: one round landed and its true turn within half the overlap of the plan.
  The simulator's own compass drifts (``fly --fault compass-drift``) and the autopilot flies
  its velocity commands on it as a real one would; ``--drift-in readings`` drifts only what the
  mission reads (sessions 12-13), which the map's velocity frame then turns the wrong way: the
  radial RMS read 0.70-1.45 % there against 0.23-0.74 % with the simulator's compass (session
  14, circle8, ellipse8, irregular10, seeds 0 and 1);
- ``drift.swept_deg`` (the photos' true sweep) and ``drift.sweep_change_deg`` (minus the calm
  compass's). The photos' sweep is not the count: the last photo falls anywhere in the step
  before the round's end, and in gusty air a photo on station is shot up to 0.4 of a step early
  (off station as late). Session 13 tested the photos' sweep and read irregular10-magenta
  seed 0's drifting round (364.7 deg) as wrong; its count was within 0.2 deg of the truth on
  every frame, and its photos from the 42nd on were shot on station, early by the window.

Then the spread: median and worst radial/heading RMS, and the floors of issue 14 (radial <= 2 %
and heading <= 1.5 deg on every scene, medians <= 1 % and <= 1 deg, the 8-ball ellipse's heading
<= 1.0 deg, rounds right with the drifting compass).

Usage: ``python benchmarks/marker_scenes.py [--only NAME ...] [--drift-only NAME ...]
[--no-drift] [--no-map] [--bias] [--video 640x480] [--keep DIR] [--set KEY=VALUE ...]
[--seed N | --seeds A,B,C] [--scenes DIR]``;
``--scenes benchmarks/scenes/tuning`` flies the scenes session 10's cast scale was tuned on
(with ``--seed 7``), ``--scenes benchmarks/scenes/heldout`` those made afterwards and never tuned
on (``heldout2`` after session 11's start-distance fix, ``heldout3`` after session 12's guidance
tilt, two of them on other cameras; ``lowsun`` yellow and orange balls in low sun); ``--no-map`` flies the guidance of before the marker map (one frame's local circle, rounds by
the compass), ``--bias`` only renders start-orbit frames and prints where the one-frame
estimate's distance error comes from (its model on the true centres, the detector's centres).
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import math
import os
import statistics
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

import orbitscan.core.mission.step  # noqa: F401  (the module --no-map patches)
from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.core.frames import rot_z
from orbitscan.core.mission import MissionParams
from orbitscan.core.orbit_metrics import ReferenceCurve, reference_curve
from orbitscan.sim.drone.params import QuadrotorParams
from orbitscan.sim.scene import Scene, load_scene
from orbitscan.vehicles.faults import Fault
from orbitscan.vehicles.sim import SimVehicle
from orbitscan.vehicles.sim_faults import FaultySimVehicle

SCENES = Path(__file__).resolve().parent / "scenes"
LAYOUTS = ("circle", "ellipse", "irregular")
# the drifting-compass runs, by default: a calm circle, the 8-ball ellipse, an irregular ring
DRIFT_DEFAULT = ("circle8-red-calm", "ellipse8-orange", "irregular10-magenta")
STILL = (800, 600)  # the photos are judged (photo checks): not smaller than benchmarks/mission.py's


class DriftingCompass:
    """A vehicle whose reported yaw runs ``rate`` rad/s ahead of the truth from its first
    report on: what the mission reads (telemetry, frames, photos) drifts, the flight does not."""

    def __init__(self, vehicle: Any, rate: float) -> None:
        self._v = vehicle
        self._rate = rate
        self._t0: float | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._v, name)

    def _tel(self, tel: Any) -> Any:
        if self._t0 is None:
            self._t0 = tel.t_s
        return dataclasses.replace(tel, yaw=tel.yaw + self._rate * (tel.t_s - self._t0))

    async def telemetry(self) -> Any:
        return self._tel(await self._v.telemetry())

    async def frame(self) -> Any:
        f = await self._v.frame()
        return dataclasses.replace(f, telemetry=self._tel(f.telemetry))

    async def capture_photo(self) -> Any:
        p = await self._v.capture_photo()
        return dataclasses.replace(p, telemetry=self._tel(p.telemetry))


def axis_distance(curve: ReferenceCurve, xy: np.ndarray, yaw: float) -> float:
    """Horizontal distance from ``xy`` along the heading ``yaw`` to the first crossing of the
    curve (m); NaN when the ray misses it."""
    d = np.array([math.cos(yaw), math.sin(yaw)])
    n = np.array([-d[1], d[0]])
    rel = curve.points - xy
    side = rel @ n
    along = rel @ d
    k = np.flatnonzero(np.sign(side) != np.sign(np.roll(side, -1)))
    best = math.inf
    for i in k:
        j = (i + 1) % len(side)
        t = side[i] / (side[i] - side[j])
        x = along[i] + t * (along[j] - along[i])
        if 0 < x < best:
            best = x
    return best if math.isfinite(best) else float("nan")


def frame_bias(run_dir: Path, scene: Scene) -> tuple[float, float]:
    """Median (estimated - true) distance along the camera axis over the orbit's frames, and
    the median true distance (m)."""
    markers = scene.markers_in_world()[:, :2]
    curve = reference_curve(markers, scene.object_centre_in_world[:2])
    diffs, truths = [], []
    for line in (run_dir / "flight.jsonl").read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if r.get("kind") != "frame" or r.get("phase") != "orbit":
            continue
        est = r.get("distance_m")
        if est is None or not math.isfinite(est) or r.get("true_position") is None:
            continue
        true = axis_distance(curve, np.asarray(r["true_position"][:2]), r["true_heading"])
        if math.isfinite(true):
            diffs.append(est - true)
            truths.append(true)
    if not diffs:
        return float("nan"), float("nan")
    return float(np.median(diffs)), float(np.median(truths))


def swept_deg(run_dir: Path) -> float:
    """The camera's true heading swept from the round's first photo to its last (deg).

    Photos shot after the round, where the coverage left a sector without a good photo (fill
    shots), are left out: one taken on a second pass at the heading of its sector read as a
    step back (ellipse14-red-gusty at session 9's code: a fill photo 73 s after the round's
    last made its 367 deg read as 277.9)."""
    import csv

    if not (run_dir / "poses.csv").is_file():
        return 0.0
    with (run_dir / "poses.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    fill = fill_photos(run_dir)
    h = np.radians([float(r["true_heading_deg"]) for r in rows if r["image"] not in fill])
    if len(h) < 2:
        return 0.0
    # compass headings turn clockwise; the orbit turns the ENU yaw counter-clockwise
    step = -np.angle(np.exp(1j * np.diff(h)))
    return math.degrees(float(np.sum(step)))


def round_count(run_dir: Path) -> tuple[float, float, float]:
    """How the round was counted: the true heading turned from the round's first photo to the
    frame that ended it (deg; the plan is one round plus the overlap), the mission's own count
    of that turn minus the truth (deg) and its worst on any frame of the round (deg).

    The round is counted on ``heading_total`` (the compass plus the map's yaw correction), from
    the first photo's decision to the landing. The photos' sweep (``swept_deg``) also holds where
    the last photo fell in its step and the station window's early or late shot (up to 0.4 of a
    step either way, in gusty air), which a round counted right does not decide. NaN when the
    log holds no round."""
    frames = []
    with (run_dir / "flight.jsonl").open(encoding="utf-8") as f:
        for line in f:
            r = json.loads(line)
            if r.get("kind") == "frame" and r.get("heading_total") is not None:
                frames.append(r)
    first = next(
        (i for i, r in enumerate(frames) if "capture #1" in (r.get("decision") or "")), None
    )
    end = next((i for i, r in enumerate(frames) if r.get("phase") in ("landing", "done")), None)
    nan = float("nan")
    if first is None or end is None or end <= first:
        return nan, nan, nan
    total = np.array([r["heading_total"] for r in frames[first : end + 1]])
    true = np.unwrap([r["true_heading"] for r in frames[first : end + 1]])
    err = np.degrees((total - total[0]) - (true - true[0]))
    return math.degrees(float(true[-1] - true[0])), float(err[-1]), float(np.abs(err).max())


def fill_photos(run_dir: Path) -> set[str]:
    """The images shot after the round (the mission's own heading count past one round and the
    overlap plus half a step): the coverage's fill shots."""
    frames: list[tuple[float, float]] = []
    photos: list[tuple[float, str]] = []
    for line in (run_dir / "flight.jsonl").read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if r.get("kind") == "frame" and r.get("heading_total") is not None:
            frames.append((float(r["t_s"]), float(r["heading_total"])))
        elif r.get("kind") == "photo":
            photos.append((float(r["t_s"]), str(r["image"])))
    if not frames or not photos:
        return set()
    t = np.array([f[0] for f in frames])
    total = np.array([f[1] for f in frames])

    def turned(ts: float) -> float:
        return float(total[max(0, int(np.searchsorted(t, ts, side="right")) - 1)])

    params = MissionParams()
    end = params.round_angle + 0.5 * params.step_angle
    start = turned(photos[0][0])
    return {name for ts, name in photos if turned(ts) - start > end}


def bias_sources(scene: Scene, video: tuple[int, int]) -> dict[str, float]:
    """Where the distance estimate's error comes from, on frames of the start orbit (exact
    poses, 15 deg apart): median and worst (estimate - truth) along the axis of the one-frame
    estimator on the true ball centres (its model: the local circle, the cast), and what the
    detected centres add to it (the detector, shadows and low sun); metres."""
    from orbitscan.core.guidance import ViewGeometry, estimate_trajectory
    from orbitscan.core.markers import calibrate_markers, detect_markers
    from orbitscan.vehicles.sim_frames import render_orbit_frames

    bearings = tuple(float(b) for b in np.arange(0.0, 360.0, 15.0))
    ref, frames = render_orbit_frames(scene, video, bearings, still_size=(800, 600))
    h, w = ref.shape[:2]
    cal = calibrate_markers(ref, point=((w - 1) / 2, (h - 1) / 2))
    curve = reference_curve(scene.markers_in_world()[:, :2], scene.object_centre_in_world[:2])
    c = scene.object_centre_in_world[:2]
    model, detector = [], []
    for f in frames:
        b = math.radians(90.0 - f.bearing_deg)
        xy = c + scene.orbit_radius_m * np.array([math.cos(b), math.sin(b)])
        yaw = math.atan2(c[1] - xy[1], c[0] - xy[0])
        truth = axis_distance(curve, xy, yaw)
        geom = ViewGeometry(
            intrinsics=f.intrinsics,
            height_m=f.height_m,
            gimbal_pitch=f.gimbal_pitch,
            marker_radius_m=scene.marker_radius_m,
        )
        seen = f.visible_frac >= 0.9
        est_true = estimate_trajectory(f.markers_uv[seen], geom)
        found = detect_markers(f.image, cal)
        found = found if isinstance(found, tuple) else ()
        uv = np.array([[m.u, m.v] for m in found], float).reshape(-1, 2)
        est_det = estimate_trajectory(uv, geom)
        if est_true and math.isfinite(truth):
            model.append(est_true.distance_m - truth)
            if est_det:
                detector.append(est_det.distance_m - est_true.distance_m)
    out = {}
    for name, v in (("model", model), ("detector", detector)):
        a = np.array(v) if v else np.array([float("nan")])
        out[f"{name}_median_m"] = float(np.median(a))
        out[f"{name}_worst_m"] = float(a[np.argmax(np.abs(a))])
    return out


def planned_standoff(scene: Scene) -> float:
    """The scene's planned standoff (m): the camera's distance to the curve through the balls
    at the start pose, which the judge measures the radial error against (app/summary.py)."""
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    curve = reference_curve(scene.markers_in_world()[:, :2], centre)
    body = np.asarray(scene.start.position_in_world, float)[:2]
    offset = np.asarray(QuadrotorParams().camera_offset_in_body, float)[:2]
    camera = body + rot_z(scene.start.yaw)[:2, :2] @ offset
    d, _ = curve.signed_distance(camera.reshape(1, 2))
    return float(d[0])


def fly(
    scene: Scene,
    out: Path,
    video: tuple[int, int],
    mission: dict[str, Any],
    drift: float,
    seed: int = 0,
    standoff: float | None = None,
    drift_in: str = "readings",
) -> dict[str, Any]:
    cfg = load_fly_config(
        controller="servo",
        shots=48,
        out=str(out),
        video_size=video,
        still_size=STILL,
        seed=seed,
        standoff=standoff,
        mission=mission or None,
    )
    veh: Any
    if drift and drift_in == "autopilot":
        # the simulator's compass drifts: the autopilot flies on it too (fly --fault)
        rate = Fault(kind="compass-drift", drift_deg_min=-math.degrees(drift) * 60.0)
        veh = FaultySimVehicle(scene, faults=(rate,), seed=seed, video_size=video, still_size=STILL)
    else:
        veh = SimVehicle(scene, seed=seed, video_size=video, still_size=STILL)
        if drift:
            veh = DriftingCompass(veh, drift)
    try:
        result = asyncio.run(run_flight(cfg, scene=scene, vehicle=veh))
    finally:
        asyncio.run(veh.close())
    return result.summary


def scene_files(only: list[str] | None, folder: Path = SCENES) -> list[Path]:
    files = sorted(p for p in folder.glob("*.toml") if p.stem.startswith(LAYOUTS))
    return [p for p in files if not only or any(o in p.stem for o in only)]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", nargs="*", default=None, help="scene names to fly (substring)")
    ap.add_argument("--drift-only", nargs="*", default=None, help="scenes flown with the drift")
    ap.add_argument("--no-drift", action="store_true", help="skip the drifting-compass runs")
    ap.add_argument("--drift-deg", type=float, default=10.0, help="compass drift over a round")
    ap.add_argument(
        "--drift-in",
        choices=("readings", "autopilot"),
        default="autopilot",
        help="autopilot: the simulator's compass drifts (fly --fault compass-drift) and the "
        "autopilot flies its velocity commands on it, as a real one; readings: only what the "
        "mission reads drifts (the benchmark's compass of sessions 12-13)",
    )
    ap.add_argument("--video", default="640x480", help="video (analysis) size")
    ap.add_argument("--keep", type=Path, default=None, help="keep run folders here")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--seed", type=int, default=0, help="the flight's seed (the drone's noise)")
    ap.add_argument(
        "--seeds",
        default=None,
        help="several flight seeds, comma-separated (each scene flown once per seed; the spread "
        "is over every flight: one seed is one draw of the estimator's biases for all scenes)",
    )
    ap.add_argument("--scenes", type=Path, default=SCENES, help="folder of scene files")
    ap.add_argument("--bias", action="store_true", help="only the distance bias's sources")
    ap.add_argument(
        "--standoff",
        choices=("plan", "start"),
        default="plan",
        help="plan: fly the scene's planned standoff (fly --standoff, the markers' distance); "
        "start: hold the distance measured at the start pose (the code before session 11)",
    )
    ap.add_argument(
        "--no-map", action="store_true", help="steer on one frame's balls (the code before the map)"
    )
    args = ap.parse_args()
    if args.no_map:
        # the frame's own estimate and the compass's heading, as before the marker map (the
        # package's ``step`` attribute is the function: take the module itself)
        mission_step = sys.modules["orbitscan.core.mission.step"]
        mission_step.map_frame = lambda s, obs, params, geom, est, motion: (s, est)  # type: ignore[attr-defined]
    mission: dict[str, Any] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        mission[key.strip()] = tomllib.loads(f"v = {value}")["v"]
    video = tuple(int(x) for x in args.video.split("x"))
    assert len(video) == 2
    root = args.keep or Path(tempfile.mkdtemp(prefix="orbitscan-markerscenes-"))
    radial: dict[str, float] = {}
    heading: dict[str, float] = {}
    rounds_ok: dict[str, bool] = {}
    same_round: dict[str, bool] = {}
    drift_names = args.drift_only if args.drift_only is not None else DRIFT_DEFAULT
    if args.bias:
        for path in scene_files(args.only, args.scenes):
            for k, v in bias_sources(load_scene(path), video).items():
                print(f"{path.stem}.bias.{k}: {v:+.3f} m")
            sys.stdout.flush()
        return 0
    seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else [args.seed]
    runs = [(p, seed) for p in scene_files(args.only, args.scenes) for seed in seeds]
    for path, seed in runs:
        scene = load_scene(path)
        name = path.stem if len(seeds) == 1 else f"{path.stem}@seed{seed}"
        wall = time.monotonic()
        standoff = planned_standoff(scene) if args.standoff == "plan" else None
        s = fly(scene, root / name, video, mission, 0.0, seed, standoff)
        bias, true_d = frame_bias(root / name, scene)
        if not s["images"]:
            print(f"{name}.failed: {s['land_reason']}")
        radial[name] = s["radial_error_rms_pct"]
        heading[name] = s["heading_error_rms_deg"]
        print(f"{name}.radial_rms_pct: {s['radial_error_rms_pct']:.2f} %")
        print(f"{name}.heading_rms_deg: {s['heading_error_rms_deg']:.2f} deg")
        print(f"{name}.radial_from_first_pct: {s.get('radial_error_rms_from_first_pct', 0):.2f} %")
        print(f"{name}.distance_bias_m: {bias:+.3f} m (true distance {true_d:.2f} m)")
        print(f"{name}.images: {s['images']} images")
        print(f"{name}.rounds: {s['rounds']} rounds, landed {int(s['landed'])}")
        calm = swept_deg(root / name)
        print(f"{name}.swept_deg: {calm:.1f} deg")
        print(f"{name}.fill_photos: {len(fill_photos(root / name))} images")
        print(f"{name}.lost_events: {s['markers_lost_events']} events")
        print(f"{name}.wall_s: {time.monotonic() - wall:.0f} s")
        sys.stdout.flush()
        if not args.no_drift and any(d in name for d in drift_names):
            rate = math.radians(args.drift_deg) / s["capture_s"] if s["capture_s"] > 0 else 0.0
            sd = fly(
                scene, root / f"{name}-drift", video, mission, rate, seed, standoff, args.drift_in
            )
            swept = swept_deg(root / f"{name}-drift")
            plan = 360.0 + math.degrees(MissionParams().overlap)
            turned, count_err, worst_err = round_count(root / f"{name}-drift")
            # one round, landed, its end within half the overlap of the plan's heading
            ok = bool(sd["landed"] and sd["rounds"] == 1 and abs(turned - plan) <= 5.0)
            rounds_ok[name] = ok
            same_round[name] = bool(sd["landed"] and sd["rounds"] == 1 and abs(swept - calm) <= 5.0)
            print(f"{name}.drift.swept_deg: {swept:.1f} deg (plan {plan:.0f})")
            print(
                f"{name}.drift.sweep_change_deg: {swept - calm:+.1f} deg (against the calm compass)"
            )
            print(f"{name}.drift.round_turned_deg: {turned:.1f} deg (plan {plan:.0f})")
            print(f"{name}.drift.count_error_deg: {count_err:+.2f} deg (at the round's end)")
            print(f"{name}.drift.count_error_max_deg: {worst_err:.2f} deg (any frame)")
            print(f"{name}.drift.radial_rms_pct: {sd['radial_error_rms_pct']:.2f} %")
            print(f"{name}.drift.heading_rms_deg: {sd['heading_error_rms_deg']:.2f} deg")
            print(f"{name}.drift.rounds_ok: {int(ok)} bool")
            sys.stdout.flush()
    if not radial:
        print("marker_scenes: no scene matched", file=sys.stderr)
        return 2
    med_r = statistics.median(radial.values())
    med_h = statistics.median(heading.values())
    print(f"spread.radial_rms_median_pct: {med_r:.2f} %")
    print(f"spread.radial_rms_max_pct: {max(radial.values()):.2f} %")
    print(f"spread.heading_rms_median_deg: {med_h:.2f} deg")
    print(f"spread.heading_rms_max_deg: {max(heading.values()):.2f} deg")
    floors = {
        "radial <= 2 % every scene": max(radial.values()) <= 2.0,
        "heading <= 1.5 deg every scene": max(heading.values()) <= 1.5,
        "radial median <= 1 %": med_r <= 1.0,
        "heading median <= 1 deg": med_h <= 1.0,
    }
    ellipse8 = [v for k, v in heading.items() if k.split("@")[0] == "ellipse8-orange"]
    if ellipse8:
        floors["8-ball ellipse heading <= 1.0 deg"] = max(ellipse8) <= 1.0
    if len(seeds) > 1:
        for path in scene_files(args.only, args.scenes):
            per = [v for k, v in radial.items() if k.split("@")[0] == path.stem]
            print(f"{path.stem}.radial_rms_median_over_seeds_pct: {statistics.median(per):.2f} %")
    if rounds_ok:
        floors["rounds right, drifting compass"] = all(rounds_ok.values())
        # the photos fall on the shot steps (7.5 deg at 48 a round): the last one of a round
        # ends anywhere in the step before 360 deg + overlap, so the calm flight's own sweep
        # (363.7-371.9 deg over the named scenes) is the drift's fairer reference
        floors["drift sweep within 5 deg of the calm flight's"] = all(same_round.values())
    for k, v in floors.items():
        print(f"floor: {k}: {'met' if v else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``benchmarks/mission.py --faults``: photo checks, re-shoot and coverage in the simulator.

Prints ``name: value unit`` lines and the floors of issue 15:

- default scene, 48 shots, ``--fault blur-photo@10 --fault dark-photo@20``: both re-shot, 0 bad
  photos in the final set, capture time <= 1.1x the same seeded flight without faults (the two
  flown one after the other in this process: a ratio within one run);
- tower scene, 3 levels and the top cap: every level closes (its round flown and no sector
  missing), >= 95 % of the tower's surface seen by >= 3 sharp photos at the planned GSD
  (sim/coverage_truth.py, ray cast on the truth mesh), heading RMS <= 1.5 deg, and its photos
  of all levels reconstructed (sparse, ``orbitscan reconstruct``'s defaults) as one model with
  every image registered (``faults.tower-odometry.registered: N of M``; ``--no-reconstruct``
  leaves it out).

"Bad photos in the final set" is judged again from the JPEGs in images/ alone: each photo's
sharpness and brightness against the median of its 5 neighbours in the orbit, with the
in-flight thresholds; and the faulted photos' times must be in images/rejected/, not poses.csv.
"""

from __future__ import annotations

import asyncio
import csv
import dataclasses
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.fly import run_flight
from orbitscan.core.photo_checks import PhotoCheckParams, exposure_figures, image_sharpness
from orbitscan.io.cameras import find_camera
from orbitscan.io.dataset import read_poses_csv
from orbitscan.sim.coverage_truth import SurfaceCoverageParams, surface_coverage
from orbitscan.sim.object_mesh import object_mesh_in_world
from orbitscan.sim.scene import load_scene

__all__ = ["run_faults"]

DEFAULT_FAULTS = ("blur-photo@10", "dark-photo@20")


def _fly(out: Path, still: tuple[int, int], **kw: Any) -> tuple[dict[str, Any], float]:
    faults = kw.pop("faults", ())
    mission = kw.pop("mission", {})
    cfg = load_fly_config(out=str(out), still_size=still, seed=kw.pop("seed", 0), **kw)
    cfg = dataclasses.replace(
        cfg, faults=parse_faults(list(faults)), mission={**cfg.mission, **mission}
    )
    wall = time.monotonic()
    result = asyncio.run(run_flight(cfg))
    return result.summary, time.monotonic() - wall


def _rotation_wxyz(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def photo_poses_from_run(run_dir: Path) -> list[np.ndarray]:
    """The true world_from_camera of every photo in a run's poses.csv (its truth columns)."""
    out = []
    for row in read_poses_csv(Path(run_dir) / "poses.csv"):
        q = np.array([row["true_qw"], row["true_qx"], row["true_qy"], row["true_qz"]], float)
        p = np.array([row["true_east_m"], row["true_north_m"], row["true_up_m"]], float)
        if not (np.isfinite(q).all() and np.isfinite(p).all()):
            continue
        t = np.eye(4)
        t[:3, :3] = _rotation_wxyz(q)
        t[:3, 3] = p
        out.append(t)
    return out


def _log(run: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (run / "flight.jsonl").read_text().splitlines()]


def bad_photos_in_dataset(run: Path, p: PhotoCheckParams = PhotoCheckParams()) -> list[str]:
    """Images of images/ whose sharpness or brightness is off their 5 orbit neighbours'
    median by the in-flight thresholds (judged from the files alone)."""
    names = sorted(x.name for x in (run / "images").glob("IMG_*.jpg"))
    sharp, bright = [], []
    for name in names:
        img = cv2.imread(str(run / "images" / name), cv2.IMREAD_GRAYSCALE)
        sharp.append(image_sharpness(img))
        bright.append(exposure_figures(img, p)[2])
    bad = []
    for i, name in enumerate(names):
        nb = [j for j in range(max(0, i - 3), min(len(names), i + 4)) if j != i]
        if not nb:
            continue
        s_ref = float(np.median([sharp[j] for j in nb]))
        b_ref = float(np.median([bright[j] for j in nb]))
        if sharp[i] < p.min_sharpness_ratio * s_ref or not (
            p.min_brightness_ratio * b_ref <= bright[i] <= p.max_brightness_ratio * b_ref
        ):
            bad.append(name)
    return bad


def judge_time_ms(run: Path) -> tuple[float, float]:
    """Median and largest wall time (ms) of measuring and judging one photo of ``run`` (its
    JPEGs decoded first, as the camera delivers pixels), against its neighbours."""
    from orbitscan.core.photo_checks import CheckHistory, judge_photo, measure_photo, remember_good

    k = find_camera("phantom4").intrinsics
    history = CheckHistory()
    times = []
    for path in sorted((run / "images").glob("IMG_*.jpg")):
        img = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        t0 = time.perf_counter()
        f = measure_photo(img, blur_px=0.3, markers=6, object_offset=0.0, overlap=0.9)
        judge_photo(f, history, camera=k)
        times.append(1000.0 * (time.perf_counter() - t0))
        history = remember_good(history, f, None)
    return float(np.median(times)), float(np.max(times))


def _default_runs(root: Path, still: tuple[int, int]) -> list[str]:
    clean, wall0 = _fly(root / "default-clean", still, shots=48)
    faulty, wall1 = _fly(root / "default-faults", still, shots=48, faults=DEFAULT_FAULTS)
    return report_default(root, clean, faulty, wall0 + wall1)


def report_default(
    root: Path, clean: dict[str, Any], faulty: dict[str, Any], wall_s: float
) -> list[str]:
    """The default-scene lines and floors from the two flights' folders and summaries."""
    fails = []
    run = root / "default-faults"
    checks = [r for r in _log(run) if r["kind"] == "photo_check"]
    reshot = [r for r in checks if r["action"] == "reshoot"]
    injected = faulty.get("faults_injected", [])
    kinds = [str(f.get("kind") or f.get("fault", "")).split("@")[0] for f in injected]
    fault_t = [
        float(f["t_s"])
        for f, kind in zip(injected, kinds, strict=True)
        if kind in ("blur-photo", "dark-photo")
    ]
    kept_t = [float(r["t_s"]) for r in read_poses_csv(run / "poses.csv")]
    rej = run / "images" / "rejected" / "rejected.csv"
    rejected_t = [float(r["t_s"]) for r in csv.DictReader(rej.open())] if rej.is_file() else []
    caught = sum(any(abs(t - r) < 1e-3 for r in rejected_t) for t in fault_t)
    leaked = sum(any(abs(t - k) < 1e-3 for k in kept_t) for t in fault_t)
    bad = bad_photos_in_dataset(run)
    ratio = faulty["capture_s"] / clean["capture_s"] if clean["capture_s"] > 0 else math.nan
    clean_checks = [r for r in _log(root / "default-clean") if r["kind"] == "photo_check"]
    print(f"faults.default.clean_capture_s: {clean['capture_s']:.1f} s")
    print(f"faults.default.faulty_capture_s: {faulty['capture_s']:.1f} s")
    print(f"faults.default.capture_ratio: {ratio:.3f} ratio")
    print(f"faults.default.faults_injected: {len(fault_t)} photos")
    print(f"faults.default.faulted_put_aside: {caught} photos")
    print(f"faults.default.faulted_in_dataset: {leaked} photos")
    print(f"faults.default.reshoots: {len(reshot)} photos")
    print(f"faults.default.bad_photos_in_final_set: {len(bad)} photos")
    print(f"faults.default.images: {faulty['images']} images")
    print(f"faults.default.clean_reshoots: "
          f"{sum(r['action'] != 'keep' for r in clean_checks)} photos")  # fmt: skip
    for key, unit in (("radial_error_rms_pct", "%"), ("heading_error_rms_deg", "deg")):
        print(f"faults.default.clean_{key}: {clean[key]:.2f} {unit}")
        print(f"faults.default.faulty_{key}: {faulty[key]:.2f} {unit}")
    med, worst = judge_time_ms(run)
    print(f"faults.default.judge_ms_median: {med:.1f} ms")
    print(f"faults.default.judge_ms_max: {worst:.1f} ms")
    print(f"faults.default.wall_s: {wall_s:.1f} s")
    if len(fault_t) != 2 or caught != 2 or leaked or len(reshot) < 2:
        fails.append(f"faulted photos: {len(fault_t)} injected, {caught} put aside, {leaked} kept")
    if bad:
        fails.append(f"bad photos in the final set: {bad}")
    if not ratio <= 1.1:
        fails.append(f"capture ratio {ratio:.3f} > 1.1")
    return fails


def report_tower_model(run: Path, pre: str) -> list[str]:
    """The sparse reconstruction of all the tower's levels and the cap (io/reconstruct, the
    reconstruct verb's defaults, no dense model): images registered, in how many models, the
    camera RMSE against the true centres as % of the orbit radius."""
    from orbitscan.io.reconstruct import reconstruct_run

    wall = time.monotonic()
    rep = reconstruct_run(run)
    print(f"{pre}.registered: {rep.images_registered} of {rep.images_total}")
    print(f"{pre}.models: {rep.models} models")
    print(f"{pre}.model_sizes: {' '.join(str(n) for n in rep.model_sizes)} images")
    rmse = rep.camera_rmse_pct_radius
    print(f"{pre}.camera_rmse_pct_radius: {rmse if rmse is not None else math.nan:.3f} %")
    print(f"{pre}.reconstruct_pairs: {rep.pairs} pairs")
    print(f"{pre}.reconstruct_wall_s: {time.monotonic() - wall:.0f} s")
    # one model that is the tower: every image in it, and the cameras where they flew (a
    # degenerate model registers everything at centimetre reprojection error, cameras metres off)
    ok = rep.models == 1 and rep.images_registered == rep.images_total
    if ok and rmse is not None and rmse <= 1.0:
        return []
    return [
        f"{pre}: {rep.images_registered} of {rep.images_total} in {rep.models} models, camera "
        f"RMSE {rmse if rmse is not None else math.nan:.1f} % of radius (floor: one, <= 1 %)"
    ]


def level_headings(run: Path, scene: Any) -> dict[int, tuple[float, float]]:
    """Per level of a run (``photo_check`` records' level): the heading error RMS (deg) of its
    photos against the summary's reference (the inward normal of the curve through the
    markers at the nearest point) and against the direction to the centre of the marker
    ring's fitted circle (what an upper level and the cap aim at)."""
    from orbitscan.core.frames import wrap_angles
    from orbitscan.core.mission.odometry_orbit import fit_circle
    from orbitscan.core.orbit_metrics import reference_curve

    markers = np.asarray(scene.markers_in_world(), float)[:, :2]
    curve = reference_curve(markers, np.asarray(scene.object_centre_in_world, float)[:2])
    ring = fit_circle(markers)
    assert ring is not None
    recs = _log(run)
    level = {r["t_s"]: r["level"] for r in recs if r["kind"] == "photo_check"}
    by_level: dict[int, list[tuple[float, float]]] = {}
    for r in recs:
        if r["kind"] != "photo" or r["t_s"] not in level:
            continue
        xy = np.asarray(r["position_in_world"][:2], float)
        _, k = curve.signed_distance(xy[None])
        inward = -curve.normals_out[k[0]]
        want = math.atan2(inward[1], inward[0])
        to_centre = math.atan2(ring[1] - xy[1], ring[0] - xy[0])
        err = wrap_angles(np.array([r["heading"] - want, r["heading"] - to_centre]))
        by_level.setdefault(level[r["t_s"]], []).append((float(err[0]), float(err[1])))
    rms = lambda e: math.degrees(float(np.sqrt(np.mean(np.square(e)))))  # noqa: E731
    return {
        lv: (rms([e[0] for e in errs]), rms([e[1] for e in errs]))
        for lv, errs in sorted(by_level.items())
    }


def _tower_run(
    root: Path, still: tuple[int, int], shots: int, guidance: str, rebuild: bool = False
) -> list[str]:
    name = f"tower-{guidance}"
    run = root / name
    s, wall = _fly(run, still, scene="tower", shots=shots, levels=3, seed=2,
                   mission={"top_cap": True, "upper_guidance": guidance})  # fmt: skip
    scene = load_scene("tower")
    cover_ev = [r for r in _log(run) if r.get("message") == "coverage"][-1]
    v, f = object_mesh_in_world(scene)
    k = find_camera(scene.config.camera).intrinsics.scaled(*still)
    poses = photo_poses_from_run(run)
    obj = scene.config.object
    # the planned GSD: the orbit's horizontal distance to the tower's face, at the photo's focal
    standoff = float(scene.config.start.orbit_radius_m) - 0.5 * float(obj.width_m)
    planned = standoff / k.fx
    cov = surface_coverage(v, f, [(t, k) for t in poses], planned_gsd_m=planned,
                           params=SurfaceCoverageParams())  # fmt: skip
    levels_flown = s["levels"]
    closed = s["rounds"] >= 4 and not cover_ev["missing"]
    pre = f"faults.{name}"
    print(f"{pre}.images: {s['images']} images")
    print(f"{pre}.levels: {levels_flown} levels")
    print(f"{pre}.rounds: {s['rounds']} rounds")
    print(f"{pre}.missing_sectors: {len(cover_ev['missing'])} sectors")
    print(f"{pre}.reshoots: {cover_ev['reshots']} photos")
    print(f"{pre}.surface_seen_3_sharp: {100 * cov.fraction:.1f} %")
    print(f"{pre}.surface_seen_any: {100 * cov.fraction_any:.1f} %")
    print(f"{pre}.top_third_seen_3_sharp: {100 * cov.fraction_above(2 * obj.height_m / 3):.1f} %")
    print(f"{pre}.roof_seen_3_sharp: {100 * cov.fraction_above(obj.height_m - 0.01):.1f} %")
    print(f"{pre}.planned_gsd: {1000 * planned:.1f} mm")
    print(f"{pre}.heading_error_rms_deg: {s['heading_error_rms_deg']:.2f} deg")
    for lv, (to_curve, to_centre) in level_headings(run, scene).items():
        print(f"{pre}.level_{lv}_heading_rms_deg: {to_curve:.2f} deg")
        print(f"{pre}.level_{lv}_heading_to_ring_centre_rms_deg: {to_centre:.2f} deg")
    print(f"{pre}.radial_error_rms_pct: {s['radial_error_rms_pct']:.2f} %")
    print(f"{pre}.capture_s: {s['capture_s']:.1f} s")
    print(f"{pre}.land_reason: {s['land_reason']!r} text")
    print(f"{pre}.wall_s: {wall:.1f} s")
    fails = []
    if rebuild:
        fails += report_tower_model(run, pre)
    if not closed:
        fails.append(f"{name}: levels not all closed ({s['rounds']} rounds, {s['land_reason']})")
    if not cov.fraction >= 0.95:
        fails.append(f"{name}: surface seen by >= 3 sharp photos {100 * cov.fraction:.1f} % < 95 %")
    if not s["heading_error_rms_deg"] <= 1.5:
        fails.append(f"{name}: heading RMS {s['heading_error_rms_deg']:.2f} deg > 1.5")
    return fails


def run_faults(
    keep: Path | None, still: tuple[int, int], rebuild: bool = True, tower_only: bool = False
) -> int:
    root = keep or Path(tempfile.mkdtemp(prefix="orbitscan-faults-"))
    fails = [] if tower_only else _default_runs(root, still)
    tower_fails = _tower_run(root, still, 24, "odometry", rebuild=rebuild)
    fails += tower_fails
    # the other way to hold an upper level, for the comparison (not a floor)
    _tower_run(root, still, 24, "markers")
    for f in fails:
        print(f"faults.floor_not_met: {f!r} text")
    print(f"faults.floors: {'met' if not fails else f'NOT met ({len(fails)})'} text")
    return 0

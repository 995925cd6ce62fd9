"""Pose benchmark: the seed's Table 2 attitude experiment (§6.2, attitudes 0-40 deg) in simulation.

- Absolute pose from points (OpenCV PnP in RANSAC + LM) and from lines (the seed's orthogonal
  iteration + LM) on the geometry of the shipped ``building`` scene: its box corners, the ball
  markers and points on the facades and ground (40 points), its edges, marker chords and facade
  lines (30 lines). Phantom 4 stills (4000 x 3000, fx 2340 px), 0.5 px Gaussian noise on every
  image point, 10 % outliers (uniform pixels). The camera orbits the building 25 m out; from a
  reference view (elevation 30 deg, level) it turns 0-40 deg in heading (orbiting), pitch
  (climbing the view sphere) or roll (gimbal roll), `--trials` draws per attitude and axis.
  The seed's own P4P (4 key points, no outliers) is measured the same way.
- Relative pose of rendered image pairs (MuJoCo, 1280 x 960, f = 749 px like the seed's f = 800):
  A views the building from elevation 15 deg; B is turned 0-40 deg in heading, pitch or roll
  (0: B is A moved 2 m right and 1 m up). The ground texture repeats every 24 m here, not the
  shipped 6 m: a tile repeated inside the view gives SIFT matches one tile over, consistent with
  a false translation (see the report).

Errors: rotation = angle of R_est^T R_true (deg); position = camera centre error in % of the
distance to the building. Prints ``name: value unit`` lines, then the Table 2 comparison.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/pose.py [--trials 20] [--size 1280x960]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.pose import (
    RelativePoseParams,
    camera_attitude_deg,
    estimate_pose_from_lines,
    estimate_pose_from_points,
    match_features,
    relative_attitude_deg,
    relative_pose_from_matches,
    rotation_angle_deg,
)
from orbitscan.io.cameras import find_camera
from orbitscan.sim.scene import Scene, load_scene

LEVELS_DEG = (0, 10, 20, 30, 40)
AXES = ("heading", "pitch", "roll")
# Seed 003 Table 2: measured value per actual attitude, yaw / pitch / roll.
SEED_TABLE2 = {
    0: (0.69, 1.47, 1.32),
    10: (11.44, 9.1, 9.13),
    20: (20.16, 19.6, 20.32),
    30: (30.57, 31.21, 30.39),
    40: (39.59, 39.06, 40.02),
}
CENTRE = np.array([0.0, 0.0, 3.0])  # the building's middle (10 x 8 x 6 m box)
NOISE_PX = 0.5
OUTLIER_FRAC = 0.1


def _pose(bearing_deg: float, elevation_deg: float, range_m: float, roll_deg: float = 0.0):
    """A camera ``range_m`` from the building's middle at a compass bearing (from the building)
    and elevation, looking at it, with a gimbal roll."""
    b, e = math.radians(bearing_deg), math.radians(elevation_deg)
    eye = CENTRE + range_m * np.array(
        [math.sin(b) * math.cos(e), math.cos(b) * math.cos(e), math.sin(e)]
    )
    d = CENTRE - eye
    yaw = math.atan2(d[1], d[0])
    return world_from_camera(eye, yaw, -e, gimbal_roll=math.radians(roll_deg))


def _turned(axis: str, level: float, bearing: float, elevation: float, range_m: float):
    """(reference pose, turned pose): heading by orbiting, pitch by climbing, roll by the gimbal."""
    ref = _pose(bearing, elevation, range_m)
    if axis == "heading":
        return ref, _pose(bearing + level, elevation, range_m)  # orbiting clockwise turns right
    if axis == "pitch":
        return ref, _pose(bearing, elevation + level, range_m)
    return ref, _pose(bearing, elevation, range_m, roll_deg=level)


def _scene_features(scene: Scene, rng: np.random.Generator):
    """World points (40, 3) and lines (30, 2, 3) of the building scene."""
    hx, hy, h = 5.0, 4.0, 6.0
    corners = np.array(
        [[sx * hx, sy * hy, z] for z in (0.0, h) for sx in (-1, 1) for sy in (-1, 1)]
    )
    markers = scene.markers_in_world()
    facade = []
    while len(facade) < 40 - len(corners) - len(markers):
        side = rng.integers(4)
        s, z = rng.uniform(-1, 1), rng.uniform(0.3, h - 0.3)
        facade.append([[s * hx, -hy, z], [s * hx, hy, z], [-hx, s * hy, z], [hx, s * hy, z]][side])
    points = np.vstack([corners, markers, np.array(facade)])[:40]
    edges = [
        (i, j)
        for i in range(8)
        for j in range(i + 1, 8)
        if np.count_nonzero(corners[i] != corners[j]) == 1
    ]
    lines = [corners[[i, j]] for i, j in edges]
    lines += [markers[[i, (i + 1) % len(markers)]] for i in range(len(markers))]
    while len(lines) < 30:  # window rows and jambs on the facades
        side = rng.integers(4)
        z = rng.uniform(0.5, h - 0.5)
        a, b = (-hx, -hy), (hx, -hy)
        if side == 1:
            a, b = (-hx, hy), (hx, hy)
        elif side == 2:
            a, b = (-hx, -hy), (-hx, hy)
        elif side == 3:
            a, b = (hx, -hy), (hx, hy)
        lines.append(np.array([[*a, z], [*b, z]]))
    return points, np.array(lines[:30])


def _visible(k, cam_from_world, pts):
    pc = transform_points(cam_from_world, pts)
    uv = k.project(pc)
    return (pc[:, 2] > 0) & k.in_image(uv), uv


def _observe_points(k, pose, pts, rng, n_out):
    ok, uv = _visible(k, np.linalg.inv(pose), pts)
    pts, uv = pts[ok], uv[ok] + rng.normal(0, NOISE_PX, (ok.sum(), 2))
    n_out = round(OUTLIER_FRAC * len(pts)) if n_out is None else n_out
    uv[:n_out] = rng.uniform([0, 0], [k.width_px, k.height_px], (n_out, 2))
    return pts, uv


def _observe_lines(k, pose, lines, rng):
    """Two image points on each visible line's image, anywhere along its visible part."""
    cam = np.linalg.inv(pose)
    keep, uvs = [], []
    for ln in lines:
        s = np.linspace(0, 1, 41)
        along = ln[0] + s[:, None] * (ln[1] - ln[0])
        ok, uv = _visible(k, cam, along)
        if ok.sum() < 8:
            continue
        idx = np.flatnonzero(ok)
        i, j = sorted(rng.choice(idx, 2, replace=False))
        if s[j] - s[i] < 0.2:
            i, j = idx[0], idx[-1]
        keep.append(ln)
        uvs.append(uv[[i, j]])
    lines, uv = np.array(keep), np.array(uvs) + rng.normal(0, NOISE_PX, (len(keep), 2, 2))
    n_out = round(OUTLIER_FRAC * len(lines))
    uv[:n_out] = rng.uniform([0, 0], [k.width_px, k.height_px], (n_out, 2, 2))
    return lines, uv


def _errors(est, pose) -> tuple[float, float]:
    rot = rotation_angle_deg(est.world_from_camera[:3, :3].T @ pose[:3, :3])
    dist = np.linalg.norm(pose[:3, 3] - CENTRE)
    return rot, 100.0 * np.linalg.norm(est.world_from_camera[:3, 3] - pose[:3, 3]) / dist


def _attitude_change(axis: str, ref, est_pose) -> float:
    """The turn along ``axis`` (deg, positive as the table counts it) from the reference."""
    h0, p0, r0 = camera_attitude_deg(ref)
    h, p, r = camera_attitude_deg(est_pose)
    if axis == "heading":
        return (h - h0 + 180.0) % 360.0 - 180.0
    if axis == "pitch":
        return -(p - p0)  # the view climbs, so the camera pitches down
    return r - r0


def _summary(name: str, values: list[float], unit: str) -> tuple[float, float]:
    med = statistics.median(values) if values else math.nan
    p95 = float(np.percentile(values, 95)) if values else math.nan
    print(f"pose.{name}_median: {med:.4f} {unit}")
    print(f"pose.{name}_p95: {p95:.4f} {unit}")
    return med, p95


def bench_absolute(trials: int, seed: int) -> dict[str, dict]:
    scene = load_scene("building")
    k = find_camera("phantom4").intrinsics
    rng = np.random.default_rng(seed)
    out: dict[str, dict] = {
        m: {"rot": [], "pos": [], "fail": 0, "table": {}} for m in ("points", "lines", "p4p")
    }
    t0 = time.perf_counter()
    for level in LEVELS_DEG:
        for axis in AXES:
            for _ in range(trials):
                ref, pose = _turned(axis, level, rng.uniform(0, 360), 30.0, 25.0)
                pts, lines = _scene_features(scene, rng)
                runs = {
                    "points": (estimate_pose_from_points, _observe_points(k, pose, pts, rng, None)),
                    "lines": (estimate_pose_from_lines, _observe_lines(k, pose, lines, rng)),
                    # the seed's P4P: the four roof corners, no outliers
                    "p4p": (estimate_pose_from_points, _observe_points(k, pose, pts[4:8], rng, 0)),
                }
                for method, (estimate, observed) in runs.items():
                    est = estimate(*observed, k)
                    o = out[method]
                    if not est:
                        o["fail"] += 1
                        continue
                    rot, pos = _errors(est, pose)
                    o["rot"].append(rot)
                    o["pos"].append(pos)
                    o["table"].setdefault((level, axis), []).append(
                        _attitude_change(axis, ref, est.world_from_camera)
                    )
    print(f"pose.absolute_time: {time.perf_counter() - t0:.1f} s")
    for method in ("points", "lines", "p4p"):
        o = out[method]
        n = len(LEVELS_DEG) * len(AXES) * trials
        print(f"pose.{method}_trials: {n}")
        print(f"pose.{method}_failures: {o['fail']}")
        o["rot_med"], _ = _summary(f"{method}_rotation_err", o["rot"], "deg")
        o["pos_med"], _ = _summary(f"{method}_position_err", o["pos"], "%")
    return out


def _pair_poses(axis: str, level: float, bearing: float):
    """Two views of the building for a turn of ``level`` deg about ``axis``, as a drone takes
    them: B is A moved 3 m right and 1 m up, and the turn is split between the two (A turned
    by -level/2 off the building, B by +level/2), so the building stays in both views."""
    a0 = _pose(bearing, 20.0, 22.0)
    eye_b = a0[:3, 3] + a0[:3, :3] @ np.array([3.0, -1.0, 0.0])  # optical x right, y down

    d = CENTRE - a0[:3, 3]
    yaw = math.atan2(d[1], d[0])
    pitch = math.atan2(d[2], math.hypot(d[0], d[1]))

    def view(eye, turn: float):
        t = math.radians(turn)
        if axis == "heading":
            return world_from_camera(eye, yaw - t, pitch)
        if axis == "pitch":
            return world_from_camera(eye, yaw, pitch - t)  # B looks further down
        return world_from_camera(eye, yaw, pitch, gimbal_roll=t)

    return view(a0[:3, 3], -level / 2.0), view(eye_b, level / 2.0)


def _render_pairs(size: tuple[int, int]):
    from orbitscan.sim.world import SimWorld

    base = load_scene("building")
    ground = base.config.ground.model_copy(update={"tile_m": 24.0, "texture_px": 8192})
    scene = Scene(config=base.config.model_copy(update={"ground": ground}), source=base.source)
    k = find_camera("phantom4").intrinsics.scaled(*size)
    pairs = []
    with SimWorld(scene, offscreen_size=size) as world:
        for i, level in enumerate(LEVELS_DEG):
            for j, axis in enumerate(AXES):
                bearing = 180.0 + 25.0 * (3 * i + j)
                a, b = _pair_poses(axis, level, bearing)
                images = [world.render(t, k, truth=False).image for t in (a, b)]
                pairs.append((level, axis, images, np.linalg.inv(a) @ b))
                print(f"rendered pair {len(pairs)}/15", file=sys.stderr, flush=True)
    return k, pairs


def bench_relative(size: tuple[int, int]) -> dict[str, dict]:
    t0 = time.perf_counter()
    k, pairs = _render_pairs(size)
    print(f"pose.relative_render_time: {time.perf_counter() - t0:.1f} s")
    methods = {"relative": "sampson", "relative_seed": "seed", "relative_opencv": "none"}
    out: dict[str, dict] = {
        m: {"rot": [], "dir": [], "fail": 0, "table": {}, "truth": {}} for m in methods
    }
    t_match = []
    for level, axis, (img_a, img_b), a_from_b in pairs:
        t1 = time.perf_counter()
        ua, ub = match_features(img_a, img_b)
        t_match.append(time.perf_counter() - t1)
        truth_dir = a_from_b[:3, 3] / np.linalg.norm(a_from_b[:3, 3])
        for name, refine in methods.items():
            est = relative_pose_from_matches(ua, ub, k, RelativePoseParams(refine=refine))
            o = out[name]
            if not est:
                o["fail"] += 1
                print(f"  {name} {axis} {level}: {est.reason}", file=sys.stderr)
                continue
            o["rot"].append(rotation_angle_deg(est.a_from_b[:3, :3].T @ a_from_b[:3, :3]))
            o["dir"].append(
                math.degrees(math.acos(min(1.0, float(truth_dir @ est.translation_dir))))
            )
            got = {"heading": est.heading_deg, "pitch": -est.pitch_deg, "roll": est.roll_deg}
            h, p, r = relative_attitude_deg(a_from_b)
            true = {"heading": h, "pitch": -p, "roll": r}
            o["table"][(level, axis)] = [got[axis]]
            o["truth"][(level, axis)] = true[axis]
    print(f"pose.relative_match_time: {statistics.median(t_match):.2f} s")
    for name in methods:
        o = out[name]
        print(f"pose.{name}_pairs: {len(pairs)}")
        print(f"pose.{name}_failures: {o['fail']}")
        o["rot_med"], _ = _summary(f"{name}_rotation_err", o["rot"], "deg")
        _summary(f"{name}_translation_dir_err", o["dir"], "deg")
    return out


def _print_table2(results: dict[str, dict]) -> None:
    """The seed's Table 2 beside ours: the measured turn per actual attitude and axis (mean)."""
    seed_errors = [abs(v[i] - lv) for lv, v in SEED_TABLE2.items() for i in range(3)]
    print(f"pose.seed_table2_err_median: {statistics.median(seed_errors):.2f} deg")
    print(f"pose.seed_table2_err_max: {max(seed_errors):.2f} deg")
    methods = [m for m in ("points", "lines", "p4p", "relative") if m in results]
    print(
        "table 2 (measured turn, deg; absolute: mean of the draws; relative: estimate/truth of "
        "the pair, whose baseline adds to the turn): actual axis | seed | " + " | ".join(methods)
    )
    for level in LEVELS_DEG:
        for i, axis in enumerate(AXES):
            cells = []
            for m in methods:
                vals = results[m]["table"].get((level, axis), [])
                cell = f"{statistics.mean(vals):7.3f}" if vals else "   fail"
                if m == "relative" and (level, axis) in results[m]["truth"]:
                    cell += f"/{results[m]['truth'][(level, axis)]:.3f}"
                cells.append(cell)
            print(f"  {level:2d} {axis:7s} | {SEED_TABLE2[level][i]:6.2f} | " + " | ".join(cells))


def _floors(results: dict[str, dict]) -> None:
    checks = [
        ("points_rotation", results.get("points", {}).get("rot_med"), 0.05, "deg"),
        ("points_position", results.get("points", {}).get("pos_med"), 0.2, "%"),
        ("lines_rotation", results.get("lines", {}).get("rot_med"), 0.1, "deg"),
        ("lines_position", results.get("lines", {}).get("pos_med"), 0.5, "%"),
        ("relative_rotation", results.get("relative", {}).get("rot_med"), 0.1, "deg"),
    ]
    for name, value, floor, unit in checks:
        if value is None:
            continue
        verdict = "met" if value <= floor else "NOT met"
        print(f"pose.floor_{name}: {verdict} ({value:.4f} {unit} <= {floor} {unit})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="draws per attitude and axis")
    ap.add_argument("--size", default="1280x960", help="rendered pair size WxH")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-relative", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    results = bench_absolute(args.trials, args.seed)
    if not args.skip_relative:
        results.update(bench_relative((w, h)))
    _print_table2(results)
    _floors(results)


if __name__ == "__main__":
    main()

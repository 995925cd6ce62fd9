"""Benchmark: COLMAP reconstruction of an orbit run, against the simulator's ground truth.

Usage::

    python benchmarks/reconstruct.py [RUN_DIR ...] [--fly default] [--fly hard] [--fly-to DIR]
        [--render-to DIR] [--images 48] [--size 1600x1200]
        [--matcher sequential|exhaustive] [--max-features N]

Issue 6 figures: ``--fly default --fly hard`` flies the marker-guided mission (the real
``orbitscan.app.fly.run_flight`` on the simulator, 48 shots of 1600x1200, seed 0) on the shipped
default scene and on ``benchmarks/scenes/hard.toml`` (5 m/s gusty wind, low sun) into
``--fly-to`` (a temporary folder by default), then reconstructs each run. ``--fly`` also takes a
scene TOML path. RUN_DIRs (e.g. written by ``orbitscan fly``) are reconstructed as they are.
With neither, an orbit of the default scene is rendered through ``SimWorld`` at exact poses (no
flight) into ``--render-to`` and reconstructed. Prints ``name: value unit`` lines and the floors
of issue 6 as PASS/FAIL. Points: every figure counts the points of the final model, i.e. those
seen in >= ``min_track_length`` images with a mean reprojection error <= ``max_point_error_px``
(``reconstruct.<run>.points_mapped`` is what the mapper made before that filter).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def render_orbit_run(
    run_dir: Path,
    *,
    n_images: int = 48,
    size: tuple[int, int] = (1600, 1200),
    scene_path: str | None = None,
) -> Path:
    """Render ``n_images`` on the default scene's orbit into a dataset with ground truth."""
    import trimesh

    from orbitscan.core.frames import world_from_camera
    from orbitscan.core.planning.route import GeodeticOrigin
    from orbitscan.core.telemetry import Photo, Telemetry
    from orbitscan.io.cameras import find_camera
    from orbitscan.io.dataset import DatasetWriter
    from orbitscan.sim.object_mesh import object_mesh_in_world
    from orbitscan.sim.scene import load_scene
    from orbitscan.sim.world import SimWorld

    scene = load_scene(scene_path)
    spec = find_camera(scene.camera)
    w, h = size
    k = spec.intrinsics.scaled(w, h)
    go = scene.geodetic_origin
    origin = GeodeticOrigin(lat_deg=go.lat_deg, lon_deg=go.lon_deg, alt_m=go.alt_m)
    centre = np.asarray(scene.object_centre_in_world, float)
    start = scene.start
    radius = scene.orbit_radius_m
    bearing0 = math.atan2(
        start.position_in_world[1] - centre[1], start.position_in_world[0] - centre[0]
    )
    height = float(start.position_in_world[2])
    writer = DatasetWriter(
        run_dir, camera=spec, origin=origin, start_utc=datetime(2026, 6, 1, 9, 0, tzinfo=UTC)
    )
    with SimWorld(scene, offscreen_size=(w, h)) as world:
        for i in range(n_images):
            a = bearing0 + 2 * math.pi * i / n_images
            p = np.array(
                [centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), height]
            )
            yaw = a + math.pi
            t = world_from_camera(p, yaw, start.gimbal_pitch)
            res = world.render(t, k)
            tel = Telemetry(
                t_s=3.0 * i,
                position_in_world=p,
                velocity_in_world=np.zeros(3),
                yaw=yaw,
                gimbal_pitch=start.gimbal_pitch,
            )
            writer.add(
                Photo(
                    image=res.image,
                    t_s=tel.t_s,
                    intrinsics=k,
                    telemetry=tel,
                    exposure_s=spec.shutter_s,
                    truth=res.truth,
                )
            )
    writer.close()
    verts, faces = object_mesh_in_world(scene)
    (run_dir / "truth").mkdir(exist_ok=True)
    trimesh.Trimesh(verts, faces, process=False).export(run_dir / "truth" / "object.ply")
    return run_dir


SCENES = Path(__file__).resolve().parent / "scenes"


def scene_for(name: str) -> str | None:
    """``default`` -> None (the shipped default scene), a name of ``benchmarks/scenes/*.toml``
    -> that file, else the argument as a scene path."""
    if name == "default":
        return None
    shipped = SCENES / f"{name}.toml"
    return str(shipped) if shipped.is_file() else name


def fly_run(
    name: str, out: Path, *, shots: int = 48, still: tuple[int, int] = (1600, 1200)
) -> Path:
    """Fly the mission on scene ``name`` (see :func:`scene_for`) into ``out``; prints the flight's
    own figures."""
    from orbitscan.app.config import load_fly_config
    from orbitscan.app.fly import run_flight

    cfg = load_fly_config(
        scene=scene_for(name), out=str(out), shots=shots, still_size=still, seed=0
    )
    t0 = time.perf_counter()
    result = asyncio.run(run_flight(cfg))
    s = result.summary
    p = f"reconstruct.{Path(name).stem}.fly"
    _line(f"{p}.wall", time.perf_counter() - t0, "s")
    _line(f"{p}.images", int(s["images"]))
    _line(f"{p}.landed", int(bool(s["landed"])))
    _line(f"{p}.radial_error_rms_pct", s.get("radial_error_rms_pct"), "%")
    _line(f"{p}.heading_error_rms_deg", s.get("heading_error_rms_deg"), "deg")
    return result.run_dir


def _line(name: str, value: float | int | None, unit: str = "") -> None:
    if value is None:
        print(f"{name}: n/a")
    elif isinstance(value, int):
        print(f"{name}: {value} {unit}".rstrip())
    else:
        print(f"{name}: {value:.4g} {unit}".rstrip())


def _overrides(items: list[str]) -> dict[str, Any]:
    """``--set FIELD=VALUE`` pairs as ReconstructParams keywords, typed like the defaults."""
    from dataclasses import fields

    from orbitscan.io.reconstruct import ReconstructParams

    known = {f.name: f for f in fields(ReconstructParams)}
    defaults = ReconstructParams()
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or key not in known:
            raise SystemExit(f"--set wants FIELD=VALUE with FIELD one of {', '.join(known)}")
        old = getattr(defaults, key)
        if isinstance(old, bool):
            out[key] = raw.lower() in ("1", "true", "yes", "on")
        elif isinstance(old, (int, float)):
            out[key] = type(old)(raw)
        else:
            out[key] = None if raw == "none" else raw
    return out


def bench_run(
    run: Path,
    label: str,
    matcher: str,
    max_features: int,
    extra: dict[str, Any] | None = None,
    quality: str | None = "normal",
    floors: bool = True,
) -> bool:
    from orbitscan.io.reconstruct import ReconstructParams, reconstruct_run
    from orbitscan.io.reconstruct.dense import dense_params_for

    params = ReconstructParams(matcher=matcher, max_num_features=max_features, **(extra or {}))
    for key, value in (extra or {}).items():
        print(f"reconstruct.{label}.set.{key}: {value}")
    t0 = time.perf_counter()
    c0 = time.process_time()
    r = reconstruct_run(run, params, dense=dense_params_for(quality) if quality else None)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    p = f"reconstruct.{label}"
    _line(f"{p}.images_total", r.images_total)
    _line(f"{p}.images_registered", r.images_registered)
    _line(f"{p}.registered_frac", r.images_registered / max(1, r.images_total))
    _line(f"{p}.models", r.models)
    _line(f"{p}.reprojection_error", r.reprojection_error_px, "px")
    _line(f"{p}.points_mapped", r.points_mapped)
    _line(f"{p}.points", r.points)
    _line(f"{p}.points_rule_min_track_length", r.min_track_length, "images")
    _line(f"{p}.points_rule_max_error", r.max_point_error_px, "px")
    _line(f"{p}.points_rule_min_tri_angle", r.min_tri_angle_deg, "deg")
    _line(f"{p}.sift_upright", int(r.sift_upright))
    _line(f"{p}.mean_track_length", r.mean_track_length)
    for stage, s in r.stage_wall_s.items():
        _line(f"{p}.wall.{stage}", s, "s")
    _line(f"{p}.wall.total", wall, "s")
    for stage, s in r.stage_cpu_s.items():
        _line(f"{p}.cpu.{stage}", s, "s")
    _line(f"{p}.cpu.total", r.cpu_s, "s")
    for stage, mb in r.stage_peak_rss_mb.items():
        _line(f"{p}.peak_rss.{stage}", mb, "MB")
    _line(f"{p}.camera_rmse", r.camera_rmse_m, "m")
    _line(f"{p}.camera_rmse_pct_radius", r.camera_rmse_pct_radius, "%")
    _line(f"{p}.object_points", r.object_points)
    _line(f"{p}.accuracy_frac_within_1cm", r.accuracy_frac_within_1cm)
    _line(f"{p}.object_points_mapped", r.object_points_mapped)
    _line(f"{p}.accuracy_frac_within_1cm_mapped", r.accuracy_frac_within_1cm_mapped)
    _line(f"{p}.completeness_frac", r.completeness_frac)
    _line(f"{p}.median_point_error", r.median_point_error_m, "m")
    floors_list = [
        ("one model, all registered", r.sparse_complete),
        ("reprojection <= 0.8 px", r.reprojection_error_px <= 0.8),
        (
            "camera RMSE <= 0.5 % radius",
            r.camera_rmse_pct_radius is not None and r.camera_rmse_pct_radius <= 0.5,
        ),
        (
            ">= 90 % object points within 1 cm",
            r.accuracy_frac_within_1cm is not None and r.accuracy_frac_within_1cm >= 0.9,
        ),
        ("whole reconstruction <= 300 s", wall <= 300.0),
    ]
    checks = floors_list
    if r.dense is not None:
        checks = [(w, ok) for w, ok in floors_list if "300 s" not in w]
        checks += _dense_lines(p, r.dense, wall, cpu)
    ok_all = True
    for what, ok in checks:
        if floors:
            print(f"{p}.floor: {'PASS' if ok else 'FAIL'} {what}")
        ok_all &= ok
    for problem in r.problems:
        print(f"{p}.problem: {problem}")
    return ok_all or not floors


def _dense_lines(p: str, d: dict[str, Any], wall: float, cpu: float) -> list[tuple[str, bool]]:
    """The dense model's figures (issue 19) and its floors."""
    _line(f"{p}.dense.made", int(d.get("failed_stage") is None and d.get("faces", 0) > 0))
    _line(f"{p}.dense.quality", 0 if d["quality"] == "normal" else 1, d["quality"])
    for key in (
        "views",
        "pairs",
        "depth_pixels",
        "confirmed_pixels",
        "points",
        "faces",
        "vertices",
        "faces_cut_ground_or_outside",
        "faces_cut_floating",
        "uncoloured_vertices",
        "glb_bytes",
    ):
        _line(f"{p}.dense.{key}", int(d.get(key) or 0))
    _line(f"{p}.dense.scale_residual_rmse", d.get("scale_residual_rmse_m"), "m")
    _line(f"{p}.dense.scale_std", d.get("scale_std_pct"), "%")
    _line(f"{p}.dense.scale_error", d.get("scale_error_pct"), "%")
    for stage, s in d.get("stage_wall_s", {}).items():
        _line(f"{p}.dense.wall.{stage}", s, "s")
    for stage, s in d.get("stage_cpu_s", {}).items():
        _line(f"{p}.dense.cpu.{stage}", s, "s")
    for stage, s in d.get("stage_peak_rss_mb", {}).items():
        _line(f"{p}.dense.peak_rss.{stage}", s, "MB")
    t = d.get("truth") or {}
    for key in (
        "accuracy_1cm",
        "accuracy_2cm",
        "completeness_1cm",
        "completeness_2cm",
        "fscore_1cm",
        "fscore_2cm",
        "visible_truth_frac",
    ):
        _line(f"{p}.dense.{key}", t.get(key))
    _line(f"{p}.dense.median_error", t.get("median_error_m"), "m")
    # the whole reconstruction without the truth comparison (not part of a user's run)
    eval_wall = d.get("stage_wall_s", {}).get("evaluation", 0.0)
    eval_cpu = d.get("stage_cpu_s", {}).get("evaluation", 0.0)
    _line(f"{p}.whole.wall", wall - eval_wall, "s")
    _line(f"{p}.whole.cpu", cpu - eval_cpu, "s")
    return [
        ("dense accuracy >= 90 % within 1 cm", (t.get("accuracy_1cm") or 0) >= 0.9),
        ("dense completeness >= 80 % within 1 cm", (t.get("completeness_1cm") or 0) >= 0.8),
        (
            "sparse + dense + mesh + colour <= 600 s wall (shared machine: see cpu)",
            wall - eval_wall <= 600,
        ),
    ]


def main(argv: list[str] | None = None) -> int:
    from orbitscan.io.reconstruct import ReconstructParams

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path)
    ap.add_argument(
        "--fly",
        action="append",
        default=[],
        metavar="SCENE",
        help="fly the mission on this scene first: default, hard, or a scene TOML (repeatable)",
    )
    ap.add_argument("--fly-to", type=Path, default=None, help="folder for the flown runs")
    ap.add_argument("--render-to", type=Path, default=None)
    ap.add_argument("--images", type=int, default=48)
    ap.add_argument("--size", default="1600x1200")
    ap.add_argument("--matcher", default="sequential")
    ap.add_argument("--quality", default="normal", help="dense quality, or 'none' (sparse only)")
    ap.add_argument("--report-only", action="store_true", help="print no floors (harder runs)")
    ap.add_argument("--max-features", type=int, default=ReconstructParams().max_num_features)
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a ReconstructParams field (repeatable), e.g. --set overlap=2",
    )
    args = ap.parse_args(argv)
    extra = _overrides(args.set)
    quality = None if args.quality == "none" else args.quality
    w, h = (int(v) for v in args.size.lower().split("x"))
    ok = True
    if args.runs or args.fly:
        with tempfile.TemporaryDirectory() as tmp:
            root = args.fly_to or Path(tmp)
            for name in args.fly:
                run = fly_run(name, root / Path(name).stem, shots=args.images, still=(w, h))
                ok &= bench_run(
                    run,
                    Path(name).stem,
                    args.matcher,
                    args.max_features,
                    extra,
                    quality,
                    not args.report_only,
                )
            for run in args.runs:
                ok &= bench_run(
                    run,
                    run.name,
                    args.matcher,
                    args.max_features,
                    extra,
                    quality,
                    not args.report_only,
                )
        return 0 if ok else 1
    with tempfile.TemporaryDirectory() as tmp:
        run = args.render_to or Path(tmp) / "rendered"
        t0 = time.perf_counter()
        render_orbit_run(run, n_images=args.images, size=(w, h))
        _line("reconstruct.rendered.render_wall", time.perf_counter() - t0, "s")
        ok = bench_run(
            run, "rendered", args.matcher, args.max_features, extra, quality, not args.report_only
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

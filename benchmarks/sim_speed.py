"""Simulation speed in campaign mode: where a mission's CPU time goes, and its real-time factor.

Flies one mission exactly as ``orbitscan fly`` does (``app.fly.fly`` on the simulator) with one
thread per library (OpenCV, OpenMP, BLAS, numba, Mesa's llvmpipe) and charges every process-CPU
second (``time.process_time``: all threads, so the load of the machine matters little) to the stage
running then, innermost first: physics (the quadrotor's steps), render (MuJoCo: update, draw,
read back), truth (ray casts of the balls' visibility), camera (motion blur, exposure, noise,
JPEG), detection (the marker detector), mission (guidance and the mission step), photo_checks,
writing (JPEGs and side files, mission.json, put-aside photos), logging (flight.jsonl), report
(truth mesh and report.html), world_build (the MuJoCo model and scene), other (the rest:
telemetry, the runner, asyncio). ``--missions N`` flies the same mission N times in one process
(a Ray worker flies many): the second one shows what a warm process costs. The start-up of a
fresh process (interpreter, imports, model, EGL context and first frame) is measured in a child.

Prints ``sim_speed.<name>: value unit`` lines:
``sim_speed.<stage>.cpu_s`` (first mission), ``sim_speed.realtime_factor_cpu`` (sim s / CPU s
of the mission), ``sim_speed.realtime_factor_wall`` (sim s / wall s; only a quiet machine makes
it mean anything), ``sim_speed.second_mission.*`` and ``sim_speed.startup.*``.

Run (the issue's floor, 48 shots, default scene, seed 0, 640x480 analysis, no photos kept;
then the same with fast frames and the detector compared on them; then today's full stills)::

    MUJOCO_GL=egl .venv/bin/python benchmarks/sim_speed.py --shots 48 --images none --missions 2
    MUJOCO_GL=egl .venv/bin/python benchmarks/sim_speed.py --shots 48 --images none \
        --frames fast --missions 2 --agreement 6 --no-startup
    MUJOCO_GL=egl .venv/bin/python benchmarks/sim_speed.py --shots 48 --images full \
        --missions 1 --no-startup

``--campaign FILE`` flies the campaign's missions (the first, second, ...) as its Ray tasks fly
them (``app/campaign/tasks.py::run_mission``: no per-mission report unless the file asks, the
world kept between missions, no fsync), in this process; the campaign-mode breakdown of
docs/campaigns.md::

    MUJOCO_GL=egl .venv/bin/python benchmarks/sim_speed.py \
        --campaign benchmarks/campaigns/throughput.toml --missions 3 --no-startup

``--rows FILE`` appends each campaign mission's row (levels, ok, land reason, radial and heading
RMS, CPU s) as JSON Lines: the fast frames' accuracy check of docs/campaigns.md flies
benchmarks/campaigns/fast_frames_check.toml so at two commits and compares the rows.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

for _key in (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "LP_NUM_THREADS",  # Mesa's llvmpipe, as in a campaign task (app/campaign/tasks.py)
):
    os.environ.setdefault(_key, "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402

cv2.setNumThreads(1)

STAGES = (
    "physics",
    "render",
    "render_still",
    "truth",
    "camera",
    "detection",
    "mission",
    "photo_checks",
    "writing",
    "logging",
    "report",
    "world_build",
    "other",
)


class StageClock:
    """Process CPU seconds charged to the innermost stage running (a stack of stages)."""

    def __init__(self) -> None:
        self.cpu_s = dict.fromkeys(STAGES, 0.0)
        self.calls = dict.fromkeys(STAGES, 0)
        self._stack = ["other"]
        self._last = time.process_time()
        self.in_still = 0  # inside a photo's capture: its render is a still's

    def _charge(self) -> None:
        now = time.process_time()
        self.cpu_s[self._stack[-1]] += now - self._last
        self._last = now

    def reset(self) -> None:
        self.cpu_s = dict.fromkeys(STAGES, 0.0)
        self.calls = dict.fromkeys(STAGES, 0)
        self._last = time.process_time()

    def wrap(self, owner: Any, name: str, stage: str | Callable[[], str]) -> None:
        """Replace ``owner.name`` (a function or method) by one that charges ``stage`` (or the
        stage ``stage()`` names at the call)."""
        inner: Callable[..., Any] = getattr(owner, name)

        def timed(*args: Any, **kwargs: Any) -> Any:
            self._charge()
            now = stage if isinstance(stage, str) else stage()
            self._stack.append(now)
            self.calls[now] += 1
            try:
                return inner(*args, **kwargs)
            finally:
                self._charge()
                self._stack.pop()

        setattr(owner, name, timed)

    def mark_still(self, owner: Any, name: str) -> None:
        """While ``owner.name`` (an async method) runs, renders count as a still's."""
        inner: Callable[..., Any] = getattr(owner, name)

        async def marked(*args: Any, **kwargs: Any) -> Any:
            self.in_still += 1
            try:
                return await inner(*args, **kwargs)
            finally:
                self.in_still -= 1

        setattr(owner, name, marked)


def instrument(clock: StageClock) -> None:
    """Wrap the functions of each stage where the flight looks them up."""
    import orbitscan.app.loop as loop
    import orbitscan.app.record as record
    import orbitscan.app.shoot as shoot
    import orbitscan.app.summary as summary
    import orbitscan.core.markers as markers
    import orbitscan.io.dataset as dataset
    import orbitscan.io.flightlog as flightlog
    import orbitscan.sim.world as world
    import orbitscan.vehicles.sim as sim
    from orbitscan.sim.drone.quadrotor import Quadrotor

    clock.wrap(Quadrotor, "step", "physics")
    clock.wrap(world.SimWorld, "render", lambda: "render_still" if clock.in_still else "render")
    clock.mark_still(sim.SimVehicle, "capture_photo")
    clock.mark_still(sim.SimVehicle, "reference_photo")
    clock.wrap(world.SimWorld, "ground_truth", "truth")
    clock.wrap(world.SimWorld, "__init__", "world_build")
    clock.wrap(sim, "apply_photometrics", "camera")
    clock.wrap(sim, "motion_blur", "camera")
    clock.wrap(markers, "detect_markers", "detection")  # app/detector.py imports it there
    clock.wrap(loop, "step", "mission")
    clock.wrap(shoot.PhotoShooter, "_judge", "photo_checks")
    clock.wrap(dataset.DatasetWriter, "add", "writing")
    clock.wrap(shoot, "put_aside", "writing")
    clock.wrap(record, "write_mission_state", "writing")
    clock.wrap(flightlog.FlightLog, "write", "logging")
    clock.wrap(summary, "finish_outputs", "report")


def fly_campaign_mission(
    args: argparse.Namespace, out: Path, index: int
) -> tuple[dict[str, Any], float, float]:
    """Mission ``index`` of ``--campaign`` flown as a campaign task flies it
    (``tasks.run_mission``: its report, setup and writes as in a Ray worker, in this process);
    its summary figures, process CPU seconds and wall seconds."""
    from orbitscan.app.campaign import load_campaign
    from orbitscan.app.campaign.tasks import MissionJob, kept_worlds_for, run_mission, world_group

    campaign = load_campaign(args.campaign)
    m = campaign.missions[index % len(campaign.missions)]
    kept = kept_worlds_for(len({world_group(x.fly, x.scene) for x in campaign.missions}))
    job = MissionJob(
        mission_id=m.mission_id, campaign=campaign.name, index=m.index, levels=m.levels,
        seed=m.seed, fly_toml=m.fly_toml, scene_toml=m.scene_toml, faults=m.faults,
        out_dir=str(out), mission_report=campaign.mission_report, kept_worlds=kept,
    )  # fmt: skip
    c0, w0 = time.process_time(), time.perf_counter()
    row = run_mission(job)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if args.rows is not None:  # the mission's row, for the accuracy tables of docs/campaigns.md
        with args.rows.open("a", encoding="utf-8") as f:
            f.write(json.dumps({**{k: v for k, v in row.items() if not k.startswith("metric.")},
                                **{k: row.get(f"metric.{k}") for k in ROW_METRICS}}) + "\n")  # fmt: skip
    if row["error"]:
        if args.rows is not None:  # a row like any other: the table counts it as a failure
            raise MissionError(f"sim_speed: mission {m.index} failed: {row['error']}")
        raise SystemExit(f"sim_speed: mission {index} failed: {row['error']}")
    summary = {k.removeprefix("metric."): v for k, v in row.items() if k.startswith("metric.")}
    summary["land_reason"] = row["land_reason"]
    summary["ok"] = row["ok"]
    return summary, cpu, wall


class MissionError(Exception):
    """A campaign mission whose task reported an error (with --rows: its row is kept)."""


# the figures of a mission's row that --rows keeps
ROW_METRICS = ("radial_error_rms_pct", "heading_error_rms_deg", "images", "duration_s",
               "seconds_per_image")  # fmt: skip


def fly_once(args: argparse.Namespace, out: Path) -> tuple[dict[str, Any], float, float]:
    """One mission; its summary, process CPU seconds and wall seconds."""
    from orbitscan.app.config import FlyConfig, load_fly_config
    from orbitscan.app.fly import fly

    flags: dict[str, Any] = {
        "shots": args.shots,
        "seed": args.seed,
        "controller": args.controller,
        "scene": args.scene,
        "out": str(out),
    }
    if "images" in {f.name for f in fields(FlyConfig)}:
        flags["images"] = args.images
    elif args.images != "full":
        print(f"sim_speed.note: this code has no images key; flying images=full, not {args.images}")
    cfg = replace(load_fly_config(**flags), run_folder="replace")
    c0, w0 = time.process_time(), time.perf_counter()
    if args.frames == "full":
        result = fly(cfg)
    else:  # the simulator the runner would open, with its video frames drawn fast
        from orbitscan.sim.scene import load_scene
        from orbitscan.vehicles.sim import SimVehicle

        scene = load_scene(cfg.scene)
        images = getattr(cfg, "images", "full")
        vehicle = SimVehicle(
            scene,
            seed=cfg.seed,
            video_size=cfg.video_size,
            still_size=cfg.video_size if images == "low" else cfg.still_size,
            render_stills=images != "none",
            fast_frames=True,
        )
        try:
            result = fly(cfg, vehicle=vehicle, scene=scene)
        finally:
            asyncio.run(vehicle.close())
    return result.summary, time.process_time() - c0, time.perf_counter() - w0


_STARTUP = """
import os, time, resource
t_import = time.perf_counter()
import cv2; cv2.setNumThreads(1)
from orbitscan.app.config import load_fly_config
from orbitscan.app.fly import fly
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.sim import SimVehicle
c_import = time.process_time()
scene = load_scene()
veh = SimVehicle(scene, video_size=(640, 480), still_size=(1600, 1200))
c_world = time.process_time()
import asyncio
asyncio.run(veh.frame())
c_frame = time.process_time()
asyncio.run(veh.frame())
c_frame2 = time.process_time()
print(c_import, c_world - c_import, c_frame - c_world, c_frame2 - c_frame)
"""


def startup() -> None:
    """A fresh process up to its first analysis frame: interpreter + imports, the world (model
    compile, textures), the first frame (EGL context, shaders, texture upload), a second frame."""
    r0 = os.times()
    w0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _STARTUP], capture_output=True, text=True, check=True
    )
    wall = time.perf_counter() - w0
    r1 = os.times()
    child_cpu = (r1.children_user - r0.children_user) + (r1.children_system - r0.children_system)
    imports, world, first, second = (float(v) for v in done.stdout.split()[-4:])
    print(f"sim_speed.startup.process_cpu_s: {child_cpu:.2f} s")
    print(f"sim_speed.startup.process_wall_s: {wall:.2f} s")
    print(f"sim_speed.startup.imports_cpu_s: {imports:.2f} s")
    print(f"sim_speed.startup.world_cpu_s: {world:.2f} s")
    print(f"sim_speed.startup.first_frame_cpu_s: {first:.3f} s")
    print(f"sim_speed.startup.second_frame_cpu_s: {second:.3f} s")


def fast_frame_agreement(bearings: int, scenes: list[str | None]) -> None:
    """The marker detector on the same video frames drawn in full and fast (no shadows, no
    anti-aliasing): balls found per frame, centre differences, errors against the truth, and
    the render CPU of each; frames on the start orbit at ``bearings`` headings per scene."""
    import math

    import numpy as np

    from orbitscan.app.params import RunnerParams
    from orbitscan.core.frames import world_from_camera
    from orbitscan.core.markers import (
        DetectionParams,
        calibrate_markers,
        detect_markers,
        radius_limits_from_geometry,
    )
    from orbitscan.sim.camera import apply_photometrics
    from orbitscan.sim.scene import load_scene
    from orbitscan.vehicles.sim import SimVehicle

    runner = RunnerParams()
    same = total = 0
    deltas: list[float] = []
    err = {False: [], True: []}  # type: ignore[var-annotated]
    cpu = {False: 0.0, True: 0.0}
    balls = {False: 0, True: 0}
    same_noise = 0
    for name in scenes:
        scene = load_scene(name)
        veh = SimVehicle(scene, video_size=(640, 480), still_size=(1600, 1200))
        ref = asyncio.run(veh.reference_photo()).image
        h, w = ref.shape[:2]
        cal = calibrate_markers(ref, point=((w - 1) / 2, (h - 1) / 2))
        k = veh.video_intrinsics
        st, c = scene.start, scene.object_centre_in_world
        limits = radius_limits_from_geometry(
            k, height_m=float(st.height_m), gimbal_pitch=float(st.gimbal_pitch),
            ball_radius_m=scene.marker_radius_m, tolerance=runner.detector_size_tolerance,
            height_tolerance_m=runner.detector_height_tolerance_m,
        )  # fmt: skip
        for fast in (False, True):  # the renderers' GL contexts before the clock runs
            veh.world.render(world_from_camera(st.position_in_world, st.yaw, st.gimbal_pitch),
                             k, fast=fast)  # fmt: skip
        for i in range(bearings):
            b = 2.0 * math.pi * i / bearings
            pos = c + np.array([scene.orbit_radius_m * math.cos(b), scene.orbit_radius_m * math.sin(b),
                                st.height_m])  # fmt: skip
            pose = world_from_camera(pos, math.atan2(c[1] - pos[1], c[0] - pos[0]),
                                     st.gimbal_pitch)  # fmt: skip
            found = {}
            for fast in (False, True):
                c0 = time.process_time()
                res = veh.world.render(pose, k, fast=fast)
                cpu[fast] += time.process_time() - c0
                image, _, _ = apply_photometrics(
                    res.image, np.random.default_rng(i), veh.photometrics, still=False
                )
                det = detect_markers(image, cal, params=DetectionParams(radius_limits=limits))
                found[fast] = np.array([[m.u, m.v] for m in det], float).reshape(-1, 2)
                truth = res.truth.markers_uv[res.truth.markers_visible]
                for u in found[fast]:
                    if len(truth):
                        err[fast].append(float(np.min(np.hypot(*(truth - u).T))))
                if not fast:  # the yardstick: the same full frame with other sensor noise
                    image, _, _ = apply_photometrics(
                        res.image, np.random.default_rng(i + 1000), veh.photometrics, still=False
                    )
                    det = detect_markers(image, cal, params=DetectionParams(radius_limits=limits))
                    noisy = np.array([[m.u, m.v] for m in det], float).reshape(-1, 2)
            total += 1
            same += len(found[False]) == len(found[True])
            same_noise += len(found[False]) == len(noisy)
            balls[False] += len(found[False])
            balls[True] += len(found[True])
            for u in found[False]:
                if len(found[True]):
                    deltas.append(float(np.min(np.hypot(*(found[True] - u).T))))
        asyncio.run(veh.close())
    n = max(total, 1)
    print(f"sim_speed.fast_frames.frames_compared: {total} count")
    print(f"sim_speed.fast_frames.same_ball_count_frac: {same / n:.3f}")
    # how often the count changes when only the sensor noise's seed does (the detector's own
    # sensitivity at the margin: partly hidden and edge balls)
    print(f"sim_speed.fast_frames.same_ball_count_frac_other_noise: {same_noise / n:.3f}")
    if deltas:
        print(f"sim_speed.fast_frames.centre_delta_median: {np.median(deltas):.3f} px")
        print(f"sim_speed.fast_frames.centre_delta_p95: {np.percentile(deltas, 95):.3f} px")
    for fast, label in ((False, "full"), (True, "fast")):
        if err[fast]:
            print(f"sim_speed.fast_frames.{label}_error_vs_truth_median: "
                  f"{np.median(err[fast]):.3f} px")  # fmt: skip
        print(f"sim_speed.fast_frames.{label}_render_cpu_per_frame: {cpu[fast] / n * 1e3:.1f} ms")
        print(f"sim_speed.fast_frames.{label}_balls_found: {balls[fast]} count")


def report(
    prefix: str, clock: StageClock, summary: dict[str, Any], cpu: float, wall: float
) -> None:
    sim_s = float(summary["duration_s"])
    for stage in STAGES:
        print(f"sim_speed.{prefix}{stage}.cpu_s: {clock.cpu_s[stage]:.2f} s")
    print(f"sim_speed.{prefix}cpu_s: {cpu:.2f} s")
    print(f"sim_speed.{prefix}wall_s: {wall:.2f} s")
    print(f"sim_speed.{prefix}sim_s: {sim_s:.1f} s")
    print(f"sim_speed.{prefix}frames_rendered: {clock.calls['render']} count")
    print(f"sim_speed.{prefix}images: {summary['images']} count")
    print(f"sim_speed.{prefix}land_reason: {summary.get('land_reason', '')}")
    for key, unit in (("radial_error_rms_pct", "%"), ("heading_error_rms_deg", "deg"),
                      ("seconds_per_image", "s")):  # fmt: skip
        value = summary.get(key)
        if isinstance(value, int | float):
            print(f"sim_speed.{prefix}{key}: {value:.3f} {unit}")
    print(f"sim_speed.{prefix}realtime_factor_cpu: {sim_s / cpu:.2f} x")
    print(f"sim_speed.{prefix}realtime_factor_wall: {sim_s / wall:.2f} x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shots", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--controller", default="servo", choices=("servo", "paper"))
    ap.add_argument("--scene", default=None)
    ap.add_argument("--images", default="none", choices=("full", "low", "none"))
    ap.add_argument(
        "--frames",
        default="full",
        choices=("full", "fast"),
        help="fast: video frames without shadows and anti-aliasing (SimVehicle fast_frames)",
    )
    ap.add_argument("--missions", type=int, default=2, help="flown one after the other")
    ap.add_argument(
        "--agreement",
        type=int,
        default=0,
        metavar="N",
        help="first compare the detector on N orbit frames per scene drawn full and fast",
    )
    ap.add_argument(
        "--campaign",
        type=Path,
        default=None,
        help="fly this campaign's missions (1st, 2nd, ...) as its Ray tasks do, in this process",
    )
    ap.add_argument("--no-startup", action="store_true", help="skip the fresh-process figures")
    ap.add_argument(
        "--first", type=int, default=0, help="with --campaign: the first mission's index"
    )
    ap.add_argument(
        "--rows",
        type=Path,
        default=None,
        help="with --campaign: append each mission's row (levels, ok, errors) to this JSON Lines file",
    )
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    args = ap.parse_args()
    with contextlib.suppress(OSError):
        print(f"sim_speed.load_average: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if args.campaign is not None:
        print(f"sim_speed.config: the missions of {args.campaign.name} as its tasks fly them")
    else:
        print(f"sim_speed.config: {args.shots} shots, {args.controller}, seed {args.seed}, "
              f"images {args.images}, frames {args.frames}, scene {args.scene or 'default'}")  # fmt: skip
    if args.agreement:
        fast_frame_agreement(args.agreement, [None, "backlit", "windy", "tower"])
    if not args.no_startup:
        startup()
    clock = StageClock()
    instrument(clock)
    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or Path(tmp)
        for i in range(args.missions):
            clock.reset()
            if args.campaign is not None:
                try:
                    summary, cpu, wall = fly_campaign_mission(args, base / "campaign",
                                                              args.first + i)  # fmt: skip
                except MissionError as exc:
                    print(exc)
                    continue
            else:
                summary, cpu, wall = fly_once(args, base / f"mission{i + 1}")
            report("" if i == 0 else "second_mission." if i == 1 else f"mission{i + 1}.",
                   clock, summary, cpu, wall)  # fmt: skip


if __name__ == "__main__":
    main()

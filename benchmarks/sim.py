"""Simulator benchmark: render time per frame with shadows, physics real-time factor, memory.

Renders the default scene from the start pose (raw render, and a full still with photometrics
and JPEG), flies the drone without rendering to measure the physics real-time factor, and reports
the peak resident memory. Prints ``name: value unit`` lines; timings are medians (shared CPU).

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/sim.py [--repeats N] [--sizes 640x480,...]``
"""

from __future__ import annotations

import argparse
import asyncio
import os
import resource
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from orbitscan.core.frames import world_from_camera
from orbitscan.io.cameras import find_camera
from orbitscan.sim.camera import PhotometricParams, apply_photometrics
from orbitscan.sim.scene import load_scene
from orbitscan.sim.world import SimWorld
from orbitscan.vehicles.sim import SimVehicle


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_render(sizes: list[tuple[int, int]], repeats: int) -> None:
    scene = load_scene()
    spec = find_camera(scene.camera)
    s = scene.start
    pose = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
    big = (max(w for w, _ in sizes), max(h for _, h in sizes))
    t0 = time.perf_counter()
    world = SimWorld(scene, offscreen_size=big)
    print(f"sim.world_build: {time.perf_counter() - t0:.2f} s")
    rng = np.random.default_rng(0)
    for w, h in sizes:
        k = spec.intrinsics.scaled(w, h)
        t0 = time.perf_counter()
        world.render(pose, k, truth=False)
        print(f"sim.render_first_{w}x{h}: {time.perf_counter() - t0:.3f} s")
        times, cpu, photo = [], [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = world.render(pose, k, truth=False)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            t0 = time.perf_counter()
            apply_photometrics(res.image, rng, PhotometricParams())
            photo.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        world.ground_truth(pose, k)
        gt = time.perf_counter() - t0
        print(f"sim.render_shadows_{w}x{h}: {statistics.median(times):.3f} s")
        # CPU seconds of all render threads (llvmpipe): on an idle 2-core machine the wall time
        # lies between half of this and all of it; a loaded machine inflates only the wall time.
        print(f"sim.render_cpu_{w}x{h}: {statistics.median(cpu):.3f} s")
        print(f"sim.photometrics_jpeg_{w}x{h}: {statistics.median(photo):.3f} s")
        print(f"sim.ground_truth_{w}x{h}: {gt * 1000:.2f} ms")
    print(f"sim.peak_rss_after_render: {_rss_mb():.0f} MB")
    world.close()


async def _fly(seconds: float) -> tuple[float, float]:
    v = SimVehicle(load_scene("windy"), video_size=(64, 48), still_size=(64, 48))
    await v.takeoff(4.0)
    t_sim0, t0 = v.t_s, time.perf_counter()
    await v.set_velocity(1.0, 0.0, 0.0, 0.3)
    await v.sleep(seconds / 2)
    await v.send_stick(0.0, 0.5, -0.2, 0.0, seconds / 2)
    wall = time.perf_counter() - t0
    sim = v.t_s - t_sim0
    await v.close()
    return sim, wall


def bench_physics(seconds: float) -> None:
    sim, wall = asyncio.run(_fly(seconds))
    print(f"sim.physics_realtime_factor: {sim / wall:.0f} x")
    print(f"sim.physics_step: {wall / sim * 1e6 / 200:.1f} us")


def _load() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="640x480,1600x1200,4000x3000")
    ap.add_argument("--flight-s", type=float, default=120.0)
    args = ap.parse_args()
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    print(f"sim.load_average: {_load()} (1, 5, 15 min)")
    bench_physics(args.flight_s)
    bench_render(sizes, args.repeats)  # type: ignore[arg-type]


if __name__ == "__main__":
    main()

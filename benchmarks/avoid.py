"""Obstacle-avoidance benchmark: default planner vs the seed paper's APF and ACO vs OMPL.

- 2D: seeded random 100 x 100 m worlds with 5-30 towers and houses, 2 m margin, flight at 10-12 m
  in a 5-14 m altitude band (every obstacle is taller, so every planner must go around). "Best known" is
  the shortest of: an exact visibility-graph path over all obstacles (circumscribing polygons,
  independent of the planners) and every planner's valid route.
- Moving AI: the maps and scenarios in ../shared/benchmarks/movingai (or $ORBITSCAN_MOVINGAI, or
  --movingai DIR): grid A* cost / optimal.
- 3D: worlds with 10-30 towers 20-60 m tall and a few houses; start and goal at 25-40 m.

Every route is checked independently by dense sampling against the true obstacles. Prints
``name: value unit`` lines; timings are medians of wall time and of process CPU time (the CPU is
shared, so wall time includes waiting for other processes; OMPL runs to its time budget).

Run: ``.venv/bin/python benchmarks/avoid.py [--worlds 20] [--worlds3d 10] [--aco-worlds 5]``
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from orbitscan.core.planning.avoid.aco import plan_avoid_aco
from orbitscan.core.planning.avoid.apf import plan_avoid_apf
from orbitscan.core.planning.avoid.clearance import CompiledObstacles, clearance_at
from orbitscan.core.planning.avoid.default import plan_avoid
from orbitscan.core.planning.avoid.planners import plan_route
from orbitscan.core.planning.avoid.result import AvoidResult
from orbitscan.core.planning.avoid.rrt3d import OmplParams, plan_avoid_3d
from orbitscan.core.planning.avoid.validate import heading_changes
from orbitscan.core.planning.avoid.visibility import visibility_shortest_path
from orbitscan.core.planning.avoid.world import Cylinder, Prism, World, box_footprint
from orbitscan.core.planning.movingai import run_scenarios
from orbitscan.io.obstacles import read_movingai

Planner = Callable[[World, tuple[float, float, float], tuple[float, float, float]], AvoidResult]


def world_2d(seed: int) -> tuple[World, tuple[float, ...], tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 31))
    obs: list[Cylinder | Prism] = []
    for i in range(n):
        c = (float(rng.uniform(5, 95)), float(rng.uniform(5, 95)))
        if rng.random() < 0.5:
            obs.append(
                Cylinder(
                    center_xy_m=c,
                    radius_m=float(rng.uniform(0.3, 2.5)),
                    height_m=float(rng.uniform(15, 60)),
                    name=f"tower {i}",
                )
            )
        else:
            fp = box_footprint(c, (rng.uniform(4, 14), rng.uniform(4, 14)), rng.uniform(0, math.pi))
            obs.append(
                Prism(footprint_xy_m=fp, height_m=float(rng.uniform(15, 25)), name=f"house {i}")
            )
    # altitude band 5-14 m: every obstacle (>= 15 m + 2 m margin) must be flown around, also by
    # the 3D planner
    w = World(
        obstacles=tuple(obs),
        margin_m=2.0,
        z_min_m=5.0,
        z_max_m=14.0,
        bounds_xy_m=(0.0, 0.0, 100.0, 100.0),
    )
    # endpoints: random free points at least 60 m apart
    while True:
        p = rng.uniform(1, 99, (2, 2))
        if math.dist(p[0], p[1]) < 60:
            continue
        s = (float(p[0, 0]), float(p[0, 1]), 10.0)
        g = (float(p[1, 0]), float(p[1, 1]), 12.0)
        if clearance_at(w, [s, g]).min() >= w.margin_m + 0.5:
            return w, s, g


def world_3d(seed: int) -> tuple[World, tuple[float, ...], tuple[float, ...]]:
    rng = np.random.default_rng(10_000 + seed)
    obs: list[Cylinder | Prism] = []
    for i in range(int(rng.integers(10, 31))):
        c = (float(rng.uniform(10, 90)), float(rng.uniform(10, 90)))
        obs.append(
            Cylinder(
                center_xy_m=c,
                radius_m=float(rng.uniform(0.5, 3.0)),
                height_m=float(rng.uniform(20, 60)),
                name=f"tower {i}",
            )
        )
    for i in range(int(rng.integers(2, 6))):
        c = (float(rng.uniform(10, 90)), float(rng.uniform(10, 90)))
        fp = box_footprint(c, (rng.uniform(6, 15), rng.uniform(6, 15)), rng.uniform(0, math.pi))
        obs.append(Prism(footprint_xy_m=fp, height_m=float(rng.uniform(6, 35)), name=f"house {i}"))
    w = World(
        obstacles=tuple(obs),
        margin_m=2.0,
        z_min_m=5.0,
        z_max_m=80.0,
        bounds_xy_m=(0.0, 0.0, 100.0, 100.0),
    )
    while True:
        p = rng.uniform(2, 98, (2, 2))
        if math.dist(p[0], p[1]) < 60:
            continue
        s = (float(p[0, 0]), float(p[0, 1]), float(rng.uniform(25, 40)))
        g = (float(p[1, 0]), float(p[1, 1]), float(rng.uniform(25, 40)))
        if clearance_at(w, [s, g]).min() >= w.margin_m + 0.5:
            return w, s, g


def independent_clearance(world: World, pts: np.ndarray, step: float = 0.01) -> float:
    """Sampled minimum clearance (an upper bound on the true minimum, within step / 2 of it):
    below the margin means a definite violation."""
    dense = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        dense.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return float(clearance_at(world, np.concatenate(dense)).min())


def run(planner: Planner, cases: list[tuple[World, tuple, tuple]]) -> list[dict]:
    out = []
    for w, s, g in cases:
        t0 = time.perf_counter()
        c0 = time.process_time()
        try:
            r = planner(w, s, g)
        except ValueError as exc:  # endpoints rejected: counts as a failure with its reason
            out.append(
                {
                    "ok": False,
                    "time": time.perf_counter() - t0,
                    "cpu": time.process_time() - c0,
                    "reason": str(exc),
                }
            )
            continue
        dt = time.perf_counter() - t0
        rec: dict = {"ok": bool(r), "time": dt, "cpu": time.process_time() - c0, "reason": r.reason}
        if r and r.route is not None:
            p = r.route.positions
            rec.update(
                length=r.route.length_m,
                turn=float(heading_changes(p).max(initial=0.0)),
                clearance=independent_clearance(w, p),
            )
            rec["violation"] = rec["clearance"] < w.margin_m - 1e-3
        out.append(rec)
    return out


def report(prefix: str, recs: list[dict], best: list[float], exists: list[bool]) -> None:
    n_exist = sum(exists)
    ok_exist = sum(1 for r, e in zip(recs, exists, strict=True) if e and r["ok"])
    print(
        f"{prefix}_success_rate: {100.0 * ok_exist / max(n_exist, 1):.1f} % ({ok_exist}/{n_exist} worlds with a route)"
    )
    ratios = [
        r["length"] / b for r, b in zip(recs, best, strict=True) if r["ok"] and math.isfinite(b)
    ]
    if ratios:
        print(f"{prefix}_length_over_best_median: {statistics.median(ratios):.4f} x")
        print(f"{prefix}_length_over_best_max: {max(ratios):.4f} x")
    turns = [r["turn"] for r in recs if r["ok"]]
    if turns:
        print(f"{prefix}_max_heading_change: {math.degrees(max(turns)):.1f} deg")
    clr = [r["clearance"] for r in recs if r["ok"]]
    if clr:
        print(f"{prefix}_min_clearance: {min(clr):.3f} m")
        print(
            f"{prefix}_clearance_violations: {sum(r.get('violation', False) for r in recs)} routes"
        )
    print(
        f"{prefix}_planning_time_median: {1000 * statistics.median(r['time'] for r in recs):.1f} ms"
    )
    cpu_ms = 1000 * statistics.median(r["cpu"] for r in recs)
    print(f"{prefix}_planning_cpu_time_median: {cpu_ms:.1f} ms")
    reasons = sorted(
        {
            r["reason"].split(":")[0] + ":" + r["reason"].split(":")[1][:50]
            for r in recs
            if not r["ok"] and ":" in r["reason"]
        }
    )
    for reason in reasons[:4]:
        print(f"# {prefix} failure: {reason}")


def reference_2d(w: World, s: tuple, g: tuple) -> float:
    comp = CompiledObstacles.of(w.obstacles)
    vis = visibility_shortest_path(
        comp, np.asarray(s[:2]), np.asarray(g[:2]), w.margin_m, bounds=w.bounds_xy_m, quad_segs=4
    )
    if vis is None:
        return math.inf
    xy = np.linalg.norm(np.diff(vis, axis=0), axis=1).sum()
    return float(math.hypot(xy, g[2] - s[2]))  # altitude climbs linearly along the path


def bench_2d(n: int, n_aco: int) -> None:
    cases = [world_2d(seed) for seed in range(n)]
    plan_avoid(*cases[0])  # warm up imports (scipy, shapely) outside the timings
    t0 = time.perf_counter()
    refs = [reference_2d(*c) for c in cases]
    print(f"2d_worlds: {n} worlds")
    print(f"2d_obstacles_mean: {np.mean([len(c[0].obstacles) for c in cases]):.1f} obstacles")
    print(
        f"2d_reference_time_total: {time.perf_counter() - t0:.1f} s (visibility graph, all obstacles)"
    )
    planners: dict[str, tuple[Planner, list]] = {
        "2d_default": (plan_avoid, cases),
        "2d_apf": (plan_avoid_apf, cases),
        "2d_aco": (plan_avoid_aco, cases[:n_aco]),
        "2d_rrt": (
            lambda w, s, g: plan_avoid_3d(w, s, g, ompl_params=OmplParams(time_budget_s=0.4)),
            cases,
        ),
    }
    results = {name: run(fn, cs) for name, (fn, cs) in planners.items()}
    best = list(refs)
    for recs in results.values():
        for i, r in enumerate(recs):
            if r["ok"]:
                best[i] = min(best[i], r["length"])
    exists = [math.isfinite(b) for b in best]
    for name, recs in results.items():
        report(name, recs, best[: len(recs)], exists[: len(recs)])
    vis_ratio = [r / b for r, b in zip(refs, best, strict=True) if math.isfinite(r)]
    print(f"2d_visibility_reference_over_best_median: {statistics.median(vis_ratio):.4f} x")


def bench_movingai(directory: Path) -> None:
    maps = sorted(directory.glob("*.map"))
    if not maps:
        print(f"# movingai: no .map files in {directory}")
        return
    for mp in maps:
        scen = mp.with_name(mp.name + ".scen")
        if not scen.is_file():
            continue
        grid, scenarios = read_movingai(mp, scen)
        t0 = time.perf_counter()
        res = run_scenarios(grid, scenarios)
        dt = time.perf_counter() - t0
        name = mp.stem
        ok = sum(r.ok for r in res)
        ratios = [r.ratio for r in res if r.scenario.reachable and math.isfinite(r.ratio)]
        print(f"movingai_{name}_astar_matches_optimal: {ok}/{len(res)} scenarios")
        print(f"movingai_{name}_astar_length_over_optimal_max: {max(ratios):.6f} x")
        print(f"movingai_{name}_astar_time_median: {1000 * dt / len(res):.2f} ms per scenario")


def bench_3d(n: int) -> None:
    cases = [world_3d(seed) for seed in range(n)]
    print(f"3d_worlds: {n} worlds")
    planners: dict[str, Planner] = {
        "3d_default": lambda w, s, g: plan_route(w, s, g, planner="default"),
        "3d_rrt": lambda w, s, g: plan_avoid_3d(w, s, g, ompl_params=OmplParams(time_budget_s=0.4)),
        "3d_apf": plan_avoid_apf,
    }
    results = {name: run(fn, cases) for name, fn in planners.items()}
    # reference: a long BIT* run
    ref = run(
        lambda w, s, g: plan_avoid_3d(w, s, g, ompl_params=OmplParams(time_budget_s=3.0)), cases
    )
    best = [r["length"] if r["ok"] else math.inf for r in ref]
    for recs in results.values():
        for i, r in enumerate(recs):
            if r["ok"]:
                best[i] = min(best[i], r["length"])
    exists = [math.isfinite(b) for b in best]
    for name, recs in results.items():
        report(name, recs, best, exists)


def main() -> None:
    print(f"# load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=20)
    ap.add_argument("--aco-worlds", type=int, default=5)
    ap.add_argument("--worlds3d", type=int, default=10)
    default_dir = os.environ.get(
        "ORBITSCAN_MOVINGAI",
        str(Path(__file__).resolve().parents[1] / ".." / "shared" / "benchmarks" / "movingai"),
    )
    ap.add_argument("--movingai", type=Path, default=Path(default_dir))
    args = ap.parse_args()
    bench_movingai(args.movingai)
    bench_2d(args.worlds, args.aco_worlds)
    bench_3d(args.worlds3d)


if __name__ == "__main__":
    main()

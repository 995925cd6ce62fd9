"""Campaign throughput on Ray (issue 20): missions per hour with 1 and 2 workers, the speed-up,
the simulation's real-time factor in campaign mode, and Ray's overhead against a plain flight.

    python benchmarks/campaign.py [--campaign benchmarks/campaigns/throughput.toml]
                                  [--missions 16] [--shots N] [--keep DIR]

Flies the first ``--missions`` missions of the campaign (default: the 16 of throughput.toml,
48 servo shots, 640x480 analysis video, no photos kept) three times, in one run of this script:

1. in one process, one after the other, as ``orbitscan fly`` does (the same fly.toml and
   scene a campaign task reads, ``app.fly.fly``), every library on one thread and the same
   work as a task (no per-mission report.html, kept worlds, no fsync);
2. as a campaign on a local Ray instance with 1 worker;
3. the same with 2 workers.

Prints ``name: value unit`` lines:

- ``campaign.missions_per_hour_1_worker`` / ``_2_workers``: missions / campaign wall time,
  counted from the moment Ray is up (``campaign.ray_start_s`` is printed on its own);
- ``campaign.speedup_2_workers``: wall(1 worker) / wall(2 workers) (floor 1.7x);
- ``campaign.realtime_factor``: median over the 1-worker missions of flight time (take-off to
  the end, simulated) / the task's wall time (floor 10x for the 48-shot servo mission);
- ``campaign.realtime_factor_cpu``: the same with the task's process CPU seconds instead of
  its wall time (what one core gives whatever the load; a task renders on one thread,
  ``LP_NUM_THREADS=1`` in app/campaign/tasks.py's THREAD_ENV, so on a quiet machine the two
  agree: before, Mesa's llvmpipe rendered on the second core too, which the wall figure
  counted as free);
- ``campaign.overhead_vs_fly``: wall(1 worker) / wall(the same missions in process)
  (floor 1.1x).

``--shots`` overrides the campaign's shots (a short proof run: the floors are for 48).
The figures are wall-clock ratios within one run: run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2

from orbitscan.app.campaign import Campaign, load_campaign, run_campaign
from orbitscan.app.campaign.engine import submission_order
from orbitscan.app.campaign.tasks import THREAD_ENV, kept_worlds_for, world_group
from orbitscan.app.config import load_fly_config
from orbitscan.app.faults import parse_faults
from orbitscan.app.fly import fly
from orbitscan.io.atomic import without_fsync
from orbitscan.io.campaign_results import read_results
from orbitscan.sim.scene import parse_scene
from orbitscan.sim.world_pool import keep_worlds

HERE = Path(__file__).resolve().parent


def _subset(campaign: Campaign, missions: int, shots: int | None) -> Campaign:
    chosen = campaign.missions[:missions]
    if shots is not None:
        chosen = [replace(m, fly={**m.fly, "shots": shots}) for m in chosen]
    return replace(campaign, missions=chosen)


def fly_in_process(campaign: Campaign, folder: Path) -> float:
    """Fly the missions one after the other in this process; their wall time (s).

    The same work as a task (app/campaign/tasks.py): no report.html unless the campaign's
    ``mission_report``, as many kept worlds between missions, no fsync, the missions in the
    order Ray gets them (seed by seed: the order decides which missions find their world
    kept)."""
    cv2.setNumThreads(1)
    keep_worlds(kept_worlds_for(len({world_group(m.fly, m.scene) for m in campaign.missions})))
    t0 = time.perf_counter()
    for m in submission_order(campaign.missions):
        inputs = folder / "inputs" / m.mission_id
        inputs.mkdir(parents=True, exist_ok=True)
        (inputs / "fly.toml").write_text(m.fly_toml, encoding="utf-8")
        cfg = load_fly_config(inputs / "fly.toml", out=str(folder / "runs" / m.mission_id),
                              seed=m.seed)  # fmt: skip
        cfg = replace(cfg, faults=parse_faults(m.faults), run_folder="replace",
                      report=campaign.mission_report)  # fmt: skip
        with without_fsync():
            result = fly(cfg, scene=parse_scene(m.scene_toml, source="scene"))
        print(f"  in process: mission {m.index} {result.summary['land_reason']}, "
              f"{result.summary['wall_s']:.1f} s", file=sys.stderr)  # fmt: skip
    return time.perf_counter() - t0


def fly_campaign(campaign: Campaign, folder: Path, workers: int) -> tuple[float, float, list]:
    """Run the missions as a campaign on ``workers``; (Ray start s, wall s after it, rows)."""
    marks: dict[str, float] = {"start": time.perf_counter()}

    def up(_session: object) -> None:
        marks["up"] = time.perf_counter()

    outcome = run_campaign(campaign, folder, workers=workers, on_session=up)
    wall = time.perf_counter() - marks["up"]
    rows = read_results(outcome.results).to_pylist()
    failed = [r for r in rows if not r["ok"]]
    for r in failed:
        print(f"  mission {r['index']} not ok: {r['land_reason']} {r['error']}", file=sys.stderr)
    return marks["up"] - marks["start"], wall, rows


def fly_in_child(args: argparse.Namespace, folder: Path) -> float:
    """:func:`fly_in_process` in a child process started with a task's thread settings (a
    library reads them when it loads, before this script could set them)."""
    cmd = [sys.executable, __file__, "--campaign", str(args.campaign), "--missions",
           str(args.missions), "--in-process", str(folder)]  # fmt: skip
    if args.shots is not None:
        cmd += ["--shots", str(args.shots)]
    done = subprocess.run(cmd, env={**os.environ, **THREAD_ENV}, check=True,
                          capture_output=True, text=True)  # fmt: skip
    sys.stderr.write(done.stderr)
    return float(done.stdout.strip().rsplit(" ", 1)[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", type=Path, default=HERE / "campaigns" / "throughput.toml")
    ap.add_argument("--missions", type=int, default=16)
    ap.add_argument("--shots", type=int, default=None)
    ap.add_argument("--keep", type=Path, default=None, help="Keep the folders here.")
    ap.add_argument("--in-process", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    campaign = _subset(load_campaign(args.campaign), args.missions, args.shots)
    if args.in_process is not None:  # the child of fly_in_child
        print(f"wall_s {fly_in_process(campaign, args.in_process):.3f}")
        return
    n = len(campaign.missions)
    root = args.keep or Path(tempfile.mkdtemp(prefix="orbitscan-campaign-bench-"))
    print(f"# {n} missions of {campaign.name} -> {root}", file=sys.stderr)
    inproc_s = fly_in_child(args, root / "in_process")
    start1, wall1, rows1 = fly_campaign(campaign, root / "workers1", 1)
    start2, wall2, rows2 = fly_campaign(campaign, root / "workers2", 2)
    ok1 = sum(r["ok"] for r in rows1)
    ok2 = sum(r["ok"] for r in rows2)
    factors = [r["metric.duration_s"] / r["wall_s"] for r in rows1 if r.get("metric.duration_s")]
    shots = sorted({m.fly.get("shots") for m in campaign.missions}, key=str)
    print(f"campaign.missions: {n} count")
    print(f"campaign.shots_per_mission: {','.join(str(s) for s in shots)} shots")
    print(f"campaign.missions_ok_1_worker: {ok1} of {n}")
    print(f"campaign.missions_ok_2_workers: {ok2} of {n}")
    print(f"campaign.ray_start_s: {statistics.median([start1, start2]):.1f} s")
    print(f"campaign.wall_in_process_s: {inproc_s:.1f} s")
    print(f"campaign.wall_1_worker_s: {wall1:.1f} s")
    print(f"campaign.wall_2_workers_s: {wall2:.1f} s")
    print(f"campaign.missions_per_hour_1_worker: {n / wall1 * 3600:.1f} missions/h")
    print(f"campaign.missions_per_hour_2_workers: {n / wall2 * 3600:.1f} missions/h")
    print(f"campaign.speedup_2_workers: {wall1 / wall2:.2f} x")
    if factors:
        print(f"campaign.realtime_factor: {statistics.median(factors):.2f} x")
    per_cpu = [r["metric.duration_s"] / r["cpu_s"] for r in rows1 if r.get("metric.duration_s")]
    if per_cpu:
        print(f"campaign.realtime_factor_cpu: {statistics.median(per_cpu):.2f} x")
    cpu = [r["cpu_s"] for r in rows1]
    rss = [r["worker_max_rss_mb"] for r in rows1 + rows2 if r.get("worker_max_rss_mb")]
    print(f"campaign.cpu_s_per_mission: {statistics.median(cpu):.1f} s")
    if rss:
        print(f"campaign.worker_max_rss_mb: {max(rss):.0f} MB")
    print(f"campaign.overhead_vs_fly: {wall1 / inproc_s:.3f} x")
    same = all(
        {k: v for k, v in a.items() if k.startswith("metric.")}
        == {k: v for k, v in b.items() if k.startswith("metric.")}
        for a, b in zip(rows1, rows2, strict=True)
    )
    print(f"campaign.same_metrics_1_and_2_workers: {'yes' if same else 'no'}")


if __name__ == "__main__":
    main()

"""One campaign task: a mission flown exactly as ``orbitscan fly`` flies it, or one batch
reconstruction, turned into a results row (io/campaign_results.py).

These functions run inside a Ray worker (app/campaign/engine.py submits them) but are plain
functions: a test calls them directly. A mission reads its fly configuration and scene from the
files the replay command names (``missions/<id>/fly.toml``, ``scene.toml``), through
:func:`orbitscan.app.config.load_fly_config` and :func:`orbitscan.sim.scene.load_scene`, and
flies :func:`orbitscan.app.fly.run_flight` on the simulator: the same code path as the verb.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from orbitscan.io.atomic import without_fsync, write_text_atomic
from orbitscan.io.campaign_results import FACTOR_PREFIX, flatten_metrics

__all__ = [
    "THREAD_ENV",
    "MissionJob",
    "ReconstructJob",
    "base_row",
    "kept_worlds_for",
    "mission_inputs",
    "run_mission",
    "run_reconstruction",
    "world_group",
]

# One thread per library in a task: Ray runs one task per CPU, so a library's own thread pool
# only competes with the other tasks (set before the worker imports them, and again per task).
# Mesa's software renderer too (LP_NUM_THREADS; else a thread per core in every worker: 2
# workers on 2 cores ran 4 render threads, and 1 worker rendered on the second core as well).
THREAD_ENV = {
    "LP_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "OPENCV_FOR_THREADS_NUM": "1",
    "MUJOCO_GL": "egl",
}
# idle simulator worlds a worker keeps for its next missions (sim/world_pool.py): a mission of
# the same world skips the model compile and the renderers' GL contexts (~0.9 CPU s) and flies
# the same flight bit for bit; a kept world holds ~170 MB (640x480 frames and stills), so one,
# or every world of a campaign of at most MAX_KEPT_WORLDS (kept_worlds_for: the missions go
# seed by seed, so a campaign of more worlds cycles through them all between two reuses)
KEPT_WORLDS = 1
MAX_KEPT_WORLDS = 2
# summary keys that are not figures of the flight (or differ between two runs of it)
_NOT_METRICS = ("wall_s", "run_dir", "battery_last_frame_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionJob:
    """Everything a worker needs to fly one mission (plain values: Ray pickles it)."""

    mission_id: str
    campaign: str
    index: int
    levels: dict[str, Any]
    seed: int
    fly_toml: str
    scene_toml: str
    faults: tuple[str, ...] = ()
    out_dir: str  # the campaign folder: missions/<id>/ and runs/<id>/ go in it
    code_version: str = ""
    replay: str = ""
    mission_report: bool = False  # the mission's report.html (campaigns: off, the campaign's
    # report replaces it; the flight, flight.jsonl and the summary are the same either way)
    kept_worlds: int = KEPT_WORLDS  # idle simulator worlds the worker keeps (kept_worlds_for)


@dataclass(frozen=True, kw_only=True, slots=True)
class ReconstructJob:
    """One run folder to reconstruct (io/reconstruct), with its row's identity."""

    mission_id: str
    campaign: str
    index: int
    run_dir: str
    out_dir: str  # the campaign folder: missions/<id>/attempts goes in it
    seed: int = -1
    dense: str | None = None  # the dense model's quality (draft|normal|high), None: sparse only
    code_version: str = ""
    replay: str = ""
    levels: dict[str, Any] = field(default_factory=dict)


def world_group(fly: dict[str, Any], scene: dict[str, Any]) -> str:
    """What decides a mission's simulator world (sim/world_pool.py's key): its scene but the
    wind, and the frame and still sizes."""
    sizes = {k: fly.get(k) for k in ("video_size", "still_size", "images")}
    return json.dumps([{k: v for k, v in scene.items() if k != "wind"}, sizes], sort_keys=True)


def kept_worlds_for(groups: int) -> int:
    """Worlds a worker keeps for a campaign whose missions need ``groups`` worlds: all of
    them when they fit in :data:`MAX_KEPT_WORLDS`, else one (the missions go seed by seed, so
    a world comes back only after all the others: a second kept one would be evicted first)."""
    return groups if 1 <= groups <= MAX_KEPT_WORLDS else KEPT_WORLDS


def mission_inputs(out_dir: Path, mission_id: str) -> tuple[Path, Path]:
    """Where a mission's fly configuration and scene files are (what its replay flies)."""
    folder = Path(out_dir) / "missions" / mission_id
    return folder / "fly.toml", folder / "scene.toml"


def _single_threaded() -> None:
    for key, value in THREAD_ENV.items():
        os.environ.setdefault(key, value)
    import cv2

    cv2.setNumThreads(1)


def _count_attempt(folder: Path) -> int:
    """This task's attempt number: a killed worker's retry finds the earlier count."""
    folder.mkdir(parents=True, exist_ok=True)
    counter = folder / "attempts"
    try:
        n = int(counter.read_text(encoding="utf-8").strip() or 0) + 1
    except (OSError, ValueError):
        n = 1
    write_text_atomic(counter, f"{n}\n")
    return n


def base_row(job: MissionJob | ReconstructJob, kind: str) -> dict[str, Any]:
    """A row of ``job`` with nothing measured yet (not ok, no error, one attempt)."""
    row: dict[str, Any] = {
        "mission_id": job.mission_id,
        "campaign": job.campaign,
        "index": job.index,
        "kind": kind,
        "seed": job.seed,
        "ok": False,
        "land_reason": "",
        "error": "",
        "wall_s": 0.0,
        "cpu_s": 0.0,
        "worker_max_rss_mb": None,
        "attempts": 1,
        "code_version": job.code_version,
        "replay": job.replay,
    }
    row.update({FACTOR_PREFIX + k: v for k, v in job.levels.items()})
    return row


def _timed(row: dict[str, Any], wall0: float, cpu0: float) -> dict[str, Any]:
    row["wall_s"] = time.perf_counter() - wall0
    row["cpu_s"] = time.process_time() - cpu0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux, bytes on macOS
    row["worker_max_rss_mb"] = peak / (2**20 if sys.platform == "darwin" else 1024)
    return row


def run_mission(job: MissionJob) -> dict[str, Any]:
    """Fly one mission; its results row (an error in the flight is a row with ``error``)."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    _single_threaded()
    from orbitscan.app.config import load_fly_config
    from orbitscan.app.faults import parse_faults
    from orbitscan.app.fly import fly
    from orbitscan.sim.scene import load_scene
    from orbitscan.sim.world_pool import keep_worlds

    keep_worlds(job.kept_worlds)
    out = Path(job.out_dir)
    fly_path, scene_path = mission_inputs(out, job.mission_id)
    row = base_row(job, "mission")
    row["attempts"] = _count_attempt(fly_path.parent)
    for path, text in ((fly_path, job.fly_toml), (scene_path, job.scene_toml)):
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            write_text_atomic(path, text)  # a cluster node: the driver wrote its own copy
    run_dir = out / "runs" / job.mission_id
    try:
        cfg = load_fly_config(fly_path, out=str(run_dir), seed=job.seed)
        cfg = replace(cfg, faults=parse_faults(job.faults), run_folder="replace",
                      report=job.mission_report)  # fmt: skip
        # no fsync: a task whose worker dies is flown again whole, into a replaced folder
        with without_fsync():
            result = fly(cfg, scene=load_scene(scene_path))
        summary = result.summary
        row.update(flatten_metrics(summary, skip=_NOT_METRICS))
        row["land_reason"] = str(summary.get("land_reason", ""))
        row["ok"] = bool(summary.get("landed")) and int(summary.get("rounds", 0)) >= cfg.levels
    except Exception as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"[:2000]
        row["ok"] = False
    return _timed(row, wall0, cpu0)


def run_reconstruction(job: ReconstructJob) -> dict[str, Any]:
    """Reconstruct one run folder (COLMAP, then the dense model when asked); its row."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    _single_threaded()
    from orbitscan.io.reconstruct import reconstruct_run
    from orbitscan.io.reconstruct.dense import dense_params_for

    row = base_row(job, "reconstruct")
    run_dir = Path(job.run_dir)
    row["attempts"] = _count_attempt(Path(job.out_dir) / "missions" / job.mission_id)
    try:
        dense = dense_params_for(job.dense) if job.dense is not None else None
        report = reconstruct_run(run_dir, dense=dense)
        row.update(flatten_metrics(report.to_dict(), skip=("wall_s", "cpu_s")))
        row["ok"] = bool(report)
        row["land_reason"] = ""
        if not report and report.problems:
            row["error"] = str(report.problems[0])[:2000]
    except Exception as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"[:2000]
    return _timed(row, wall0, cpu0)

"""``reconstruct_run``: the stages of one reconstruction in order (features, matching, mapping,
refinement, evaluation), each timed, and the report files of ``run_dir/colmap/``."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.io.jsonable import to_jsonable
from orbitscan.io.reconstruct.clock import StageClock
from orbitscan.io.reconstruct.dense.evaluate import evaluate_run
from orbitscan.io.reconstruct.dense.params import DenseParams
from orbitscan.io.reconstruct.dense.pipeline import run_dense
from orbitscan.io.reconstruct.dense.report import DenseReport
from orbitscan.io.reconstruct.evaluate import evaluate_models
from orbitscan.io.reconstruct.features import colmap_camera, extract_features, match_pairs
from orbitscan.io.reconstruct.inputs import find_images, read_focal_prior, read_positions
from orbitscan.io.reconstruct.mapping import map_from_poses, map_images, refine_models
from orbitscan.io.reconstruct.pairs import (
    exhaustive_pairs,
    level_pairs,
    levels_by_height,
    orbit_pairs,
)
from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams
from orbitscan.io.reconstruct.result import ReconstructionReport
from orbitscan.io.reconstruct.section import embed_in_run_report, write_html_fragment

__all__ = ["reconstruct_run"]


def _stamp(clock: StageClock, report: ReconstructionReport) -> ReconstructionReport:
    """``report`` with the times so far."""
    return replace(
        report,
        stage_wall_s={k: round(v, 3) for k, v in clock.wall_s.items()},
        wall_s=clock.total_wall_s(),
        cpu_s=clock.total_cpu_s(),
        stage_cpu_s={k: round(v, 3) for k, v in clock.cpu_s.items()},
        stage_peak_rss_mb={k: round(v, 1) for k, v in clock.peak_rss_mb.items()},
    )


def _quiet_colmap() -> None:
    import pycolmap

    pycolmap.logging.minloglevel = 2  # warnings and errors only; progress goes through ProgressFn


def _clear_stale(out: Path) -> Path:
    """Make ``out`` and remove the database and models of an earlier reconstruction; returns
    the database path."""
    out.mkdir(parents=True, exist_ok=True)
    db_path = out / "database.db"
    for stale in (db_path, out / "sparse"):
        if stale.is_dir():
            shutil.rmtree(stale)
        elif stale.exists():
            stale.unlink()
    return db_path


def _levels(positions: dict[str, Any], params: ReconstructParams) -> int:
    """How many levels the recorded heights make (0 without positions)."""
    if not positions:
        return 0
    heights = np.array([p[2] for p in positions.values()], float)
    return int(levels_by_height(heights, params.level_gap_m).max()) + 1


def reconstruct_run(
    run_dir: Path,
    params: ReconstructParams | None = None,
    *,
    progress: ProgressFn | None = None,
    dense: DenseParams | None = None,
) -> ReconstructionReport:
    """Reconstruct ``run_dir`` and write ``run_dir/colmap/``; returns the report (also written as
    ``colmap/report.json``). With ``dense``, the dense model follows (``run_dir/model/``, its
    report in ``report.dense``). Raises ValueError for a folder without usable images."""
    params = params or ReconstructParams()
    run_dir = Path(run_dir)
    prog: ProgressFn = progress or (lambda stage, done, total: None)
    images = find_images(run_dir)
    camera = colmap_camera([read_focal_prior(p) for p in images], params.camera_model)
    names = [p.name for p in images]
    out = run_dir / "colmap"
    db_path = _clear_stale(out)
    _quiet_colmap()
    clock = StageClock()
    with clock.stage("features"):
        extract_features(db_path, run_dir / "images", names, camera, params, prog)
    with clock.stage("matching"):
        # An explicit pair list: sequential-cyclic + spatial, or all pairs.
        positions = read_positions(run_dir, truth=False)
        levels = _levels(positions, params)
        if params.matcher == "exhaustive":
            pairs = exhaustive_pairs(names)
        elif params.level_neighbours and levels > 1:
            pairs = level_pairs(
                names,
                positions,
                overlap=params.overlap,
                across=params.level_neighbours,
                gap_m=params.level_gap_m,
                spatial_neighbours=params.spatial_neighbours,
            )
        else:
            pairs = orbit_pairs(
                names,
                overlap=params.overlap,
                positions=positions,
                spatial_neighbours=params.spatial_neighbours,
            )
        match_pairs(db_path, out / "pairs.txt", pairs, params, prog)
    sparse = out / "sparse"
    priors = run_dir / "colmap_priors"
    from_poses = params.mapper == "poses" or (
        params.mapper == "auto" and (priors / "images.txt").is_file() and levels > 1
    )
    with clock.stage("mapping"):
        if from_poses:
            models = map_from_poses(db_path, run_dir / "images", priors, sparse, params, prog)
        else:
            models = map_images(db_path, run_dir / "images", sparse, len(names), params, prog)
    with clock.stage("refinement"):
        unfiltered = refine_models(models, sparse, params, prog)
    with clock.stage("evaluation"):
        report = evaluate_models(
            run_dir, names, models, params, camera.focal_px, len(pairs), prog, unfiltered
        )
        report = replace(report, camera_model=camera.model, sift_upright=params.sift_upright)
    final = _stamp(clock, report)
    if dense is not None:
        final = replace(final, dense=_dense_model(run_dir, final, dense, prog).to_dict())
    _write_report_files(run_dir, final)
    return final


def _dense_model(
    run_dir: Path, sparse: ReconstructionReport, params: DenseParams, prog: ProgressFn
) -> DenseReport:
    """The dense stage on a complete sparse model (else a report saying why not), measured
    against the truth when the run has it; writes ``model/report.json``."""
    if not sparse.sparse_complete:
        why = sparse.problems[0] if sparse.problems else "not every image registered"
        report = DenseReport(
            quality=params.quality,
            backend="none",
            failed_stage="sparse",
            problems=[
                f"dense model not made: the sparse model is incomplete ({why}); the "
                "sparse result is kept in colmap/"
            ],
        )
    else:
        report = run_dense(run_dir, run_dir / sparse.outputs["model"], params, progress=prog)
        if report and (run_dir / "truth").is_dir():
            clock = StageClock()
            with clock.stage("evaluation"):
                prog("evaluation", 0, 1)
                truth = evaluate_run(run_dir)
                prog("evaluation", 1, 1)
            report = replace(
                report,
                truth=truth,
                scale_error_pct=truth.get("scale_error_pct"),
                stage_wall_s={
                    **report.stage_wall_s,
                    "evaluation": round(clock.wall_s["evaluation"], 3),
                },
                stage_cpu_s={
                    **report.stage_cpu_s,
                    "evaluation": round(clock.cpu_s["evaluation"], 3),
                },
            )
    out = run_dir / "model"
    out.mkdir(exist_ok=True)
    report.outputs["report_json"] = "model/report.json"
    (out / "report.json").write_text(json.dumps(to_jsonable(report.to_dict()), indent=2) + "\n")
    return report


def _write_report_files(run_dir: Path, report: ReconstructionReport) -> None:
    """``colmap/report.html`` and ``colmap/report.json``, and the section in the run's
    ``report.html`` when the flight wrote one (the report's outputs list them all)."""
    out = run_dir / "colmap"
    report.outputs["report_json"] = "colmap/report.json"
    report.outputs["html"] = "colmap/report.html"
    if (run_dir / "report.html").is_file():
        report.outputs["run_report"] = "report.html"
    write_html_fragment(out / "report.html", report)
    embed_in_run_report(run_dir / "report.html", report)
    (out / "report.json").write_text(json.dumps(to_jsonable(report.to_dict()), indent=2) + "\n")

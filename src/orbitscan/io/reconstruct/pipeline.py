"""``reconstruct_run``: the stages of one reconstruction in order (features, matching, mapping,
refinement, evaluation), each timed, and the report files of ``run_dir/colmap/``."""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from orbitscan.io.jsonable import to_jsonable
from orbitscan.io.reconstruct.evaluate import evaluate_models
from orbitscan.io.reconstruct.features import colmap_camera, extract_features, match_pairs
from orbitscan.io.reconstruct.inputs import find_images, read_focal_prior, read_positions
from orbitscan.io.reconstruct.mapping import map_images, refine_models
from orbitscan.io.reconstruct.pairs import exhaustive_pairs, orbit_pairs
from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams
from orbitscan.io.reconstruct.result import ReconstructionReport
from orbitscan.io.reconstruct.section import embed_in_run_report, write_html_fragment

__all__ = ["reconstruct_run"]


class _StageClock:
    """Wall and process CPU time (all threads) of each stage and of the whole run."""

    def __init__(self) -> None:
        self.wall_s: dict[str, float] = {}
        self.cpu_s: dict[str, float] = {}
        self._t_all = time.perf_counter()
        self._cpu_all = time.process_time()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0, c0 = time.perf_counter(), time.process_time()
        yield
        self.wall_s[name] = time.perf_counter() - t0
        self.cpu_s[name] = time.process_time() - c0

    def stamp(self, report: ReconstructionReport) -> ReconstructionReport:
        """``report`` with the times so far."""
        wall = time.perf_counter() - self._t_all
        return replace(
            report,
            stage_wall_s={k: round(v, 3) for k, v in self.wall_s.items()},
            wall_s=wall,
            cpu_s=time.process_time() - self._cpu_all,
            stage_cpu_s={k: round(v, 3) for k, v in self.cpu_s.items()},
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


def reconstruct_run(
    run_dir: Path,
    params: ReconstructParams | None = None,
    *,
    progress: ProgressFn | None = None,
) -> ReconstructionReport:
    """Reconstruct ``run_dir`` and write ``run_dir/colmap/``; returns the report (also written as
    ``colmap/report.json``). Raises ValueError for a folder without usable images."""
    params = params or ReconstructParams()
    run_dir = Path(run_dir)
    prog: ProgressFn = progress or (lambda stage, done, total: None)
    images = find_images(run_dir)
    camera = colmap_camera([read_focal_prior(p) for p in images], params.camera_model)
    names = [p.name for p in images]
    out = run_dir / "colmap"
    db_path = _clear_stale(out)
    _quiet_colmap()
    clock = _StageClock()
    with clock.stage("features"):
        extract_features(db_path, run_dir / "images", names, camera, params, prog)
    with clock.stage("matching"):
        # An explicit pair list: sequential-cyclic + spatial, or all pairs.
        if params.matcher == "exhaustive":
            pairs = exhaustive_pairs(names)
        else:
            pairs = orbit_pairs(
                names,
                overlap=params.overlap,
                positions=read_positions(run_dir, truth=False),
                spatial_neighbours=params.spatial_neighbours,
            )
        match_pairs(db_path, out / "pairs.txt", pairs, params, prog)
    sparse = out / "sparse"
    with clock.stage("mapping"):
        models = map_images(db_path, run_dir / "images", sparse, len(names), params, prog)
    with clock.stage("refinement"):
        unfiltered = refine_models(models, sparse, params, prog)
    with clock.stage("evaluation"):
        report = evaluate_models(
            run_dir, names, models, params, camera.focal_px, len(pairs), prog, unfiltered
        )
        report = replace(report, camera_model=camera.model, sift_upright=params.sift_upright)
    final = clock.stamp(report)
    _write_report_files(run_dir, final)
    return final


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

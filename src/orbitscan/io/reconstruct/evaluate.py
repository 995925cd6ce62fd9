"""How good a reconstruction is: the main model aligned to the true (or recorded) camera
centres, its cloud and preview written in that frame, and the camera and surface errors against
the truth, gathered in a :class:`ReconstructionReport`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.ply import write_ply
from orbitscan.io.reconstruct.align import Similarity, align_similarity
from orbitscan.io.reconstruct.diagnosis import diagnose_registration, no_model_advice
from orbitscan.io.reconstruct.inputs import read_positions
from orbitscan.io.reconstruct.mapping import MappedModel, camera_centres, model_points
from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams
from orbitscan.io.reconstruct.preview import write_preview_png
from orbitscan.io.reconstruct.result import ReconstructionReport
from orbitscan.io.reconstruct.score import SurfaceScore, load_mesh, score_against_mesh

__all__ = ["evaluate_models"]


@dataclass(frozen=True, kw_only=True, slots=True)
class _AlignedModel:
    """The main model in the world frame when it could be aligned (else in its own frame)."""

    truth: dict[str, NDArray[np.float64]]  # true camera positions by image name, {} if unknown
    has_target: bool  # poses.csv gave true or recorded positions to align to
    centres: dict[str, NDArray[np.float64]]  # camera centres, model frame
    common: list[str]  # images with a centre and a target position, capture order
    sim: Similarity  # model -> world; falsy when the alignment failed
    points_in_world: NDArray[np.float64]  # (N, 3)
    colours: NDArray[np.uint8]  # (N, 3) RGB
    cameras_in_world: NDArray[np.float64]  # (M, 3) centres of the registered images
    cloud_frame: str


def evaluate_models(
    run_dir: Path,
    names: list[str],
    models: dict[int, Any],
    params: ReconstructParams,
    focal_prior: float,
    n_pairs: int,
    prog: ProgressFn,
    unfiltered: dict[int, MappedModel] | None = None,
) -> ReconstructionReport:
    """Report on the ``models`` (``pycolmap.Reconstruction`` by index) made of ``names``; the
    largest is measured. Writes ``colmap/cloud.ply`` and ``colmap/preview.png``."""
    out = run_dir / "colmap"
    ordered = sorted(models.items(), key=lambda kv: -kv[1].num_reg_images())
    outputs: dict[str, str] = {"database": "colmap/database.db"}
    if not ordered:
        return _no_model_report(names, params, focal_prior, n_pairs, outputs)
    best_idx, rec = ordered[0]
    reg = diagnose_registration(names, ordered)
    problems = [*reg.problems]
    outputs["model"] = f"colmap/sparse/{best_idx}"
    cam = next(iter(rec.cameras.values()))
    focal = float(cam.params[0])
    aligned = _align_model(run_dir, names, rec)
    if not aligned.sim and aligned.has_target:
        problems.append(f"could not align the model to the world: {aligned.sim.reason}")
    write_ply(out / "cloud.ply", aligned.points_in_world, colours=aligned.colours)
    outputs["cloud"] = "colmap/cloud.ply"
    mapped = unfiltered.get(best_idx) if unfiltered else None
    kw: dict[str, Any] = {}
    if aligned.truth and aligned.sim:
        kw, truth_problems = _truth_figures(run_dir, aligned, params, prog, mapped)
        problems += truth_problems
    report = ReconstructionReport(
        images_total=len(names),
        images_registered=len(reg.registered),
        models=len(ordered),
        model_sizes=[int(m.num_reg_images()) for _, m in ordered],
        unregistered=reg.unregistered,
        reprojection_error_px=float(rec.compute_mean_reprojection_error()),
        points=int(rec.num_points3D()),
        mean_track_length=float(rec.compute_mean_track_length()),
        wall_s=0.0,
        stage_wall_s={},
        matcher=params.matcher,
        pairs=n_pairs,
        focal_prior_px=focal_prior,
        focal_px=focal,
        problems=problems,
        suggestions=[*reg.suggestions],
        cloud_frame=aligned.cloud_frame,
        # what the mapper made of the main model before the point filter
        points_mapped=len(mapped.points) if mapped is not None else 0,
        max_point_error_px=params.max_point_error_px,
        min_track_length=params.min_track_length,
        min_tri_angle_deg=params.min_tri_angle_deg,
        model_images=reg.model_images,
        tolerance_m=params.tolerance_m,
        outputs=outputs,
        **kw,
    )
    write_preview_png(
        out / "preview.png", aligned.points_in_world, aligned.colours, aligned.cameras_in_world
    )
    outputs["preview"] = "colmap/preview.png"
    return report


def _no_model_report(
    names: list[str],
    params: ReconstructParams,
    focal_prior: float,
    n_pairs: int,
    outputs: dict[str, str],
) -> ReconstructionReport:
    problems, suggestions = no_model_advice(len(names))
    return ReconstructionReport(
        images_total=len(names),
        images_registered=0,
        models=0,
        model_sizes=[],
        unregistered=list(names),
        reprojection_error_px=float("nan"),
        points=0,
        mean_track_length=0.0,
        wall_s=0.0,
        stage_wall_s={},
        matcher=params.matcher,
        pairs=n_pairs,
        focal_prior_px=focal_prior,
        focal_px=float("nan"),
        problems=problems,
        suggestions=suggestions,
        tolerance_m=params.tolerance_m,
        outputs=outputs,
    )


def _align_model(run_dir: Path, names: list[str], rec: Any) -> _AlignedModel:
    """Align to the truth when known, else to the recorded (estimated) positions."""
    truth = read_positions(run_dir, truth=True)
    estimates = read_positions(run_dir, truth=False)
    target = truth or estimates
    centres = camera_centres(rec)
    common = [n for n in names if n in centres and n in target]
    sim = (
        align_similarity(
            np.array([centres[n] for n in common]), np.array([target[n] for n in common])
        )
        if common
        else Similarity(reason="no recorded positions in poses.csv")
    )
    xyz = model_points(rec)
    rgb = np.array([p.color for p in rec.points3D.values()], dtype=np.uint8).reshape(-1, 3)
    cloud_frame = "colmap"
    if sim:
        xyz_world = sim.apply(xyz)
        cloud_frame = (
            "world (aligned to true camera centres)"
            if truth
            else "world (aligned to recorded positions)"
        )
    else:
        xyz_world = xyz
    cams_world = np.array(
        [sim.apply(centres[n])[0] if sim else centres[n] for n in names if n in centres]
    )
    return _AlignedModel(
        truth=truth,
        has_target=bool(target),
        centres=centres,
        common=common,
        sim=sim,
        points_in_world=xyz_world,
        colours=rgb,
        cameras_in_world=cams_world,
        cloud_frame=cloud_frame,
    )


def _truth_figures(
    run_dir: Path,
    a: _AlignedModel,
    params: ReconstructParams,
    prog: ProgressFn,
    mapped: MappedModel | None,
) -> tuple[dict[str, Any], list[str]]:
    """Camera centre error against the truth, and the surface figures when the true mesh is
    there: report fields and problems."""
    true_c = np.array([a.truth[n] for n in a.common])
    est_c = a.sim.apply(np.array([a.centres[n] for n in a.common]))
    rmse = float(np.sqrt(np.mean(np.sum((est_c - true_c) ** 2, axis=1))))
    mesh = load_mesh(run_dir)
    centre_xy = (
        np.asarray(mesh.bounds).mean(axis=0)[:2] if mesh is not None else true_c[:, :2].mean(axis=0)
    )
    radius = float(np.mean(np.linalg.norm(true_c[:, :2] - centre_xy, axis=1)))
    kw: dict[str, Any] = dict(
        camera_rmse_m=rmse,
        orbit_radius_m=radius,
        camera_rmse_pct_radius=100.0 * rmse / radius if radius > 0 else float("nan"),
        alignment_scale=a.sim.scale,
    )
    if mesh is None:
        return kw, ["truth/object.ply missing: accuracy and completeness not measured"]
    surface, problems = _surface_figures(mesh, a, params, prog, mapped)
    kw.update(surface)
    return kw, problems


def _surface_figures(
    mesh: Any,
    a: _AlignedModel,
    params: ReconstructParams,
    prog: ProgressFn,
    mapped: MappedModel | None,
) -> tuple[dict[str, Any], list[str]]:
    """Accuracy and completeness of the cloud against the true ``mesh``, and the accuracy of
    every point the mapper made (aligned on its own cameras, so that the filter's effect is
    visible): report fields and problems."""

    def score_points(points: NDArray[np.float64]) -> SurfaceScore:
        return score_against_mesh(
            points,
            mesh,
            tolerance_m=params.tolerance_m,
            object_margin_m=params.object_margin_m,
            ground_clearance_m=params.ground_clearance_m,
            seed=params.seed,
        )

    prog("evaluation", 0, 1)
    score = score_points(a.points_in_world)
    prog("evaluation", 1, 1)
    kw: dict[str, Any] = dict(
        accuracy_frac_within_1cm=score.accuracy_frac,
        completeness_frac=score.completeness_frac,
        object_points=score.object_points,
        median_point_error_m=score.median_error_m,
    )
    if mapped is not None:
        both = [n for n in a.common if n in mapped.centres]
        sim_u = align_similarity(
            np.array([mapped.centres[n] for n in both]), np.array([a.truth[n] for n in both])
        )
        if sim_u:
            raw = score_points(sim_u.apply(mapped.points))
            kw.update(
                accuracy_frac_within_1cm_mapped=raw.accuracy_frac,
                object_points_mapped=raw.object_points,
            )
    problems = ["no reconstructed point lies on the object"] if score.object_points == 0 else []
    return kw, problems

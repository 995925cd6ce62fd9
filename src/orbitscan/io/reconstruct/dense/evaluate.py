"""The dense mesh against the simulator's truth: accuracy (mesh surface near the true surface)
and completeness (the true surface the photos see, near the mesh), at 1 and 2 cm, and the
F-score. Only benchmarks and runs with ``truth/`` use it; nothing else depends on the truth."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.align import Similarity
from orbitscan.io.reconstruct.dense.views import View
from orbitscan.io.reconstruct.score import SurfaceSampling, distances_to_mesh

__all__ = ["compose_world_to_truth", "evaluate_run", "score_dense_mesh", "visible_samples"]

TOLERANCES_M = (0.01, 0.02)


def compose_world_to_truth(model_to_world: Similarity, model_to_truth: Similarity) -> Similarity:
    """The similarity taking the georeferenced world frame onto the truth frame."""
    s = model_to_truth.scale / model_to_world.scale
    rot = model_to_truth.rotation @ model_to_world.rotation.T
    return Similarity(
        scale=s,
        rotation=rot,
        translation=model_to_truth.translation - s * rot @ model_to_world.translation,
    )


def visible_samples(
    samples: NDArray[np.float64],
    normals: NDArray[np.float64],
    views: list[View],
    *,
    tol_m: float = 0.015,
    cell_px: int = 4,
) -> NDArray[np.int64]:
    """How many views see each surface sample (N, 3) with outward ``normals`` (N, 3): in the
    frame, facing the camera, and not behind the nearest sample in a z-buffer of the samples."""
    count = np.zeros(len(samples), np.int64)
    for v in views:
        uv, z = v.project(samples)
        facing = np.sum(normals * (v.centre - samples), axis=1) > 0
        ok = (
            facing
            & (z > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < v.width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < v.height)
        )
        # occluders face the camera or not: the z-buffer takes every sample in the frame
        inframe = (
            (z > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < v.width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < v.height)
        )
        w = v.width // cell_px + 1
        cells = (uv[inframe, 1] // cell_px).astype(np.int64) * w + (
            uv[inframe, 0] // cell_px
        ).astype(np.int64)
        zb = np.full((v.height // cell_px + 1) * w, np.inf)
        np.minimum.at(zb, cells, z[inframe])
        idx = np.nonzero(ok)[0]
        cell_ok = (uv[idx, 1] // cell_px).astype(np.int64) * w + (uv[idx, 0] // cell_px).astype(
            np.int64
        )
        count[idx[z[idx] <= zb[cell_ok] + tol_m]] += 1
    return count


def score_dense_mesh(
    verts_truth: NDArray[np.float64],
    faces: NDArray[np.int64],
    truth_mesh: Any,
    views_truth: list[View],
    *,
    samples: int = 100_000,
    seed: int = 0,
) -> dict[str, float]:
    """Accuracy, completeness and F-score at 1 and 2 cm of a mesh already in the truth frame;
    ``views_truth`` (also in the truth frame) decide which true surface the photos see."""
    import trimesh

    mesh = trimesh.Trimesh(verts_truth, faces, process=False)
    truth = truth_mesh if isinstance(truth_mesh, trimesh.Trimesh) else trimesh.Trimesh(truth_mesh)
    out: dict[str, float] = {}
    if len(faces) == 0:
        return {"accuracy_1cm": 0.0, "completeness_1cm": 0.0}
    pts, _ = trimesh.sample.sample_surface(mesh, samples, seed=seed)
    d_acc = distances_to_mesh(np.asarray(pts), truth, seed=seed)
    tpts, tface = trimesh.sample.sample_surface(truth, samples, seed=seed + 1)
    tnorm = np.asarray(truth.face_normals)[tface]
    seen = visible_samples(np.asarray(tpts), tnorm, views_truth) >= 2
    fine = SurfaceSampling(spacing_m=0.003, max_samples=2_000_000)
    d_comp = distances_to_mesh(np.asarray(tpts)[seen], mesh, sampling=fine, seed=seed)
    out["visible_truth_frac"] = float(seen.mean())
    out["median_error_m"] = float(np.median(d_acc))
    for tol in TOLERANCES_M:
        cm = f"{round(tol * 100)}cm"
        acc = float(np.mean(d_acc <= tol))
        comp = float(np.mean(d_comp <= tol)) if len(d_comp) else 0.0
        out[f"accuracy_{cm}"] = acc
        out[f"completeness_{cm}"] = comp
        out[f"fscore_{cm}"] = 2 * acc * comp / (acc + comp) if acc + comp > 0 else 0.0
    return out


def evaluate_run(run_dir: object, mesh_path: object | None = None) -> dict[str, float]:
    """The dense mesh of a run (``model/mesh.ply``, georeferenced world frame) against
    ``truth/object.ply``: the model's cameras are aligned to the true camera centres
    (similarity), which carries the mesh into the truth frame; also the scale error of the
    GPS georeference against that alignment. ``{}`` without truth."""
    from pathlib import Path

    import pycolmap
    import trimesh

    from orbitscan.io.reconstruct.dense.views import georeference, load_views
    from orbitscan.io.reconstruct.inputs import read_positions
    from orbitscan.io.reconstruct.score import load_mesh

    run = Path(str(run_dir))
    truth_mesh = load_mesh(run)
    truth_pos = read_positions(run, truth=True)
    rec_dir = run / "colmap" / "dense" / "sparse"
    path = Path(str(mesh_path)) if mesh_path else run / "model" / "mesh.ply"
    if truth_mesh is None or not truth_pos or not rec_dir.is_dir() or not path.is_file():
        return {}
    rec = pycolmap.Reconstruction(str(rec_dir))
    to_truth = georeference(rec, truth_pos)
    to_world = georeference(rec, read_positions(run, truth=False))
    if to_truth.source == "none" or to_world.source == "none":
        return {}  # without recorded positions the mesh has no world frame to compare
    mesh: Any = trimesh.load(path, force="mesh")
    verts = np.asarray(mesh.vertices)
    verts = compose_world_to_truth(to_world.sim, to_truth.sim).apply(verts)
    big = np.full(3, 1e12)
    views = load_views(rec, run / "colmap" / "dense" / "images", to_truth.sim, -big, big)
    out = score_dense_mesh(verts, np.asarray(mesh.faces), truth_mesh, views)
    out["scale_error_pct"] = 100.0 * (to_world.sim.scale / to_truth.sim.scale - 1.0)
    return out

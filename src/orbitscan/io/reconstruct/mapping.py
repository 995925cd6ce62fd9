"""COLMAP's incremental mapping of the matched images (or, for a multi-level orbit, the points
triangulated from the flight's recorded poses and everything bundle-adjusted: :func:`map_from_poses`),
then the refinement that keeps the points several images agree on (with one more global bundle
adjustment)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams

__all__ = [
    "MappedModel",
    "camera_centres",
    "filter_points",
    "map_from_poses",
    "map_images",
    "model_points",
    "refine_models",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class MappedModel:
    """A model as the mapper left it, before the point filter (model frame): camera centres
    (3,) by image name and the points (N, 3)."""

    centres: dict[str, NDArray[np.float64]]
    points: NDArray[np.float64]


def camera_centres(rec: Any) -> dict[str, NDArray[np.float64]]:
    """Camera centres of a ``pycolmap.Reconstruction`` by image name (model frame)."""
    return {
        rec.image(i).name: np.asarray(rec.image(i).projection_center()) for i in rec.reg_image_ids()
    }


def model_points(rec: Any) -> NDArray[np.float64]:
    """The 3D points (N, 3) of a ``pycolmap.Reconstruction`` (model frame)."""
    return np.array([p.xyz for p in rec.points3D.values()], dtype=float).reshape(-1, 3)


def map_images(
    db_path: Path,
    images_dir: Path,
    sparse: Path,
    n_images: int,
    params: ReconstructParams,
    prog: ProgressFn,
) -> dict[int, Any]:
    """Incremental mapping of the database into the new folder ``sparse``; the models
    (``pycolmap.Reconstruction``) by index, none when no pair could initialise one."""
    import pycolmap

    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = params.num_threads
    mapping.random_seed = params.seed
    mapping.ba_refine_focal_length = params.refine_focal
    mapping.mapper.abs_pose_refine_focal_length = params.refine_focal
    mapping.min_model_size = max(3, min(10, n_images // 3))
    mapping.ba_global_frames_ratio = params.ba_global_growth
    mapping.ba_global_points_ratio = params.ba_global_growth
    mapping.ba_global_max_refinements = params.ba_global_max_refinements
    mapping.triangulation.min_angle = params.mapper_min_tri_angle_deg
    mapping.mapper.filter_min_tri_angle = params.mapper_min_tri_angle_deg
    registered = [0]
    prog("mapping", 0, n_images)

    def on_image() -> None:
        registered[0] += 1
        prog("mapping", min(registered[0], n_images), n_images)

    sparse.mkdir()
    models: dict[int, Any] = pycolmap.incremental_mapping(
        db_path, images_dir, sparse, options=mapping, next_image_callback=on_image
    )
    prog("mapping", n_images, n_images)
    return models


def map_from_poses(
    db_path: Path,
    images_dir: Path,
    priors_dir: Path,
    sparse: Path,
    params: ReconstructParams,
    prog: ProgressFn,
) -> dict[int, Any]:
    """One model: every image placed at the flight's recorded pose (``priors_dir``, the run's
    ``colmap_priors/``: cam_from_world of the vehicle's estimate), the matches triangulated
    from those poses, then poses and points bundle-adjusted together (the camera's
    intrinsics kept) ``params.pose_refinements`` times, each followed by COLMAP's point filter.
    An image left with fewer than ``params.min_image_points`` points is deregistered: it is
    in the model only where the photos say so. Written to ``sparse/0``.

    Incremental mapping registers a view of the tower's four alike faces, its repeated
    windows or the tiled ground on a wrong match (a camera metres off, the cap's at hundreds
    of metres); a match that disagrees with the recorded poses by more than the mapper's
    reprojection limit is not triangulated here.
    """
    import pycolmap

    priors = pycolmap.Reconstruction(str(priors_dir))
    poses = {im.name: im.cam_from_world() for im in priors.images.values()}
    db = pycolmap.Database.open(str(db_path))
    try:
        rec = pycolmap.Reconstruction()
        for cam in db.read_all_cameras():
            rec.add_camera_with_trivial_rig(cam)
        for im in db.read_all_images():
            if im.name in poses:
                image = pycolmap.Image(name=im.name, camera_id=im.camera_id, image_id=im.image_id)
                rec.add_image_with_trivial_frame(image, poses[im.name])
    finally:
        db.close()
    n = rec.num_reg_images()
    prog("mapping", 0, n)
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = params.num_threads
    options.triangulation.min_angle = params.mapper_min_tri_angle_deg
    sparse.mkdir()
    out = sparse / "0"
    out.mkdir()
    rec = pycolmap.triangulate_points(rec, db_path, images_dir, out, options=options)
    for _ in range(params.pose_refinements):
        _final_bundle_adjustment(rec, params, extra=False)
        pycolmap.ObservationManager(rec).filter_all_points3D(
            options.mapper.filter_max_reproj_error, params.mapper_min_tri_angle_deg
        )
    for image_id in list(rec.reg_image_ids()):
        if rec.image(image_id).num_points3D < params.min_image_points:
            rec.deregister_frame(rec.image(image_id).frame_id)
    prog("mapping", n, n)
    return {0: rec} if rec.num_reg_images() else {}


def refine_models(
    models: dict[int, Any], sparse: Path, params: ReconstructParams, prog: ProgressFn
) -> dict[int, MappedModel]:
    """Keep the points that several images agree on (:func:`filter_points` with the params'
    rule), adjust once more, filter again, and write each model to ``sparse/<k>``. Returns what
    the mapper had made of each model before the filter."""
    prog("refinement", 0, len(models))
    unfiltered = {
        k: MappedModel(centres=camera_centres(m), points=model_points(m)) for k, m in models.items()
    }
    rule = (params.max_point_error_px, params.min_track_length, params.min_tri_angle_deg)
    for done, (k, rec) in enumerate(sorted(models.items()), start=1):
        filter_points(rec, *rule)
        _final_bundle_adjustment(rec, params)
        filter_points(rec, *rule)  # the adjustment moved points: the rule holds for the output
        rec.write_binary(str(sparse / str(k)))
        prog("refinement", done, len(models))
    return unfiltered


def filter_points(
    rec: Any, max_error_px: float, min_track_length: int, min_tri_angle_deg: float = 0.0
) -> int:
    """Delete the 3D points of ``rec`` (a ``pycolmap.Reconstruction``) with a mean reprojection
    error above ``max_error_px``, then (COLMAP's own filters) those whose rays meet at less than
    ``min_tri_angle_deg`` for every pair of their images, and those seen in fewer than
    ``min_track_length`` images. Returns how many points were deleted."""
    import pycolmap

    before = int(rec.num_points3D())
    for pid in [pid for pid, p in rec.points3D.items() if not p.error <= max_error_px]:
        rec.delete_point3D(pid)
    obs = pycolmap.ObservationManager(rec)
    if min_tri_angle_deg > 0:
        obs.filter_points3D_with_small_triangulation_angle(
            min_tri_angle_deg, set(rec.point3D_ids())
        )
    obs.filter_points3D_with_short_tracks(min_track_length)
    return before - int(rec.num_points3D())


def _final_bundle_adjustment(rec: Any, params: ReconstructParams, extra: bool = True) -> None:
    import pycolmap

    if rec.num_reg_images() < 2 or rec.num_points3D() == 0:
        return
    ba = pycolmap.BundleAdjustmentOptions()
    ba.refine_focal_length = params.refine_focal
    ba.refine_principal_point = False
    ba.refine_extra_params = extra  # as the mapper's global adjustments
    ba.print_summary = False
    ba.ceres.solver_options.num_threads = params.num_threads
    config = pycolmap.BundleAdjustmentConfig()
    for image_id in rec.reg_image_ids():
        config.add_image(image_id)
    config.fix_gauge(pycolmap.BundleAdjustmentGauge.TWO_CAMS_FROM_WORLD)
    # The adjuster itself, not pycolmap.bundle_adjustment(), which logs a heading at INFO level.
    pycolmap.create_default_bundle_adjuster(ba, config, rec).solve()
    rec.update_point_3d_errors()

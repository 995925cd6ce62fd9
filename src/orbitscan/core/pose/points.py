"""Absolute camera pose from known world points and their pixels: OpenCV PnP inside RANSAC,
then Levenberg-Marquardt on the inliers with the inliers chosen again (the seed's P4P, §6.2)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.pose.checks import as_array, collinear, rms
from orbitscan.core.pose.results import CameraPose, PoseFailure

__all__ = ["MIN_POINTS", "PointPoseParams", "estimate_pose_from_points", "point_residuals_px"]

MIN_POINTS = 4  # P3P has up to four solutions; a fourth point picks one


@dataclass(frozen=True, kw_only=True, slots=True)
class PointPoseParams:
    """Tuning of :func:`estimate_pose_from_points`."""

    ransac_threshold_px: float = 2.0  # 4 sigma of 0.5 px detection noise
    ransac_confidence: float = 0.9999
    ransac_iterations: int = 2000  # OpenCV's RANSAC stops earlier once the confidence is reached
    refine_rounds: int = 3  # LM, re-select inliers, LM ... (stops when the inliers stay)

    def __post_init__(self) -> None:
        if not self.ransac_threshold_px > 0:
            raise ValueError(f"ransac_threshold_px must be > 0, got {self.ransac_threshold_px}")
        if not 0 < self.ransac_confidence < 1:
            raise ValueError(f"ransac_confidence must be in (0, 1), got {self.ransac_confidence}")
        if self.ransac_iterations < 1:
            raise ValueError(f"ransac_iterations must be >= 1, got {self.ransac_iterations}")
        if self.refine_rounds < 1:
            raise ValueError(f"refine_rounds must be >= 1, got {self.refine_rounds}")


def point_residuals_px(
    rvec: ArrayLike,
    tvec: ArrayLike,
    points_in_world: NDArray[np.float64],
    uv: NDArray[np.float64],
    intrinsics: CameraIntrinsics,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Reprojection error (px, N) of each point for camera_from_world (rvec, tvec), and whether
    the point lies in front of the camera."""
    rvec = np.asarray(rvec, dtype=float).reshape(3)
    tvec = np.asarray(tvec, dtype=float).reshape(3)
    rot, _ = cv2.Rodrigues(rvec)
    z = points_in_world @ rot[2] + tvec[2]
    proj, _ = cv2.projectPoints(
        points_in_world, rvec, tvec, intrinsics.matrix, intrinsics.dist_coeffs
    )
    err = np.linalg.norm(proj.reshape(-1, 2) - uv, axis=1)
    return err, z > 0


def estimate_pose_from_points(
    points_in_world: ArrayLike,
    uv: ArrayLike,
    intrinsics: CameraIntrinsics,
    params: PointPoseParams | None = None,
) -> CameraPose | PoseFailure:
    """The camera pose from N >= 4 world points and their pixels; outliers allowed.

    Parameters
    ----------
    points_in_world
        (N, 3) world points, ENU metres.
    uv
        (N, 2) their pixels in the (distorted) image of ``intrinsics``.
    intrinsics
        The camera; its Brown distortion is modelled.
    params
        RANSAC threshold and refinement rounds.

    Returns
    -------
    CameraPose or PoseFailure
        The pose with its inliers (reprojection error under the threshold, in front of the
        camera), or the reason it could not be found (too few points, collinear points, no
        consensus).

    Examples
    --------
    >>> from orbitscan.core.frames import world_from_camera, transform_points
    >>> k = CameraIntrinsics(fx=800., fy=800., cx=320., cy=240., width_px=640, height_px=480)
    >>> pose = world_from_camera([0.0, -20.0, 10.0], np.pi / 2, -0.4)
    >>> rng = np.random.default_rng(0)
    >>> pts = rng.uniform([-5, -5, 0], [5, 5, 4], (12, 3))
    >>> uv = k.project(transform_points(np.linalg.inv(pose), pts))
    >>> est = estimate_pose_from_points(pts, uv, k)
    >>> est.inliers, bool(np.allclose(est.world_from_camera, pose, atol=1e-6))
    (12, True)
    >>> estimate_pose_from_points(pts[:3], uv[:3], k).reason
    'too few points: 3 given, at least 4 needed'
    """
    p = params or PointPoseParams()
    pts = as_array(points_in_world, "points_in_world", 3)
    pix = as_array(uv, "uv", 2)
    if len(pts) != len(pix):
        raise ValueError(f"points_in_world has {len(pts)} rows but uv {len(pix)}; give one each")
    if len(pts) < MIN_POINTS:
        return PoseFailure(reason=f"too few points: {len(pts)} given, at least {MIN_POINTS} needed")
    if collinear(pts):
        return PoseFailure(reason="degenerate geometry: the 3D points lie on one line")
    if collinear(pix):
        return PoseFailure(reason="degenerate geometry: the image points lie on one line")
    k, dist = intrinsics.matrix, intrinsics.dist_coeffs
    ok, rvec, tvec, found = cv2.solvePnPRansac(
        pts,
        pix,
        k,
        dist,
        iterationsCount=p.ransac_iterations,
        reprojectionError=p.ransac_threshold_px,
        confidence=p.ransac_confidence,
        flags=cv2.SOLVEPNP_AP3P if len(pts) > MIN_POINTS else cv2.SOLVEPNP_SQPNP,
    )
    if not ok or found is None or len(found) < MIN_POINTS:
        return PoseFailure(reason="no pose fits at least 4 of the points (no RANSAC consensus)")
    inliers = np.zeros(len(pts), dtype=bool)
    inliers[found.reshape(-1)] = True
    # A global solution on the consensus before the local refinement: the RANSAC pose comes from
    # a minimal sample and can sit in the wrong basin when the points are nearly planar.
    ok, rvec, tvec = cv2.solvePnP(pts[inliers], pix[inliers], k, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return PoseFailure(reason="PnP failed on the RANSAC inliers (degenerate geometry)")
    for _ in range(p.refine_rounds):
        rvec, tvec = cv2.solvePnPRefineLM(pts[inliers], pix[inliers], k, dist, rvec, tvec)
        err, front = point_residuals_px(rvec, tvec, pts, pix, intrinsics)
        again = (err < p.ransac_threshold_px) & front
        if again.sum() < MIN_POINTS:
            return PoseFailure(reason="fewer than 4 points fit the refined pose")
        if np.array_equal(again, inliers):
            break
        inliers = again
    rot, _ = cv2.Rodrigues(rvec)
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = rot.T
    world_from_cam[:3, 3] = -rot.T @ tvec.reshape(3)
    err, _ = point_residuals_px(rvec, tvec, pts, pix, intrinsics)
    return CameraPose.from_transform(
        world_from_cam,
        reprojection_rms_px=rms(err[inliers]),
        inlier_mask=inliers,
        method="points",
    )

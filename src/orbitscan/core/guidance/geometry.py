"""The camera's view of the ground: what is known at a frame, and marker centres cast onto the
plane of marker centres in the *heading frame* (origin on the ground below the camera, x forward
along the horizontal projection of the optical axis, y left)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera

__all__ = ["ViewGeometry", "as_marker_uv", "ground_points", "moved_points"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ViewGeometry:
    """What is known about the camera when a frame is analysed.

    ``height_m`` is the camera centre above the ground plane; marker centres lie at
    ``marker_radius_m`` above it (balls resting on the ground). ``gimbal_pitch`` < 0 looks down.
    """

    intrinsics: CameraIntrinsics
    height_m: float
    gimbal_pitch: float
    marker_radius_m: float = 0.0

    def __post_init__(self) -> None:
        if not self.height_m > self.marker_radius_m:
            raise ValueError(
                f"height_m must exceed marker_radius_m ({self.marker_radius_m}), got {self.height_m}"
            )
        if not -math.pi / 2 <= self.gimbal_pitch < 0.0:
            raise ValueError(
                f"gimbal_pitch must be in [-pi/2, 0) rad (looking down), got {self.gimbal_pitch}"
            )


def as_marker_uv(uv: ArrayLike) -> NDArray[np.float64]:
    """Marker centres as an (N, 2) float array of pixels; (0, 2) when there are none."""
    arr = np.asarray(uv, dtype=float)
    if arr.size == 0:
        return np.empty((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"marker centres must have shape (N, 2) pixels, got {arr.shape}")
    return arr


def ground_points(markers_uv: ArrayLike, geometry: ViewGeometry) -> NDArray[np.float64]:
    """Cast marker centres onto the plane of marker centres, in the heading frame.

    Parameters
    ----------
    markers_uv : (N, 2) array, pixels
    geometry : ViewGeometry

    Returns
    -------
    (N, 2) array, metres
        x forward, y left of the point below the camera; rows whose ray does not reach the
        plane (at or above the horizon) are NaN.
    """
    uv = as_marker_uv(markers_uv)
    if len(uv) == 0:
        return np.empty((0, 2))
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    rays = geometry.intrinsics.ray(uv) @ pose[:3, :3].T
    dz = geometry.marker_radius_m - geometry.height_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = dz / rays[:, 2]
    pts = rays[:, :2] * t[:, None]
    pts[~(rays[:, 2] < -1e-6)] = np.nan
    return pts


def moved_points(
    p: NDArray[np.float64], motion: tuple[float, float, float] | None
) -> NDArray[np.float64]:
    """Ground points of the heading frame seen from the pose after ``motion`` (forward m, left m,
    yaw rad counter-clockwise; see :func:`orbitscan.core.guidance.trajectory.estimate_trajectory`):
    shifted by the displacement, then turned by minus the yaw."""
    if motion is None:
        return p
    dx, dy, dyaw = motion
    c, s = math.cos(dyaw), math.sin(dyaw)
    q = p - np.array([dx, dy])
    return np.c_[c * q[:, 0] + s * q[:, 1], -s * q[:, 0] + c * q[:, 1]]

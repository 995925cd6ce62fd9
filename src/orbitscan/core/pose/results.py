"""What the pose estimators return: a camera pose, a relative pose, or a falsy failure."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.pose.attitude import (
    camera_attitude_deg,
    relative_attitude_deg,
    rotation_angle_deg,
)

__all__ = ["CameraPose", "PoseFailure", "RelativePose"]


@dataclass(frozen=True, kw_only=True, slots=True)
class PoseFailure:
    """A pose that could not be estimated; falsy, carries the reason (too few points, degenerate
    geometry, no consensus).

    >>> bool(PoseFailure(reason="too few points: 3 given, 4 needed"))
    False
    """

    reason: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraPose:
    """The absolute pose of a camera from known world points or lines.

    ``world_from_camera`` is 4x4, camera = OpenCV optical frame, world = ENU metres.
    ``heading_deg`` is the compass heading of the optical axis (clockwise from north, [0, 360)),
    ``pitch_deg`` its elevation (0 horizontal, -90 nadir), ``roll_deg`` the rotation about it
    (right side down positive): the drone conventions of ``core/frames.py::world_from_camera``.
    ``height_m`` is the z of the camera centre. ``reprojection_rms_px`` is over the inliers: the
    point-to-point distance for points, the distance of the measured image points to the image
    of their world line for lines. ``inlier_mask`` marks the correspondences used (N,).
    """

    world_from_camera: NDArray[np.float64]
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    height_m: float
    reprojection_rms_px: float
    inliers: int
    inlier_mask: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    method: str = "points"

    def __bool__(self) -> bool:
        return True

    @property
    def position_in_world(self) -> NDArray[np.float64]:
        """The camera centre (m, ENU)."""
        return np.asarray(self.world_from_camera[:3, 3], dtype=float).copy()

    @classmethod
    def from_transform(
        cls,
        world_from_camera: NDArray[np.float64],
        *,
        reprojection_rms_px: float,
        inlier_mask: NDArray[np.bool_],
        method: str,
    ) -> CameraPose:
        """The pose with its attitude and height read from ``world_from_camera``.

        >>> from orbitscan.core.frames import world_from_camera
        >>> import math
        >>> p = CameraPose.from_transform(world_from_camera([0, 0, 30], math.pi / 2, -math.pi / 4),
        ...     reprojection_rms_px=0.3, inlier_mask=np.ones(5, bool), method="points")
        >>> round(p.heading_deg, 6), round(p.pitch_deg, 6), p.height_m, p.inliers
        (0.0, -45.0, 30.0, 5)
        """
        t = np.asarray(world_from_camera, dtype=float).copy()
        heading, pitch, roll = camera_attitude_deg(t[:3, :3])
        mask = np.asarray(inlier_mask, dtype=bool).copy()
        return cls(
            world_from_camera=t,
            heading_deg=heading,
            pitch_deg=pitch,
            roll_deg=roll,
            height_m=float(t[2, 3]),
            reprojection_rms_px=float(reprojection_rms_px),
            inliers=int(mask.sum()),
            inlier_mask=mask,
            method=method,
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class RelativePose:
    """The pose of camera B relative to camera A from two images (translation up to scale).

    ``a_from_b`` is 4x4 in the optical frames with a unit translation: B's centre in A's frame is
    ``translation_dir``. ``rotation_deg`` is the angle of the relative rotation; ``heading_deg``,
    ``pitch_deg`` and ``roll_deg`` are B's attitude as seen from A (heading right of A's optical
    axis positive, pitch up positive, roll right side down positive; the drone conventions with A
    taken as a level camera facing north): the relative shooting angle. ``epipolar_rms_px`` is
    the Sampson error of the inliers, ``parallax_deg`` the median angle between the two rays of
    an inlier.
    """

    a_from_b: NDArray[np.float64]
    rotation_deg: float
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    translation_dir: NDArray[np.float64]
    inliers: int
    matches: int
    epipolar_rms_px: float
    parallax_deg: float
    inlier_mask: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __bool__(self) -> bool:
        return True

    @classmethod
    def from_b_from_a(
        cls,
        rotation_b_from_a: NDArray[np.float64],
        translation_b_from_a: NDArray[np.float64],
        *,
        inlier_mask: NDArray[np.bool_],
        epipolar_rms_px: float,
        parallax_deg: float,
    ) -> RelativePose:
        """Build from OpenCV's (R, t) with ``x_b = R x_a + t`` (recoverPose's output).

        >>> r = RelativePose.from_b_from_a(np.eye(3), np.array([-1.0, 0, 0]),
        ...     inlier_mask=np.ones(9, bool), epipolar_rms_px=0.2, parallax_deg=3.0)
        >>> r.translation_dir.tolist(), r.rotation_deg, r.inliers
        ([1.0, 0.0, 0.0], 0.0, 9)
        """
        r_ba = np.asarray(rotation_b_from_a, dtype=float).reshape(3, 3)
        t_ba = np.asarray(translation_b_from_a, dtype=float).reshape(3)
        r_ab = r_ba.T
        centre_b_in_a = -r_ab @ t_ba
        direction = centre_b_in_a / np.linalg.norm(centre_b_in_a)
        a_from_b = np.eye(4)
        a_from_b[:3, :3] = r_ab
        a_from_b[:3, 3] = direction
        heading, pitch, roll = relative_attitude_deg(r_ab)
        mask = np.asarray(inlier_mask, dtype=bool).copy()
        return cls(
            a_from_b=a_from_b,
            rotation_deg=rotation_angle_deg(r_ab),
            heading_deg=heading,
            pitch_deg=pitch,
            roll_deg=roll,
            translation_dir=direction,
            inliers=int(mask.sum()),
            matches=len(mask),
            epipolar_rms_px=float(epipolar_rms_px),
            parallax_deg=float(parallax_deg),
            inlier_mask=mask,
        )

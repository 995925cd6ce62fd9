"""Camera pose from images (seed 003 §4.2, §5, §6.2): absolute pose from known world points
(OpenCV PnP in RANSAC, refined) or known world lines (the seed's orthogonal iteration on the
coplanarity error), and the relative pose of two images from matched SIFT features (RANSAC
essential matrix, cheirality, the seed's iterative refinement).

Modules: ``points`` (:func:`estimate_pose_from_points`), ``lines`` (:func:`estimate_pose_from_lines`)
with its geometry in ``line_geometry``, ``relative`` (:func:`estimate_relative_pose`), ``results``
(:class:`CameraPose`, :class:`RelativePose`, the falsy :class:`PoseFailure`), ``attitude``
(heading, pitch and roll of a rotation in the drone conventions of ``core/frames.py``) and
``checks``. The modules import each other directly; this package re-exports their public names.
"""

from orbitscan.core.pose.attitude import (
    camera_attitude_deg,
    relative_attitude_deg,
    rotation_angle_deg,
)
from orbitscan.core.pose.lines import MIN_LINES, LinePoseParams, estimate_pose_from_lines
from orbitscan.core.pose.points import MIN_POINTS, PointPoseParams, estimate_pose_from_points
from orbitscan.core.pose.relative import (
    RelativePoseParams,
    estimate_relative_pose,
    intrinsics_for_image,
    match_features,
    relative_pose_from_matches,
)
from orbitscan.core.pose.results import CameraPose, PoseFailure, RelativePose

__all__ = [
    "MIN_LINES",
    "MIN_POINTS",
    "CameraPose",
    "LinePoseParams",
    "PointPoseParams",
    "PoseFailure",
    "RelativePose",
    "RelativePoseParams",
    "camera_attitude_deg",
    "estimate_pose_from_lines",
    "estimate_pose_from_points",
    "estimate_relative_pose",
    "intrinsics_for_image",
    "match_features",
    "relative_attitude_deg",
    "relative_pose_from_matches",
    "rotation_angle_deg",
]

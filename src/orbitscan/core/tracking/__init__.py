"""Moving-target tracking (seed 003 §6): route kinematics, detection results and the detector
interface, the ground-plane CTRV filter, trajectory segmentation by turning angle (eq. 6-1),
the gimbal law and the drone's follow modes. Pure: arrays and parameters in, values out."""

from orbitscan.core.tracking.detection import (
    ColourDetectorParams,
    ColourTargetDetector,
    DetectionFailure,
    DetectionHint,
    TargetDetection,
    TargetDetector,
)
from orbitscan.core.tracking.filter import (
    FilterParams,
    TargetEstimate,
    init_filter,
    predict_filter,
    predict_target,
    update_filter,
)
from orbitscan.core.tracking.follow import FollowParams, follow_velocity
from orbitscan.core.tracking.geometry import (
    CentreErrorStats,
    centre_error_stats,
    ground_point_from_pixel,
)
from orbitscan.core.tracking.gimbal import (
    GimbalCommand,
    GimbalLawParams,
    GimbalLawState,
    aim_angles,
    step_gimbal_law,
)
from orbitscan.core.tracking.route import Arc, DriveRoute, Straight, TargetState, route_state
from orbitscan.core.tracking.segmentation import (
    SegmentationParams,
    TrackSegment,
    latest_motion,
    segment_track,
    turning_angles,
)

__all__ = [
    "Arc",
    "CentreErrorStats",
    "ColourDetectorParams",
    "ColourTargetDetector",
    "DetectionFailure",
    "DetectionHint",
    "DriveRoute",
    "FilterParams",
    "FollowParams",
    "GimbalCommand",
    "GimbalLawParams",
    "GimbalLawState",
    "SegmentationParams",
    "Straight",
    "TargetDetection",
    "TargetDetector",
    "TargetEstimate",
    "TargetState",
    "TrackSegment",
    "aim_angles",
    "centre_error_stats",
    "follow_velocity",
    "ground_point_from_pixel",
    "init_filter",
    "latest_motion",
    "predict_filter",
    "predict_target",
    "route_state",
    "segment_track",
    "step_gimbal_law",
    "turning_angles",
    "update_filter",
]

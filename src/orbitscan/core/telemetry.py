"""What a vehicle reports: its state, video frames and photos, and what only a simulator knows.

These are plain values exchanged by every layer above core (the vehicles, the simulator, the dataset
writer, the runner). Images are ``uint8`` arrays of shape (H, W, 3) in **RGB** order (as MuJoCo
renders and as JPEG files hold them); convert at the edge when calling OpenCV functions that
assume BGR.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = ["Frame", "GroundTruth", "Photo", "Telemetry"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Telemetry:
    """Vehicle state at time ``t_s`` (vehicle clock, seconds since the backend started).

    Positions in the local ENU world frame (metres); ``yaw`` ENU radians; ``pitch``/``roll`` of
    the body (rad); gimbal angles in radians (pitch < 0 looks down).
    """

    t_s: float
    position_in_world: NDArray[np.float64]
    velocity_in_world: NDArray[np.float64]
    yaw: float
    pitch: float = 0.0
    roll: float = 0.0
    yaw_rate: float = 0.0
    gimbal_pitch: float = 0.0
    gimbal_yaw: float = 0.0
    height_agl_m: float = 0.0
    battery_frac: float = 1.0
    armed: bool = False
    in_air: bool = False
    wind_in_world: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True, kw_only=True, slots=True)
class GroundTruth:
    """What only a simulator knows about an image."""

    world_from_camera: NDArray[np.float64]
    markers_uv: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 2)))
    markers_visible: NDArray[np.bool_] = field(default_factory=lambda: np.empty(0, dtype=bool))
    markers_in_world: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 3)))
    object_visible_frac: float = float("nan")
    # A moving target (only when the world has one): its centre (3,) in the world, projected
    # centre (2,) in pixels, whether that centre is in frame and not hidden, and its image
    # velocity (2,) in px/s during the exposure (relative motion of target and camera).
    target_in_world: NDArray[np.float64] | None = None
    target_uv: NDArray[np.float64] | None = None
    target_visible: bool = False
    target_image_velocity_px_s: NDArray[np.float64] | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class Frame:
    """One live-video frame."""

    image: NDArray[np.uint8]
    t_s: float
    intrinsics: CameraIntrinsics
    telemetry: Telemetry
    truth: GroundTruth | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class Photo:
    """One full-resolution still with the telemetry at the moment of exposure."""

    image: NDArray[np.uint8]
    t_s: float
    intrinsics: CameraIntrinsics
    telemetry: Telemetry
    exposure_s: float
    truth: GroundTruth | None = None
    jpeg: bytes | None = None

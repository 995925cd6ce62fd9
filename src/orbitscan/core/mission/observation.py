"""What the runner knows at one analysed frame: the mission's only input besides its state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = ["Observation"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Observation:
    """What the runner knows at one analysed frame (vehicle clock ``t_s``)."""

    t_s: float
    markers_uv: NDArray[np.float64]
    intrinsics: CameraIntrinsics
    height_m: float
    gimbal_pitch: float
    yaw: float
    battery_frac: float = 1.0
    wind_m_s: float = 0.0
    abort: bool = False
    # how the vehicle moved between the frame and t_s by its own odometry (metres forward and
    # left in the frame's heading frame, yaw rad counter-clockwise); None = unknown or nil
    motion: tuple[float, float, float] | None = None
    # the vehicle's own position estimate at the frame (east, north m, world; its bias
    # included): where the marker map casts the frame's balls from; None = unknown
    position_m: tuple[float, float] | None = None
    # the vehicle's predicted motion from the frame to the instant the commands of this step
    # act (same frame and units as ``motion``; core/mission/latency.py), given over a link whose
    # frames and commands are late (MAVLink); when set, the frame's estimate is moved by it in
    # place of ``motion``. None = no lead (in-process: the commands act at the frame)
    lead: tuple[float, float, float] | None = None
    # the vehicle's position integrated from its reported velocity since the flight's first
    # frame, started at its position estimate there (east, north m, world): free of the
    # estimate's wandering bias, drifting only by the velocity's noise (upper levels fly on it,
    # odometry_orbit.py); None = unknown
    odometry_m: tuple[float, float] | None = None

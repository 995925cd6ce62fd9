"""What one tracking run is asked to do: scene, route, drone mode, camera stream, outputs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from orbitscan.core.tracking.detection import ColourDetectorParams
from orbitscan.core.tracking.exposure import ShutterParams
from orbitscan.core.tracking.filter import FilterParams
from orbitscan.core.tracking.follow import FollowParams
from orbitscan.core.tracking.gimbal import GimbalLawParams
from orbitscan.core.tracking.segmentation import SegmentationParams

__all__ = ["TrackConfig", "TrackRunnerParams"]


@dataclass(frozen=True, kw_only=True, slots=True)
class TrackRunnerParams:
    """The runner's timing and safety numbers."""

    latency_s: float = 0.1  # frame age plus the command's delay: predicted over
    photo_interval_s: float = 2.0  # the Phantom 4's minimum still interval
    lost_hold_s: float = 0.5  # no detection this long: hold position, search along the prediction
    search_s: float = 4.0  # follow the prediction with the camera this long, then sweep
    give_up_s: float = 12.0  # lost this long: end the run (hold, land, report)
    acquire_timeout_s: float = 20.0  # finding the target at the start
    sweep_rate: float = math.radians(30.0)  # body yaw rate of the search sweep
    stopped_speed_m_s: float = 0.5  # the target counts as stopped under this ...
    stopped_s: float = 5.0  # ... for this long after having driven: the run ends
    moving_speed_m_s: float = 2.0  # it has driven once the settled filter saw this speed
    settled_updates: int = 15  # measurements before the filter's speed is trusted
    pixel_std: float = 2.0  # detection centre noise (px) for the filter
    history_s: float = 3.0  # filtered track kept for the segmentation
    # Tracking frames count from the first detection this close to the centre (x image width):
    # the swing from the sweep onto the target is acquisition, not tracking.
    lock_radius_frac: float = 0.03
    velocity_deadband_m_s: float = 0.5  # a new velocity setpoint only past this change ...
    yaw_rate_deadband: float = math.radians(3.0)  # ... or this yaw-rate change ...
    resend_s: float = 1.0  # ... or after this long
    # A photo is taken when due and the expected blur of the target (filter + telemetry) is
    # under photo_blur_px, with the body's yaw rate steady (changed by less than this since
    # the last frame): in a yaw transient the measured rate says little about the exposure.
    photo_blur_px: float = 0.5
    steady_yaw_rate: float = math.radians(2.0)
    # ... and its velocity steady (m/s^2 between frames): the simulated body shakes its yaw
    # while it accelerates, which the telemetry's yaw rate does not show in time
    steady_accel: float = 1.0
    init_baseline_s: float = 0.5  # the filter starts from two detections this far apart
    restart_baseline_s: float = 0.25  # a restart after refused detections: this far apart
    max_rejects: int = 4  # this many gated detections in a row restart the filter
    sweep_pitches_deg: tuple[float, float] = (-65.0, -35.0)  # alternate sweep revolutions

    def __post_init__(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            v = getattr(self, name)
            if name == "sweep_pitches_deg":
                if not all(-90 <= x <= 0 for x in v):
                    raise ValueError(f"sweep_pitches_deg must be in [-90, 0], got {v}")
                continue
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")


@dataclass(frozen=True, kw_only=True)
class TrackConfig:
    """One ``orbitscan track`` run."""

    scene: str | None = None  # scene file or shipped name (default scene)
    route: str = "block"  # route file or shipped name
    out: str = "runs/track"
    seed: int = 0
    video_size: tuple[int, int] = (640, 480)
    still_size: tuple[int, int] | None = (1600, 1200)
    video_fps: float = 15.0
    max_duration_s: float = 300.0
    # simulator: the car departs this long after the drone should have reached the height
    # (time to find it first)
    depart_after_s: float = 20.0
    follow: FollowParams = field(default_factory=FollowParams)
    gimbal: GimbalLawParams = field(default_factory=GimbalLawParams)
    filter: FilterParams = field(default_factory=FilterParams)
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    detector: ColourDetectorParams = field(default_factory=ColourDetectorParams)
    runner: TrackRunnerParams = field(default_factory=TrackRunnerParams)
    shutter: ShutterParams = field(default_factory=ShutterParams)  # the stills' exposure
    target_size_m: tuple[float, float, float] = (4.5, 1.8, 1.5)  # length, width, height

    def __post_init__(self) -> None:
        w, h = self.video_size
        if not (64 <= w <= 4000 and 48 <= h <= 3000):
            raise ValueError(f"video_size must be within 64x48 .. 4000x3000, got {w}x{h}")
        if self.still_size is not None:
            sw, sh = self.still_size
            if not (64 <= sw <= 8000 and 48 <= sh <= 6000):
                raise ValueError(f"still_size must be within 64x48 .. 8000x6000, got {sw}x{sh}")
        if not 1 <= self.video_fps <= 60:
            raise ValueError(f"video_fps must be in [1, 60], got {self.video_fps}")
        if not 0 <= self.depart_after_s <= 600:
            raise ValueError(f"depart_after_s must be in [0, 600] s, got {self.depart_after_s}")
        if not 5 <= self.max_duration_s <= 3600:
            raise ValueError(f"max_duration_s must be in [5, 3600] s, got {self.max_duration_s}")

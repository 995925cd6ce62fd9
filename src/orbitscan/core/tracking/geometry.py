"""From a detection in the image to the target on the ground, and the figures of a track."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = [
    "CentreErrorStats",
    "centre_error_stats",
    "expected_target_area_px",
    "ground_point_from_pixel",
    "image_angles",
    "measurement_std_m",
    "predicted_blur_px",
    "target_image_speeds_px_s",
]


def ground_point_from_pixel(
    uv: ArrayLike, k: CameraIntrinsics, world_from_camera: NDArray[np.float64], plane_z_m: float
) -> NDArray[np.float64] | None:
    """Where the ray through pixel ``uv`` meets the horizontal plane z = ``plane_z_m``: (2,)
    ground point (m, ENU), or None if the ray does not go down to it.

    >>> from orbitscan.core.frames import world_from_camera
    >>> k = CameraIntrinsics(fx=100.0, fy=100.0, cx=50.0, cy=50.0, width_px=101, height_px=101)
    >>> t = world_from_camera([0.0, 0.0, 10.0], 0.0, -math.pi / 4)
    >>> np.round(ground_point_from_pixel([50.0, 50.0], k, t, 0.0), 6).tolist()
    [10.0, 0.0]
    """
    ray = world_from_camera[:3, :3] @ k.ray(uv)[0]
    origin = world_from_camera[:3, 3]
    if ray[2] > -1e-6:
        return None
    s = (plane_z_m - origin[2]) / ray[2]
    if s <= 0:
        return None
    return (origin + s * ray)[:2]


def image_angles(uv: ArrayLike, k: CameraIntrinsics) -> tuple[float, float]:
    """Angles (rad) of pixel ``uv`` off the optical axis: right, down."""
    u, v = np.asarray(uv, float).reshape(2)
    return math.atan2(u - k.cx, k.fx), math.atan2(v - k.cy, k.fy)


def measurement_std_m(
    range_m: float, pixel_std: float, k: CameraIntrinsics, grazing: float
) -> float:
    """Ground position noise (m) of a detection ``pixel_std`` px off at ``range_m``, on a ray
    meeting the ground at ``grazing`` rad (the along-ray spread grows as 1 / sin(grazing))."""
    return range_m * pixel_std / k.fx / max(math.sin(abs(grazing)), 0.15)


def expected_target_area_px(
    range_m: float,
    k: CameraIntrinsics,
    length_m: float,
    width_m: float,
    height_m: float,
    depression: float,
) -> float:
    """Rough image area (px) of a car seen at ``range_m`` from ``depression`` rad above the
    horizon: its top seen at sin(depression), its side at cos(depression), mean orientation."""
    top = length_m * width_m * math.sin(abs(depression))
    side = 0.5 * (length_m + width_m) * height_m * math.cos(depression) * 0.64
    return (top + side) * (k.fx * k.fy) / max(range_m, 1e-3) ** 2


@dataclass(frozen=True, kw_only=True, slots=True)
class CentreErrorStats:
    """The target's distance from the image centre over a run, in % of the image width."""

    frames: int
    in_view_frac: float
    rms_pct_width: float
    p95_pct_width: float
    max_pct_width: float


def centre_error_stats(uv: ArrayLike, in_view: ArrayLike, k: CameraIntrinsics) -> CentreErrorStats:
    """Statistics of the target's image position (N, 2) over N frames; frames out of view
    count towards ``in_view_frac`` only (their error is undefined).

    >>> k = CameraIntrinsics(fx=100.0, fy=100.0, cx=49.5, cy=49.5, width_px=100, height_px=100)
    >>> s = centre_error_stats([[49.5, 49.5], [52.5, 53.5]], [True, True], k)
    >>> s.frames, s.in_view_frac, round(s.max_pct_width, 3)
    (2, 1.0, 5.0)
    """
    p = np.asarray(uv, float).reshape(-1, 2)
    seen = np.asarray(in_view, bool).reshape(-1) & np.all(np.isfinite(p), axis=1)
    n = len(p)
    if n == 0 or not seen.any():
        nan = float("nan")
        return CentreErrorStats(
            frames=n,
            in_view_frac=0.0 if n else nan,
            rms_pct_width=nan,
            p95_pct_width=nan,
            max_pct_width=nan,
        )
    err = np.hypot(p[seen, 0] - k.cx, p[seen, 1] - k.cy) / k.width_px * 100.0
    return CentreErrorStats(
        frames=n,
        in_view_frac=float(np.mean(seen)),
        rms_pct_width=float(np.sqrt(np.mean(err**2))),
        p95_pct_width=float(np.percentile(err, 95)),
        max_pct_width=float(np.max(err)),
    )


def predicted_blur_px(
    camera_in_world: NDArray[np.float64],
    camera_velocity_in_world: NDArray[np.float64],
    camera_yaw_rate: float,
    target_in_world: NDArray[np.float64],
    target_velocity_in_world: NDArray[np.float64],
    fx_px: float,
    exposure_s: float,
    *,
    camera_pitch_rate: float = 0.0,
) -> float:
    """The target's motion blur (px) expected in an exposure now, from the estimated motions:
    the rates of its bearing and depression seen from the camera less the camera's own yaw
    rate (a yaw turns the image of a point seen ``depression`` below the horizon by
    ``cos(depression)`` of the rate) and pitch rate (rad/s, up +), times the focal length (px)
    and the exposure (s).

    >>> round(predicted_blur_px(np.array([0.0, 0.0, 30.0]), np.zeros(3), 0.0,
    ...       np.array([30.0, 0.0, 0.0]), np.array([0.0, 10.0, 0.0]), 2340.0, 0.002), 3)
    1.103
    """
    residual, _ = target_image_speeds_px_s(
        camera_in_world,
        camera_velocity_in_world,
        target_in_world,
        target_velocity_in_world,
        fx_px,
        camera_yaw_rate=camera_yaw_rate,
        camera_pitch_rate=camera_pitch_rate,
    )
    return residual * exposure_s


def target_image_speeds_px_s(
    camera_in_world: NDArray[np.float64],
    camera_velocity_in_world: NDArray[np.float64],
    target_in_world: NDArray[np.float64],
    target_velocity_in_world: NDArray[np.float64],
    fx_px: float,
    *,
    camera_yaw_rate: float,
    camera_pitch_rate: float = 0.0,
) -> tuple[float, float]:
    """The target's image speed (px/s) that the camera's rotation (world yaw rate, pitch rate;
    rad/s) leaves, and the one a camera that does not turn would see (NaN, NaN over it).

    >>> res, still = target_image_speeds_px_s(np.array([0.0, 0.0, 30.0]), np.zeros(3),
    ...     np.array([30.0, 0.0, 0.0]), np.array([0.0, 10.0, 0.0]), 2340.0,
    ...     camera_yaw_rate=10.0 / 30.0)
    >>> round(res, 6), round(still, 1)
    (0.0, 551.5)
    """
    d = np.asarray(target_in_world, float) - np.asarray(camera_in_world, float)
    rel = np.zeros(3)
    rel[:2] = np.asarray(target_velocity_in_world, float)[:2]
    rel -= np.asarray(camera_velocity_in_world, float)[:3]
    ground2 = float(d[0] ** 2 + d[1] ** 2)
    if ground2 < 1e-6:
        return math.nan, math.nan
    ground = math.sqrt(ground2)
    bearing_rate = float(d[0] * rel[1] - d[1] * rel[0]) / ground2
    dep = math.atan2(-d[2], ground)
    ground_rate = float(d[0] * rel[0] + d[1] * rel[1]) / ground
    r2 = ground2 + float(d[2]) ** 2
    dep_rate = (float(d[2]) * ground_rate - ground * float(rel[2])) / r2
    horiz = (bearing_rate - camera_yaw_rate) * math.cos(dep)
    residual = math.hypot(horiz, dep_rate + camera_pitch_rate) * fx_px
    still = math.hypot(bearing_rate * math.cos(dep), dep_rate) * fx_px
    return residual, still

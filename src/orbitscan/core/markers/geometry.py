"""Expected marker radius per image row from the camera's height, pitch and lens."""

from __future__ import annotations

import math

import numpy as np

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.markers.params import RadiusLimits, check_range


def radius_limits_from_geometry(
    intrinsics: CameraIntrinsics,
    *,
    height_m: float,
    gimbal_pitch: float,
    ball_radius_m: float,
    tolerance: float = 0.35,
    height_tolerance_m: float = 0.0,
    n_rows: int = 33,
) -> RadiusLimits:
    """Expected image radius of a ball on flat ground, per image row, widened to bounds.

    The camera is ``height_m`` above the ground, its gimbal pitched by ``gimbal_pitch`` (rad,
    negative looks down) and level in roll. For each row the ray through the row (at the left
    edge, centre and right edge) is intersected with the plane of ball centres; the ball's
    apparent radius there is ``f * R / sqrt(d^2 - R^2)`` stretched by the off-axis angle. Bounds are
    the smallest/largest of these times ``1 -/+ tolerance`` (and the height uncertainty). Rows
    that see no ground get (0, 0), so nothing is detected there.

    >>> cam = CameraIntrinsics.from_sensor(sensor_width_mm=6.17, sensor_height_mm=4.55,
    ...     focal_mm=3.61, width_px=4000, height_px=3000)
    >>> lim = radius_limits_from_geometry(cam, height_m=10.0, gimbal_pitch=-math.pi / 2,
    ...     ball_radius_m=0.1)
    >>> lo, hi = lim.bounds(1500.0)
    >>> bool(lo < 23.5 < hi)
    True
    """
    check_range("height_m", height_m, 1e-3, 1e5)
    check_range("ball_radius_m", ball_radius_m, 1e-4, 100.0)
    check_range("gimbal_pitch", gimbal_pitch, -math.pi / 2 - 1e-9, math.pi / 2)
    check_range("tolerance", tolerance, 0.0, 0.95)
    check_range("height_tolerance_m", height_tolerance_m, 0.0, 1e5)
    if height_m - height_tolerance_m <= ball_radius_m:
        raise ValueError("height_m - height_tolerance_m must exceed ball_radius_m")
    rows = np.linspace(0.0, intrinsics.height_px - 1.0, n_rows)
    cols = np.array([0.0, intrinsics.cx, intrinsics.width_px - 1.0])
    uu, vv = np.meshgrid(cols, rows)
    rays = intrinsics.ray(np.c_[uu.ravel(), vv.ravel()])  # optical frame unit rays
    f = 0.5 * (intrinsics.fx + intrinsics.fy)
    sp, cp = math.sin(gimbal_pitch), math.cos(gimbal_pitch)
    up = -cp * rays[:, 1] + sp * rays[:, 2]  # up component of each ray
    lo_all = np.zeros(len(rays))
    hi_all = np.zeros(len(rays))
    for dh, sink in ((-height_tolerance_m, hi_all), (height_tolerance_m, lo_all)):
        h = height_m + dh - ball_radius_m
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(up < -1e-6, h / -up, np.nan)
        d = t  # rays are unit vectors
        cos_off = rays[:, 2]
        ang = np.arcsin(np.clip(ball_radius_m / np.maximum(d, ball_radius_m * 1.0001), 0, 1))
        r_minor = f * np.tan(ang) / np.maximum(cos_off, 1e-6)
        r_major = r_minor / np.maximum(cos_off, 1e-6)
        sink[:] = r_major if sink is hi_all else r_minor
    e_lo = np.nan_to_num(lo_all.reshape(n_rows, 3), nan=np.inf).min(axis=1)
    e_hi = np.nan_to_num(hi_all.reshape(n_rows, 3), nan=-np.inf).max(axis=1)
    none = ~np.isfinite(e_lo) | ~np.isfinite(e_hi)
    e_lo[none] = 0.0
    e_hi[none] = 0.0
    return RadiusLimits(
        v_px=tuple(float(r) for r in rows),
        min_radius_px=tuple(float(x) for x in e_lo * (1.0 - tolerance)),
        max_radius_px=tuple(float(x) for x in e_hi * (1.0 + tolerance)),
        expected_px=(tuple(float(x) for x in e_lo), tuple(float(x) for x in e_hi)),
    )


# ------------------------------------------------------------------------------------------------

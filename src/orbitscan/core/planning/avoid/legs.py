"""Speed, height and gimbal pitch per leg of an obstacle-clearing route (seed 003 task 4)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from orbitscan.core.camera import CameraSpec
from orbitscan.core.photogrammetry import distance_from_gsd, gsd_from_distance, max_speed_for_blur
from orbitscan.core.planning.route import Route, Waypoint

__all__ = ["LegSetting", "PhotoLimits", "apply_leg_settings", "plan_leg_settings"]


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotoLimits:
    """Photo quality limits for a route: largest ground sample distance and motion blur."""

    max_gsd_m: float = 0.03  # 3 cm/px
    max_blur_px: float = 1.0
    gimbal_pitch_rad: float = -math.pi / 2  # nadir: best GSD at a given height

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) and v > 0 for v in (self.max_gsd_m, self.max_blur_px)):
            raise ValueError(
                f"max_gsd_m and max_blur_px must be finite numbers > 0, got {self.max_gsd_m}, "
                f"{self.max_blur_px}"
            )
        if not -math.pi / 2 <= self.gimbal_pitch_rad < 0:
            raise ValueError("gimbal_pitch_rad must be in [-pi/2, 0) (negative looks down)")


@dataclass(frozen=True, kw_only=True, slots=True)
class LegSetting:
    """Flight settings for one leg of a route."""

    index: int
    length_m: float
    height_m: float  # above ground at the start of the leg
    max_height_for_gsd_m: float
    speed_m_s: float
    gimbal_pitch_rad: float
    gsd_m: float
    blur_px: float
    ok: bool
    note: str


def plan_leg_settings(
    route: Route,
    camera: CameraSpec,
    limits: PhotoLimits | None = None,
    *,
    max_speed_m_s: float | None = None,
) -> tuple[LegSetting, ...]:
    """Speed, height and gimbal pitch per leg that keep GSD and blur limits while flying the
    obstacle-clearing route.

    Uses :mod:`orbitscan.core.photogrammetry` (GSD = D * sensor_w / (image_w * f), blur
    v = blur_px * GSD / t_exp) with the slant distance D = h / sin(|pitch|) to flat ground, h the
    lower end of the leg. The height is the route's (set by obstacle clearance and the altitude
    band; a leg above the GSD height limit is flagged, not hidden); the speed is the lowest of the
    route's corner speed, the blur limit and the drone's maximum. The camera shutter time is the
    exposure.
    """
    limits = limits or PhotoLimits()
    vmax = max_speed_m_s if max_speed_m_s is not None else camera.max_speed_m_s
    intr = camera.intrinsics
    sin_p = abs(math.sin(limits.gimbal_pitch_rad))
    h_max = distance_from_gsd(intr, limits.max_gsd_m) * sin_p
    out = []
    pos = route.positions
    for i in range(len(pos) - 1):
        a, b = pos[i], pos[i + 1]
        length = float(np.linalg.norm(b - a))
        h = float(max(min(a[2], b[2]), 1e-3))
        gsd = gsd_from_distance(intr, h / sin_p)
        v_blur = max_speed_for_blur(gsd, camera.shutter_s, limits.max_blur_px)
        v_route = route.waypoints[i].speed_m_s or vmax
        v = min(v_blur, v_route, vmax)
        blur = v * camera.shutter_s / gsd
        ok = gsd <= limits.max_gsd_m * (1 + 1e-9)
        note = (
            "ok"
            if ok
            else (
                f"GSD {gsd * 100:.2f} cm/px > {limits.max_gsd_m * 100:.2f} cm/px: the route "
                f"flies at {h:.1f} m, above the {h_max:.1f} m the GSD limit allows"
            )
        )
        out.append(
            LegSetting(
                index=i,
                length_m=length,
                height_m=h,
                max_height_for_gsd_m=h_max,
                speed_m_s=v,
                gimbal_pitch_rad=limits.gimbal_pitch_rad,
                gsd_m=gsd,
                blur_px=blur,
                ok=ok,
                note=note,
            )
        )
    return tuple(out)


def apply_leg_settings(route: Route, legs: Sequence[LegSetting]) -> Route:
    """The route with each waypoint's speed and gimbal pitch set from its outgoing leg."""
    wps = []
    for i, w in enumerate(route.waypoints):
        leg = legs[min(i, len(legs) - 1)] if legs else None
        if leg is None:
            wps.append(w)
            continue
        wps.append(
            Waypoint(
                position_in_world=w.position_in_world,
                yaw=w.yaw,
                gimbal_pitch=leg.gimbal_pitch_rad,
                speed_m_s=leg.speed_m_s,
                take_photo=w.take_photo,
                hold_s=w.hold_s,
            )
        )
    return Route(
        waypoints=tuple(wps),
        origin=route.origin,
        name=route.name,
        roi_in_world=route.roi_in_world,
        takeoff_height_m=route.takeoff_height_m,
    )

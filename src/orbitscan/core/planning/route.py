"""A planned route: waypoints in the local ENU frame with camera actions, shared by every planner
and every exporter."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["GeodeticOrigin", "Route", "Waypoint"]


@dataclass(frozen=True, kw_only=True, slots=True)
class GeodeticOrigin:
    """Where the local ENU frame's origin is on Earth (WGS84, altitude in metres above the
    ellipsoid at the take-off point)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ValueError(f"lat_deg must be in [-90, 90], got {self.lat_deg}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"lon_deg must be in [-180, 180], got {self.lon_deg}")
        if not math.isfinite(self.alt_m):
            raise ValueError(f"alt_m must be a finite height in metres, got {self.alt_m}")


@dataclass(frozen=True, kw_only=True, slots=True)
class Waypoint:
    """One point of a route.

    ``position_in_world`` is ENU metres, z above the take-off ground. ``yaw`` is the ENU heading
    of the drone (rad, CCW from east) or None to let the autopilot choose; ``gimbal_pitch`` is rad
    (negative looks down) or None to leave it; ``take_photo`` triggers a still on arrival.
    ``trigger_distance_m`` > 0 starts distance triggering (one photo every that many metres of
    the following legs), 0 stops it, None leaves it as it is.
    """

    position_in_world: tuple[float, float, float]
    yaw: float | None = None
    gimbal_pitch: float | None = None
    speed_m_s: float | None = None
    take_photo: bool = False
    hold_s: float = 0.0
    trigger_distance_m: float | None = None

    def __post_init__(self) -> None:
        if len(self.position_in_world) != 3 or not all(
            math.isfinite(c) for c in self.position_in_world
        ):
            raise ValueError("position_in_world must be three finite numbers (x, y, z in metres)")
        # `not (x > 0)` rather than `x <= 0`: NaN is refused too
        if self.speed_m_s is not None and not (
            math.isfinite(self.speed_m_s) and self.speed_m_s > 0
        ):
            raise ValueError(f"speed_m_s must be > 0, got {self.speed_m_s}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"hold_s must be >= 0, got {self.hold_s}")
        for name in ("yaw", "gimbal_pitch"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{name} must be a finite angle or None, got {v}")
        if self.trigger_distance_m is not None and not (
            math.isfinite(self.trigger_distance_m) and self.trigger_distance_m >= 0
        ):
            raise ValueError(f"trigger_distance_m must be >= 0, got {self.trigger_distance_m}")

    @property
    def xyz(self) -> NDArray[np.float64]:
        return np.asarray(self.position_in_world, dtype=float)


@dataclass(frozen=True, kw_only=True, slots=True)
class Route:
    """An ordered list of waypoints with the frame's geodetic origin and an optional point of
    interest the camera should face (ENU metres)."""

    waypoints: tuple[Waypoint, ...]
    origin: GeodeticOrigin = field(default_factory=lambda: GeodeticOrigin(lat_deg=0.0, lon_deg=0.0))
    name: str = "route"
    roi_in_world: tuple[float, float, float] | None = None
    takeoff_height_m: float | None = None

    @property
    def positions(self) -> NDArray[np.float64]:
        """Waypoint positions, shape (N, 3), ENU metres."""
        if not self.waypoints:
            return np.empty((0, 3))
        return np.array([w.position_in_world for w in self.waypoints], dtype=float)

    @property
    def length_m(self) -> float:
        p = self.positions
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0

    @property
    def photo_count(self) -> int:
        return sum(1 for w in self.waypoints if w.take_photo)

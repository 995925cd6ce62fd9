"""Orbits around an object: circle, ellipse or the object's footprint offset by a standoff, on
one or several levels, with the camera facing the object."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.ops import nearest_points

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.photogrammetry import (
    distance_from_gsd,
    footprint_at,
    gsd_from_distance,
    line_spacing_m,
)
from orbitscan.core.planning.route import GeodeticOrigin, Route, Waypoint
from orbitscan.core.planning.survey import as_polygon

__all__ = ["OrbitLevel", "OrbitParams", "OrbitPlan", "plan_orbit"]

Shape = Literal["circle", "ellipse", "polygon"]


@dataclass(frozen=True, kw_only=True, slots=True)
class OrbitParams:
    """How to orbit an object.

    The object is a circle of ``object_radius_m`` around ``center_xy`` (``shape="circle"``), an
    ellipse of semi-axes ``object_radius_m`` x ``object_semi_minor_m`` rotated by
    ``rotation_rad`` (``"ellipse"``), or a footprint polygon (``"polygon"``, passed to
    :func:`plan_orbit`). The camera keeps ``standoff_m`` from the object's surface; without it the
    standoff is the distance that gives ``gsd_m``. Shots are spaced by ``angle_step_rad`` or, when
    ``side_overlap`` is given, so neighbouring images overlap that much at the standoff distance;
    never more than ``max_angle_step_rad`` apart (Pix4D: one image every 5-15 degrees).
    """

    shape: Shape = "circle"
    center_xy: tuple[float, float] = (0.0, 0.0)
    object_radius_m: float = 0.0
    object_semi_minor_m: float | None = None
    rotation_rad: float = 0.0
    object_height_m: float = 0.0
    standoff_m: float | None = None
    gsd_m: float | None = None
    altitude_m: float | None = None  # single level: fly here (default: object mid-height)
    levels: int | Literal["auto"] = 1
    vertical_overlap: float = 0.6  # between levels
    angle_step_rad: float | None = math.radians(10.0)  # Pix4D: 5-15 degrees
    side_overlap: float | None = None
    max_angle_step_rad: float = math.radians(15.0)  # Pix4D's upper bound
    min_altitude_m: float = 2.0  # keep clear of the ground and people
    top_cap: bool = False
    cap_shots: int = 8
    clockwise: bool = False
    start_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in ("circle", "ellipse", "polygon"):
            raise ValueError(f"shape must be circle, ellipse or polygon, got {self.shape!r}")
        for name in ("object_radius_m", "object_height_m", "min_altitude_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0 metres, got {v}")
        if self.shape == "ellipse" and (
            self.object_semi_minor_m is None or not self.object_semi_minor_m >= 0
        ):
            raise ValueError("an ellipse needs object_semi_minor_m >= 0")
        for name in ("standoff_m", "gsd_m", "altitude_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")
        if self.standoff_m is None and self.gsd_m is None:
            raise ValueError("give standoff_m or gsd_m (the standoff follows from the GSD)")
        if self.levels != "auto" and (not isinstance(self.levels, int) or self.levels < 1):
            raise ValueError(f"levels must be 'auto' or an integer >= 1, got {self.levels!r}")
        if not 0.0 <= self.vertical_overlap < 1.0:
            raise ValueError(f"vertical_overlap must be in [0, 1), got {self.vertical_overlap}")
        if self.side_overlap is not None and not 0.0 <= self.side_overlap < 1.0:
            raise ValueError(f"side_overlap must be in [0, 1), got {self.side_overlap}")
        if self.angle_step_rad is not None and not 0 < self.angle_step_rad <= math.pi:
            raise ValueError(f"angle_step_rad must be in (0, pi], got {self.angle_step_rad}")
        if self.angle_step_rad is None and self.side_overlap is None:
            raise ValueError("give angle_step_rad or side_overlap")
        if not 0 < self.max_angle_step_rad <= math.pi:
            raise ValueError("max_angle_step_rad must be in (0, pi]")
        if self.cap_shots < 1:
            raise ValueError(f"cap_shots must be >= 1, got {self.cap_shots}")


@dataclass(frozen=True, kw_only=True, slots=True)
class OrbitLevel:
    """One ring: flown at ``altitude_m`` with ``gimbal_pitch_rad``, aimed at ``aim_z_m`` on the
    object; ``cap`` marks the ring above the top."""

    altitude_m: float
    gimbal_pitch_rad: float
    aim_z_m: float
    shots: int
    cap: bool = False


@dataclass(frozen=True, kw_only=True, slots=True)
class OrbitPlan:
    """A planned orbit: the route, the per-level settings, and where each shot looks
    (``aim_points`` (N, 3), ENU m, one per route waypoint)."""

    route: Route
    standoff_m: float
    gsd_m: float
    angle_step_rad: float
    path_length_m: float  # one ring
    levels: tuple[OrbitLevel, ...]
    aim_points: NDArray[np.float64]
    object_xy: NDArray[np.float64]  # footprint outline (M, 2)
    object_height_m: float


def _ellipse(cx: float, cy: float, a: float, b: float, rot: float, n: int = 720) -> NDArray:
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    x, y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(rot), math.sin(rot)
    return np.stack([cx + c * x - s * y, cy + s * x + c * y], axis=1)


def _resample_closed(path: NDArray, n: int, start_angle: float, center: NDArray) -> NDArray:
    """``n`` points equally spaced by arc length on a closed polyline, the first one nearest the
    ray from ``center`` at ``start_angle``."""
    seg = np.linalg.norm(np.diff(np.vstack([path, path[:1]]), axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    ang = np.arctan2(path[:, 1] - center[1], path[:, 0] - center[0])
    i0 = int(np.argmin(np.abs(np.angle(np.exp(1j * (ang - start_angle))))))
    s = (cum[i0] + np.arange(n) * total / n) % total
    closed = np.vstack([path, path[:1]])
    x = np.interp(s, cum, closed[:, 0])
    y = np.interp(s, cum, closed[:, 1])
    return np.stack([x, y], axis=1)


def plan_orbit(
    camera: CameraIntrinsics,
    params: OrbitParams,
    *,
    footprint: ArrayLike | Polygon | None = None,
    origin: GeodeticOrigin | None = None,
    name: str = "orbit",
) -> OrbitPlan:
    """Plan an orbit (or stacked orbits) that photographs an object from all sides.

    Levels: the object's height is cut into bands no taller than the vertical image footprint at
    the standoff times (1 - vertical overlap) (``levels="auto"``) or into ``levels`` equal
    bands; each ring flies at its band's centre height (at least ``min_altitude_m``) with the
    gimbal pitched to keep the band centre in the middle of the image. ``top_cap`` adds a ring
    above the top looking down at it (a single nadir shot for a point-like top).

    Examples
    --------
    >>> from orbitscan.io.cameras import find_camera
    >>> cam = find_camera("phantom4").intrinsics
    >>> p = plan_orbit(cam, OrbitParams(object_radius_m=5, standoff_m=15, object_height_m=10))
    >>> p.route.photo_count, round(math.degrees(p.angle_step_rad))  # one photo every 10 degrees
    (36, 10)
    """
    center = np.asarray(params.center_xy, dtype=float)
    standoff = params.standoff_m if params.standoff_m is not None else 0.0
    if params.standoff_m is None:
        assert params.gsd_m is not None
        standoff = distance_from_gsd(camera, params.gsd_m)
    gsd = gsd_from_distance(camera, standoff)

    # --- the ring path and the object outline --------------------------------------------------
    obj_poly: Polygon | None = None
    if params.shape == "polygon":
        if footprint is None:
            raise ValueError("shape 'polygon' needs a footprint polygon")
        obj_poly = as_polygon(footprint, what="footprint polygon")
        ring = obj_poly.buffer(standoff, quad_segs=32, join_style="round")
        path = np.asarray(ring.exterior.coords)[:-1, :2]
        if shapely.LinearRing(path).is_ccw == params.clockwise:
            path = path[::-1]
        object_xy = np.asarray(obj_poly.exterior.coords)[:, :2]
        center = np.array([obj_poly.centroid.x, obj_poly.centroid.y])
    else:
        a = params.object_radius_m
        b = params.object_semi_minor_m if params.shape == "ellipse" else a
        assert b is not None
        path = _ellipse(center[0], center[1], a + standoff, b + standoff, params.rotation_rad)
        object_xy = _ellipse(center[0], center[1], a, b, params.rotation_rad, 180)
        if params.clockwise:
            path = path[::-1]
    seg = np.linalg.norm(np.diff(np.vstack([path, path[:1]]), axis=0), axis=1)
    perimeter = float(seg.sum())

    # --- how many shots per ring ---------------------------------------------------------------
    fp = footprint_at(camera, standoff)
    if params.side_overlap is not None:
        # Overlap is measured at the object's surface, standoff away from the path; on the path
        # that spacing grows by radius / standoff for a rounded object, which we keep as-is
        # (conservative: the surface is smaller than the path).
        spacing = line_spacing_m(fp.width_m, params.side_overlap)
        n = math.ceil(perimeter / spacing - 1e-9)
    else:
        assert params.angle_step_rad is not None
        n = math.ceil(2 * math.pi / params.angle_step_rad - 1e-9)
    n = max(n, math.ceil(2 * math.pi / params.max_angle_step_rad - 1e-9), 3)
    xy = _resample_closed(path, n, params.start_angle_rad, center)

    # --- where each shot looks horizontally ----------------------------------------------------
    if obj_poly is not None:
        boundary = obj_poly.exterior
        look_xy = np.array(
            [np.asarray(nearest_points(boundary, shapely.Point(p))[0].coords[0]) for p in xy]
        )
    else:
        look_xy = np.repeat(center[None, :], n, axis=0)
    horiz = np.linalg.norm(look_xy - xy, axis=1)
    yaws = np.arctan2(look_xy[:, 1] - xy[:, 1], look_xy[:, 0] - xy[:, 0])

    # --- levels --------------------------------------------------------------------------------
    h = params.object_height_m
    if params.altitude_m is not None and params.levels in (1, "auto") and h == 0.0:
        bands = [0.0]
    elif params.levels == "auto":
        dz = fp.height_m * (1.0 - params.vertical_overlap)
        count = max(1, math.ceil(h / dz - 1e-9)) if h > 0 else 1
        bands = [(i + 0.5) * h / count for i in range(count)]
    else:
        count = int(params.levels)
        bands = [(i + 0.5) * h / count for i in range(count)]
    levels: list[OrbitLevel] = []
    wps: list[Waypoint] = []
    aims: list[NDArray] = []
    for z_aim in bands:
        if params.altitude_m is not None and len(bands) == 1:
            alt = params.altitude_m
        else:
            alt = max(z_aim, params.min_altitude_m)
        pitches = np.arctan2(z_aim - alt, horiz)
        for i in range(n):
            wps.append(
                Waypoint(
                    position_in_world=(float(xy[i, 0]), float(xy[i, 1]), float(alt)),
                    yaw=float(yaws[i]),
                    gimbal_pitch=float(pitches[i]),
                    take_photo=True,
                )
            )
            aims.append(np.array([look_xy[i, 0], look_xy[i, 1], z_aim]))
        levels.append(
            OrbitLevel(
                altitude_m=float(alt),
                gimbal_pitch_rad=float(np.median(pitches)),
                aim_z_m=float(z_aim),
                shots=n,
            )
        )
    if params.top_cap:
        alt = h + standoff
        if obj_poly is not None:
            r_cap = 0.5 * math.sqrt(obj_poly.area / math.pi)
        else:
            r_cap = 0.5 * math.sqrt(params.object_radius_m * (b or 0.0))
        top = np.array([center[0], center[1], h])
        if r_cap < 0.05 * standoff:
            cap_xy = center[None, :]
        else:
            t = (
                params.start_angle_rad
                + np.arange(params.cap_shots) * 2 * math.pi / params.cap_shots
            )
            cap_xy = center + r_cap * np.stack([np.cos(t), np.sin(t)], axis=1)
        pitch_cap = -math.atan2(standoff, r_cap) if len(cap_xy) > 1 else -math.pi / 2
        for p in cap_xy:
            d = center - p
            yaw = math.atan2(d[1], d[0]) if np.linalg.norm(d) > 1e-9 else float(yaws[0])
            wps.append(
                Waypoint(
                    position_in_world=(float(p[0]), float(p[1]), float(alt)),
                    yaw=yaw,
                    gimbal_pitch=pitch_cap,
                    take_photo=True,
                )
            )
            aims.append(top)
        levels.append(
            OrbitLevel(
                altitude_m=alt, gimbal_pitch_rad=pitch_cap, aim_z_m=h, shots=len(cap_xy), cap=True
            )
        )
    route = Route(
        waypoints=tuple(wps),
        origin=origin or GeodeticOrigin(lat_deg=0.0, lon_deg=0.0),
        name=name,
        roi_in_world=(float(center[0]), float(center[1]), float(h / 2.0)),
        takeoff_height_m=levels[0].altitude_m,
    )
    return OrbitPlan(
        route=route,
        standoff_m=standoff,
        gsd_m=gsd,
        angle_step_rad=2 * math.pi / n,
        path_length_m=perimeter,
        levels=tuple(levels),
        aim_points=np.array(aims),
        object_xy=object_xy,
        object_height_m=h,
    )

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

__all__ = ["OrbitLevel", "OrbitParams", "OrbitPlan", "orbit_photo_count", "plan_orbit"]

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
    cap_radius_fraction: float = 0.5  # the cap ring's radius / the top's equivalent radius
    point_top_fraction: float = 0.05  # a cap ring below this x standoff is one nadir shot
    clockwise: bool = False
    start_angle_rad: float = 0.0
    ceiling_m: float = 120.0  # EU/US open-category limit above the ground: no shot above it
    max_photos: int = 50_000  # work cap, checked before any waypoint is built

    def __post_init__(self) -> None:
        if self.shape not in ("circle", "ellipse", "polygon"):
            raise ValueError(f"shape must be circle, ellipse or polygon, got {self.shape!r}")
        for name in ("object_radius_m", "object_height_m", "min_altitude_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0 metres, got {v}")
        if self.shape == "ellipse" and (
            self.object_semi_minor_m is None
            or not (math.isfinite(self.object_semi_minor_m) and self.object_semi_minor_m >= 0)
        ):
            raise ValueError("an ellipse needs a finite object_semi_minor_m >= 0")
        if len(self.center_xy) != 2 or not all(math.isfinite(c) for c in self.center_xy):
            raise ValueError(f"center_xy must be two finite numbers (m), got {self.center_xy}")
        for name in ("rotation_rad", "start_angle_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be a finite angle, got {getattr(self, name)}")
        for name in ("standoff_m", "gsd_m", "altitude_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")
        if self.standoff_m is None and self.gsd_m is None:
            raise ValueError("give standoff_m or gsd_m (the standoff follows from the GSD)")
        if not (math.isfinite(self.ceiling_m) and self.ceiling_m > 0):
            raise ValueError(f"ceiling_m must be a finite height > 0, got {self.ceiling_m}")
        if self.altitude_m is not None and self.altitude_m > self.ceiling_m:
            raise ValueError(
                f"altitude_m {self.altitude_m:g} is above the ceiling of {self.ceiling_m:g} m; "
                "accepted: a height up to ceiling_m"
            )
        if (
            self.levels != "auto"
            and (isinstance(self.levels, bool) or not isinstance(self.levels, int)
                 or self.levels < 1)
        ):  # fmt: skip
            raise ValueError(f"levels must be 'auto' or an integer >= 1, got {self.levels!r}")
        if self.max_photos < 1:
            raise ValueError(f"max_photos must be >= 1, got {self.max_photos}")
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
        if not 1 <= self.cap_shots <= self.max_photos:
            raise ValueError(f"cap_shots must be from 1 to {self.max_photos}, got {self.cap_shots}")
        if not 0 < self.cap_radius_fraction <= 1:
            raise ValueError(
                f"cap_radius_fraction must be in (0, 1], got {self.cap_radius_fraction}"
            )
        if not 0 <= self.point_top_fraction < 1:
            raise ValueError(f"point_top_fraction must be in [0, 1), got {self.point_top_fraction}")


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


@dataclass(frozen=True, kw_only=True, slots=True)
class _Ring:
    """The closed path a ring flies (M, 2), the object's outline (K, 2), its centre (2,) and,
    for a footprint, its polygon."""

    path: NDArray[np.float64]
    object_xy: NDArray[np.float64]
    center: NDArray[np.float64]
    polygon: Polygon | None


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
    size = _orbit_size(camera, params, footprint)
    if size.photos > params.max_photos:
        raise ValueError(
            f"the orbit would need about {size.photos:.3g} photos ({size.levels} levels of "
            f"{size.shots} shots), more than the limit of {params.max_photos}; accepted: a "
            "larger angle step, a smaller side overlap or fewer levels"
        )
    standoff, ring, n = size.standoff_m, size.ring, size.shots
    gsd = gsd_from_distance(camera, standoff)
    xy = _resample_closed(ring.path, n, params.start_angle_rad, ring.center)
    look_xy = _look_points(ring, xy)
    horiz = np.linalg.norm(look_xy - xy, axis=1)
    yaws = np.arctan2(look_xy[:, 1] - xy[:, 1], look_xy[:, 0] - xy[:, 0])
    bands = _level_bands(params, size.levels)
    levels: list[OrbitLevel] = []
    wps: list[Waypoint] = []
    aims: list[NDArray] = []
    for z_aim in bands:
        if params.altitude_m is not None and len(bands) == 1:
            alt = params.altitude_m
        else:
            alt = max(z_aim, params.min_altitude_m)
        levels.append(_ring_level(z_aim, alt, xy, look_xy, horiz, yaws, wps, aims))
    if params.top_cap:
        levels.append(_top_cap(params, ring, standoff, float(yaws[0]), wps, aims))
    top = max(lv.altitude_m for lv in levels)
    if top > params.ceiling_m:
        raise ValueError(
            f"the orbit flies up to {top:.1f} m, above the ceiling of {params.ceiling_m:g} m; "
            "accepted: a lower altitude, object height or standoff, or a higher ceiling"
        )
    h = params.object_height_m
    center = ring.center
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
        path_length_m=size.perimeter_m,
        levels=tuple(levels),
        aim_points=np.array(aims),
        object_xy=ring.object_xy,
        object_height_m=h,
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class _OrbitSize:
    """What an orbit costs before its waypoints are built: the standoff, the ring, its length,
    the shots per ring, the levels and the photos in all."""

    standoff_m: float
    ring: _Ring
    perimeter_m: float
    shots: int
    levels: int
    photos: int


def _orbit_size(
    camera: CameraIntrinsics, params: OrbitParams, footprint: ArrayLike | Polygon | None
) -> _OrbitSize:
    standoff = _standoff_m(camera, params)
    ring = _ring(params, footprint, standoff)
    seg = np.linalg.norm(np.diff(np.vstack([ring.path, ring.path[:1]]), axis=0), axis=1)
    perimeter = float(seg.sum())
    fp = footprint_at(camera, standoff)
    n = _shots_per_ring(params, fp.width_m, perimeter)
    count = _level_count(params, fp.height_m)
    cap = params.cap_shots if params.top_cap else 0
    return _OrbitSize(standoff_m=standoff, ring=ring, perimeter_m=perimeter, shots=n,
                      levels=count, photos=n * count + cap)  # fmt: skip


def orbit_photo_count(
    camera: CameraIntrinsics,
    params: OrbitParams,
    *,
    footprint: ArrayLike | Polygon | None = None,
) -> int:
    """The photos :func:`plan_orbit` would take (at most: a point-like top cap is one shot),
    found without building the waypoints, so a caller can refuse a huge orbit first.

    >>> from orbitscan.io.cameras import find_camera
    >>> cam = find_camera("phantom4").intrinsics
    >>> orbit_photo_count(cam, OrbitParams(standoff_m=15, levels=3))
    108
    """
    return _orbit_size(camera, params, footprint).photos


def _standoff_m(camera: CameraIntrinsics, params: OrbitParams) -> float:
    """The given standoff, or the distance that gives the target GSD."""
    if params.standoff_m is not None:
        return params.standoff_m
    assert params.gsd_m is not None
    return distance_from_gsd(camera, params.gsd_m)


def _ring(params: OrbitParams, footprint: ArrayLike | Polygon | None, standoff: float) -> _Ring:
    """The ring path standoff away from the object (a round-join buffer of a footprint, or the
    grown circle / ellipse), turning the way ``params.clockwise`` asks."""
    if params.shape == "polygon":
        if footprint is None:
            raise ValueError("shape 'polygon' needs a footprint polygon")
        obj_poly = as_polygon(footprint, what="footprint polygon")
        ring = obj_poly.buffer(standoff, quad_segs=32, join_style="round")
        path = np.asarray(ring.exterior.coords)[:-1, :2]
        if shapely.LinearRing(path).is_ccw == params.clockwise:
            path = path[::-1]
        return _Ring(
            path=path,
            object_xy=np.asarray(obj_poly.exterior.coords)[:, :2],
            center=np.array([obj_poly.centroid.x, obj_poly.centroid.y]),
            polygon=obj_poly,
        )
    center = np.asarray(params.center_xy, dtype=float)
    a = params.object_radius_m
    b = params.object_semi_minor_m if params.shape == "ellipse" else a
    assert b is not None
    path = _ellipse(center[0], center[1], a + standoff, b + standoff, params.rotation_rad)
    object_xy = _ellipse(center[0], center[1], a, b, params.rotation_rad, 180)
    if params.clockwise:
        path = path[::-1]
    return _Ring(path=path, object_xy=object_xy, center=center, polygon=None)


def _shots_per_ring(params: OrbitParams, footprint_width_m: float, perimeter_m: float) -> int:
    """Shots per ring: by side overlap or angle step, never sparser than the largest step."""
    if params.side_overlap is not None:
        # Overlap is measured at the object's surface, standoff away from the path; on the path
        # that spacing grows by radius / standoff for a rounded object, which we keep as-is
        # (conservative: the surface is smaller than the path).
        spacing = line_spacing_m(footprint_width_m, params.side_overlap)
        n = math.ceil(perimeter_m / spacing - 1e-9)
    else:
        assert params.angle_step_rad is not None
        n = math.ceil(2 * math.pi / params.angle_step_rad - 1e-9)
    return max(n, math.ceil(2 * math.pi / params.max_angle_step_rad - 1e-9), 3)


def _look_points(ring: _Ring, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where each shot (N, 2) looks horizontally: the nearest point of a footprint, else the
    object's centre."""
    if ring.polygon is not None:
        boundary = ring.polygon.exterior
        return np.array(
            [np.asarray(nearest_points(boundary, shapely.Point(p))[0].coords[0]) for p in xy]
        )
    return np.repeat(ring.center[None, :], len(xy), axis=0)


def _level_count(params: OrbitParams, footprint_height_m: float) -> int:
    """How many levels: as asked, or (``"auto"``) bands no taller than the vertical footprint
    times (1 - vertical overlap)."""
    h = params.object_height_m
    if params.altitude_m is not None and params.levels in (1, "auto") and h == 0.0:
        return 1
    if params.levels == "auto":
        dz = footprint_height_m * (1.0 - params.vertical_overlap)
        return max(1, math.ceil(h / dz - 1e-9)) if h > 0 else 1
    return int(params.levels)


def _level_bands(params: OrbitParams, count: int) -> list[float]:
    """The aim height of each of ``count`` levels: band centres of the object's height."""
    h = params.object_height_m
    return [(i + 0.5) * h / count for i in range(count)]


def _ring_level(
    z_aim: float,
    alt: float,
    xy: NDArray[np.float64],
    look_xy: NDArray[np.float64],
    horiz: NDArray[np.float64],
    yaws: NDArray[np.float64],
    wps: list[Waypoint],
    aims: list[NDArray],
) -> OrbitLevel:
    """Append one ring's shots at ``alt`` aimed at height ``z_aim`` to ``wps`` and ``aims``."""
    pitches = np.arctan2(z_aim - alt, horiz)
    for i in range(len(xy)):
        wps.append(
            Waypoint(
                position_in_world=(float(xy[i, 0]), float(xy[i, 1]), float(alt)),
                yaw=float(yaws[i]),
                gimbal_pitch=float(pitches[i]),
                take_photo=True,
            )
        )
        aims.append(np.array([look_xy[i, 0], look_xy[i, 1], z_aim]))
    return OrbitLevel(
        altitude_m=float(alt),
        gimbal_pitch_rad=float(np.median(pitches)),
        aim_z_m=float(z_aim),
        shots=len(xy),
    )


def _top_cap(
    params: OrbitParams,
    ring: _Ring,
    standoff: float,
    first_yaw: float,
    wps: list[Waypoint],
    aims: list[NDArray],
) -> OrbitLevel:
    """Append the ring above the top (standoff above it, looking at its centre) to ``wps`` and
    ``aims``: one nadir shot for a point-like top."""
    h = params.object_height_m
    center = ring.center
    alt = h + standoff
    if ring.polygon is not None:
        r_cap = params.cap_radius_fraction * math.sqrt(ring.polygon.area / math.pi)
    else:
        b = params.object_semi_minor_m if params.shape == "ellipse" else params.object_radius_m
        r_cap = params.cap_radius_fraction * math.sqrt(params.object_radius_m * (b or 0.0))
    top = np.array([center[0], center[1], h])
    if r_cap < params.point_top_fraction * standoff:
        cap_xy = center[None, :]
    else:
        t = params.start_angle_rad + np.arange(params.cap_shots) * 2 * math.pi / params.cap_shots
        cap_xy = center + r_cap * np.stack([np.cos(t), np.sin(t)], axis=1)
    pitch_cap = -math.atan2(standoff, r_cap) if len(cap_xy) > 1 else -math.pi / 2
    for p in cap_xy:
        d = center - p
        yaw = math.atan2(d[1], d[0]) if np.linalg.norm(d) > 1e-9 else first_yaw
        wps.append(
            Waypoint(
                position_in_world=(float(p[0]), float(p[1]), float(alt)),
                yaw=yaw,
                gimbal_pitch=pitch_cap,
                take_photo=True,
            )
        )
        aims.append(top)
    return OrbitLevel(
        altitude_m=alt, gimbal_pitch_rad=pitch_cap, aim_z_m=h, shots=len(cap_xy), cap=True
    )

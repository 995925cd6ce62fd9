"""Area surveys: parallel lines (grid) or two perpendicular passes (crosshatch) over a polygon,
with turnarounds and photos triggered by distance."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely import affinity
from shapely.geometry import LineString, MultiLineString, Polygon
from shapely.validation import explain_validity

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.photogrammetry import (
    distance_from_gsd,
    footprint_at,
    gsd_from_distance,
    line_spacing_m,
    trigger_distance_m,
)
from orbitscan.core.planning.route import GeodeticOrigin, Route, Waypoint

__all__ = ["SurveyParams", "SurveyPlan", "as_polygon", "plan_survey", "survey_photo_count"]


def as_polygon(points_or_polygon: ArrayLike | Polygon, *, what: str = "polygon") -> Polygon:
    """A valid shapely polygon from (N, 2) ENU vertices (or a polygon), else ValueError saying
    what is wrong."""
    if isinstance(points_or_polygon, Polygon):
        poly = points_or_polygon
    else:
        pts = np.asarray(points_or_polygon, dtype=float)
        if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) < 3:
            raise ValueError(f"{what} needs at least 3 vertices (x, y), got shape {pts.shape}")
        poly = Polygon(pts[:, :2])
    if not poly.is_valid:
        raise ValueError(
            f"{what} is not a valid polygon ({explain_validity(poly)}); accepted: a simple "
            "polygon whose edges do not cross"
        )
    if poly.is_empty or poly.area <= 0:
        raise ValueError(f"{what} has no area; accepted: a simple polygon with >= 3 vertices")
    return poly


@dataclass(frozen=True, kw_only=True, slots=True)
class SurveyParams:
    """Survey settings. Give ``gsd_m`` (height follows) or ``altitude_m`` (GSD follows)."""

    gsd_m: float | None = None
    altitude_m: float | None = None
    front_overlap: float = 0.75  # Pix4D's recommendation for general cases
    side_overlap: float = 0.65
    angle_rad: float = 0.0  # line direction, ENU rad CCW from east
    crosshatch: bool = False
    turnaround_m: float = 10.0  # QGroundControl's default turnaround distance
    gimbal_pitch_rad: float = -math.pi / 2
    speed_m_s: float | None = None
    ceiling_m: float = 120.0  # EU/US open-category limit above the ground: never fly above it
    max_photos: int = 50_000  # work cap, estimated before any line is built

    def __post_init__(self) -> None:
        if (self.gsd_m is None) == (self.altitude_m is None):
            raise ValueError("give exactly one of gsd_m and altitude_m")
        for name in ("gsd_m", "altitude_m", "speed_m_s", "ceiling_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v}")
        if self.altitude_m is not None and self.altitude_m > self.ceiling_m:
            raise ValueError(
                f"altitude_m {self.altitude_m:g} is above the ceiling of {self.ceiling_m:g} m; "
                "accepted: a height up to ceiling_m"
            )
        for name in ("front_overlap", "side_overlap"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be a fraction in [0, 1), got {getattr(self, name)}")
        # `not (x >= 0)`: NaN is refused too
        if not (math.isfinite(self.turnaround_m) and self.turnaround_m >= 0):
            raise ValueError(
                f"turnaround_m must be a finite distance >= 0, got {self.turnaround_m}"
            )
        for name in ("angle_rad", "gimbal_pitch_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be a finite angle, got {getattr(self, name)}")
        if self.max_photos < 1:
            raise ValueError(f"max_photos must be >= 1, got {self.max_photos}")


@dataclass(frozen=True, kw_only=True, slots=True)
class SurveyPlan:
    """A planned survey: the route and the numbers behind it."""

    route: Route
    altitude_m: float
    gsd_m: float
    line_spacing_m: float
    trigger_distance_m: float
    lines: int
    polygon_xy: NDArray[np.float64]


def _transects(poly: Polygon, angle: float, spacing: float) -> list[tuple[NDArray, NDArray]]:
    """Segments (start, end) inside ``poly`` along direction ``angle``, in boustrophedon order."""
    c = poly.centroid
    rot = affinity.rotate(poly, -angle, origin=c, use_radians=True)
    minx, miny, maxx, maxy = rot.bounds
    width = maxy - miny
    n = max(1, math.ceil(width / spacing - 1e-9))
    offset = (width - (n - 1) * spacing) / 2.0 if n > 1 else width / 2.0
    out: list[tuple[NDArray, NDArray]] = []
    for k in range(n):
        y = miny + offset + k * spacing
        line = LineString([(minx - 1.0, y), (maxx + 1.0, y)])
        inter = rot.intersection(line)
        parts = []
        if isinstance(inter, LineString) and not inter.is_empty:
            parts = [inter]
        elif isinstance(inter, MultiLineString):
            parts = list(inter.geoms)
        elif hasattr(inter, "geoms"):
            parts = [g for g in inter.geoms if isinstance(g, LineString)]
        parts.sort(key=lambda g: g.bounds[0], reverse=(k % 2 == 1))
        for g in parts:
            if g.length < 1e-6:
                continue
            xs = np.array(g.coords)[:, 0]
            a, b = (xs.min(), xs.max()) if k % 2 == 0 else (xs.max(), xs.min())
            pa = affinity.rotate(shapely.Point(a, y), angle, origin=c, use_radians=True)
            pb = affinity.rotate(shapely.Point(b, y), angle, origin=c, use_radians=True)
            out.append((np.array([pa.x, pa.y]), np.array([pb.x, pb.y])))
    return out


@dataclass(frozen=True, kw_only=True, slots=True)
class _SurveyGeometry:
    """The numbers a survey follows from before any line is built."""

    polygon: Polygon
    altitude_m: float
    gsd_m: float
    spacing_m: float
    trigger_m: float
    angles_rad: tuple[float, ...]
    photos: float  # estimate: the area over the area per photo, plus one per line and pass


def _survey_geometry(
    camera: CameraIntrinsics, polygon: ArrayLike | Polygon, params: SurveyParams
) -> _SurveyGeometry:
    """Height and GSD (the ceiling checked), line spacing, trigger distance, the passes and the
    photo estimate of a survey."""
    poly = as_polygon(polygon, what="survey polygon")
    if params.altitude_m is not None:
        altitude = params.altitude_m
        gsd = gsd_from_distance(camera, altitude)
    else:
        assert params.gsd_m is not None
        gsd = params.gsd_m
        altitude = distance_from_gsd(camera, gsd)
    if altitude > params.ceiling_m:
        raise ValueError(
            f"flight height {altitude:.1f} m is above the ceiling of {params.ceiling_m:g} m; "
            "accepted: a finer GSD, a lower altitude or a higher ceiling"
        )
    fp = footprint_at(camera, altitude)
    spacing = line_spacing_m(fp.width_m, params.side_overlap)
    trigger = trigger_distance_m(fp.height_m, params.front_overlap)
    angles = (params.angle_rad,) + ((params.angle_rad + math.pi / 2,) if params.crosshatch else ())
    photos = 0.0
    for angle in angles:
        rot = affinity.rotate(poly, -angle, origin=poly.centroid, use_radians=True)
        _, miny, _, maxy = rot.bounds
        photos += poly.area / (spacing * trigger) + max(1, math.ceil((maxy - miny) / spacing))
    return _SurveyGeometry(polygon=poly, altitude_m=altitude, gsd_m=gsd, spacing_m=spacing,
                           trigger_m=trigger, angles_rad=angles, photos=photos)  # fmt: skip


def survey_photo_count(
    camera: CameraIntrinsics, polygon: ArrayLike | Polygon, params: SurveyParams
) -> float:
    """About how many photos :func:`plan_survey` would take, found without building the lines,
    so a caller can refuse a huge survey first.

    >>> from orbitscan.io.cameras import find_camera
    >>> cam = find_camera("phantom4").intrinsics
    >>> round(survey_photo_count(cam, [(0, 0), (100, 0), (100, 60), (0, 60)],
    ...                          SurveyParams(altitude_m=40)))  # plan_survey takes 24
    23
    """
    return _survey_geometry(camera, polygon, params).photos


def plan_survey(
    camera: CameraIntrinsics,
    polygon: ArrayLike | Polygon,
    params: SurveyParams,
    *,
    origin: GeodeticOrigin | None = None,
    name: str = "survey",
) -> SurveyPlan:
    """Lawn-mower survey of ``polygon`` (ENU metres) with a nadir camera.

    Lines run along ``params.angle_rad`` (image width across the lines, as QGroundControl's
    landscape mode), spaced for the side overlap; photos are triggered every trigger distance
    (front overlap) inside the polygon; each line is extended by the turnaround distance at both
    ends so the drone enters it straight and at speed. ``crosshatch`` flies a second pass at 90°.

    >>> from orbitscan.io.cameras import find_camera
    >>> cam = find_camera("phantom4").intrinsics
    >>> s = plan_survey(cam, [(0, 0), (100, 0), (100, 60), (0, 60)], SurveyParams(altitude_m=40))
    >>> s.lines, round(s.line_spacing_m, 2)
    (3, 23.93)
    """
    geo = _survey_geometry(camera, polygon, params)
    if geo.photos > params.max_photos:
        raise ValueError(
            f"the survey would need about {geo.photos:.3g} photos, more than the limit of "
            f"{params.max_photos}; accepted: a coarser GSD, smaller overlaps or a smaller area"
        )
    poly, altitude, gsd = geo.polygon, geo.altitude_m, geo.gsd_m
    spacing, trigger, angles = geo.spacing_m, geo.trigger_m, geo.angles_rad
    wps: list[Waypoint] = []
    lines = 0
    for angle in angles:
        segments = _transects(poly, angle, spacing)
        if wps and segments:
            # start the crosshatch pass at whichever end is nearer to where the first one ended
            last = wps[-1].xyz[:2]
            if np.linalg.norm(segments[-1][1] - last) < np.linalg.norm(segments[0][0] - last):
                segments = [(b, a) for a, b in reversed(segments)]
        for a, b in segments:
            lines += 1
            d = (b - a) / np.linalg.norm(b - a)
            yaw = math.atan2(d[1], d[0])

            def wp(xy: NDArray, trig: float | None = None, yaw: float = yaw) -> Waypoint:
                return Waypoint(
                    position_in_world=(float(xy[0]), float(xy[1]), altitude),
                    yaw=yaw,
                    gimbal_pitch=params.gimbal_pitch_rad,
                    speed_m_s=params.speed_m_s,
                    trigger_distance_m=trig,
                )

            if params.turnaround_m > 0:
                wps.append(wp(a - d * params.turnaround_m))
            wps.append(wp(a, trigger))
            wps.append(wp(b, 0.0))
            if params.turnaround_m > 0:
                wps.append(wp(b + d * params.turnaround_m))
    route = Route(
        waypoints=tuple(wps),
        origin=origin or GeodeticOrigin(lat_deg=0.0, lon_deg=0.0),
        name=name,
        takeoff_height_m=altitude,
    )
    return SurveyPlan(
        route=route,
        altitude_m=altitude,
        gsd_m=gsd,
        line_spacing_m=spacing,
        trigger_distance_m=trigger,
        lines=lines,
        polygon_xy=np.asarray(poly.exterior.coords)[:, :2],
    )

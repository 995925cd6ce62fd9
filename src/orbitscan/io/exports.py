"""Route exports for ground stations and maps: QGroundControl .plan, KML, CSV and GeoJSON; and
the GeoJSON polygon reader the planners' CLI uses."""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import heading_deg_from_yaw
from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.budget import home_of, route_photos
from orbitscan.core.planning.route import Route
from orbitscan.io.textfile import load_json, read_text_file

__all__ = [
    "EXPORT_SUFFIXES",
    "export_route",
    "plan_document",
    "plan_envelope",
    "read_polygon_geojson",
    "write_csv",
    "write_geojson",
    "write_kml",
    "write_plan",
]

# MAVLink command and frame numbers used in the .plan file.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_CONDITION_YAW = 115
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_SET_ROI = 201
MAV_CMD_DO_MOUNT_CONTROL = 205
MAV_CMD_DO_SET_CAM_TRIGG_DIST = 206
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_CMD_IMAGE_START_CAPTURE = 2000
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_ROI_LOCATION = 3
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2

EXPORT_SUFFIXES = (".plan", ".kml", ".csv", ".geojson")
DEFAULT_CEILING_M = 120.0  # EU/US open-category limit above the ground


def _check_heights(route: Route, ceiling_m: float) -> None:
    """Refuse to write a route that flies above ``ceiling_m`` (a file a ground station would
    fly as it is)."""
    if not (math.isfinite(ceiling_m) and ceiling_m > 0):
        raise ValueError(f"ceiling_m must be a finite height > 0, got {ceiling_m}")
    top = max((w.position_in_world[2] for w in route.waypoints), default=0.0)
    top = max(top, route.takeoff_height_m or 0.0)
    if top > ceiling_m:
        raise ValueError(
            f"route {route.name!r} flies up to {top:.1f} m, above the ceiling of {ceiling_m:g} m; "
            "accepted: a route below the ceiling (or a higher ceiling, given explicitly)"
        )


def _geo(route: Route, points: NDArray[np.float64]) -> NDArray[np.float64]:
    return geodetic_from_enu(points, route.origin) if len(points) else np.empty((0, 3))


def plan_document(
    route: Route,
    *,
    heading: Literal["yaw", "roi"] = "yaw",
    gimbal_command: int = MAV_CMD_DO_MOUNT_CONTROL,
    finish: Literal["rtl", "land"] = "rtl",
    cruise_speed_m_s: float = 5.0,
    ceiling_m: float = DEFAULT_CEILING_M,
) -> dict[str, Any]:
    """The QGroundControl plan (JSON-ready dict) of a route, all SimpleItems.

    Items: take-off below the first waypoint; then per waypoint a NAV_WAYPOINT (16, relative
    altitude, yaw in param 4 when ``heading="yaw"``) followed by CONDITION_YAW (115) for the
    heading, gimbal pitch (205 DO_MOUNT_CONTROL or 1000 DO_GIMBAL_MANAGER_PITCHYAW) when it
    changes, DO_SET_CAM_TRIGG_DIST (206) when distance triggering starts or stops and
    IMAGE_START_CAPTURE (2000, one image) for a photo; ``heading="roi"`` replaces the yaws with one
    DO_SET_ROI (201) at the route's point of interest. It ends with return to launch (20) or
    land (21) at the last waypoint. A route above ``ceiling_m`` is refused.
    """
    _check_plan_options(route, heading, gimbal_command)
    _check_heights(route, ceiling_m)
    if not (math.isfinite(cruise_speed_m_s) and cruise_speed_m_s > 0):
        raise ValueError(f"cruise_speed_m_s must be a finite speed > 0, got {cruise_speed_m_s}")
    if finish not in ("rtl", "land"):
        raise ValueError(f"finish must be 'rtl' or 'land', got {finish!r}")
    items = _MissionItems()
    home_geo = _geo(route, np.array(home_of(route))[None, :])[0]
    wp_geo = _geo(route, route.positions)
    first_alt = float(route.takeoff_height_m or route.waypoints[0].position_in_world[2])
    items.add(
        MAV_CMD_NAV_TAKEOFF,
        [0, 0, 0, None, float(home_geo[0]), float(home_geo[1]), first_alt],
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
    )
    if heading == "roi":
        assert route.roi_in_world is not None
        roi = _geo(route, np.array([route.roi_in_world]))[0]
        items.add(
            MAV_CMD_DO_SET_ROI,
            [MAV_ROI_LOCATION, 0, 0, 0, float(roi[0]), float(roi[1]), float(route.roi_in_world[2])],
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
        )
    _add_waypoints(items, route, wp_geo, heading=heading, gimbal_command=gimbal_command)
    _add_finish(items, finish, wp_geo[-1])
    return plan_envelope(
        {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_PX4,
            "vehicleType": MAV_TYPE_QUADROTOR,
            "cruiseSpeed": cruise_speed_m_s,
            "hoverSpeed": cruise_speed_m_s,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [float(home_geo[0]), float(home_geo[1]), float(home_geo[2])],
            "items": items.items,
        }
    )


def plan_envelope(mission: dict[str, Any]) -> dict[str, Any]:
    """A QGroundControl .plan document (JSON-ready) around ``mission``, its "mission" section:
    no geofence, no rally points."""
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "orbitscan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": mission,
    }


def _check_plan_options(route: Route, heading: str, gimbal_command: int) -> None:
    if not route.waypoints:
        raise ValueError("route has no waypoints; nothing to export")
    if gimbal_command not in (MAV_CMD_DO_MOUNT_CONTROL, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW):
        raise ValueError(f"gimbal_command must be 205 or 1000, got {gimbal_command}")
    if heading not in ("yaw", "roi"):
        raise ValueError(f"heading must be 'yaw' or 'roi', got {heading!r}")
    if heading == "roi" and route.roi_in_world is None:
        raise ValueError("heading='roi' needs a route with roi_in_world")


class _MissionItems:
    """The SimpleItems of a mission, numbered (doJumpId) in the order they are added."""

    def __init__(self) -> None:
        self.items: list[dict[str, Any]] = []

    def add(self, command: int, params: list[float | None], frame: int = MAV_FRAME_MISSION) -> None:
        """Append one item; NaN parameters are written as null (QGC's "unset")."""
        self.items.append(
            {
                "type": "SimpleItem",
                "autoContinue": True,
                "command": command,
                "doJumpId": len(self.items) + 1,
                "frame": frame,
                "params": [None if (p is not None and math.isnan(p)) else p for p in params],
            }
        )


def _add_waypoints(
    items: _MissionItems,
    route: Route,
    wp_geo: NDArray[np.float64],
    *,
    heading: str,
    gimbal_command: int,
) -> None:
    """Per waypoint: speed change, NAV_WAYPOINT, yaw, gimbal pitch when it changes, distance
    trigger and photo."""
    pitch_now: float | None = None
    speed_now: float | None = None
    for w, g in zip(route.waypoints, wp_geo, strict=True):
        if w.speed_m_s is not None and w.speed_m_s != speed_now:
            items.add(MAV_CMD_DO_CHANGE_SPEED, [1, w.speed_m_s, -1, 0, 0, 0, 0])
            speed_now = w.speed_m_s
        yaw_deg = heading_deg_from_yaw(w.yaw) if (w.yaw is not None and heading == "yaw") else None
        items.add(
            MAV_CMD_NAV_WAYPOINT,
            [w.hold_s, 0, 0, yaw_deg, float(g[0]), float(g[1]), float(w.position_in_world[2])],
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
        )
        if yaw_deg is not None:
            items.add(MAV_CMD_CONDITION_YAW, [yaw_deg, 0, 0, 0, 0, 0, 0])
        if w.gimbal_pitch is not None and (
            pitch_now is None or abs(w.gimbal_pitch - pitch_now) > 1e-6
        ):
            pitch_deg = math.degrees(w.gimbal_pitch)
            if gimbal_command == MAV_CMD_DO_MOUNT_CONTROL:
                items.add(
                    gimbal_command, [pitch_deg, 0, 0, 0, 0, 0, MAV_MOUNT_MODE_MAVLINK_TARGETING]
                )
            else:
                items.add(gimbal_command, [pitch_deg, 0, math.nan, math.nan, 0, 0, 0])
            pitch_now = w.gimbal_pitch
        if w.trigger_distance_m is not None:
            items.add(MAV_CMD_DO_SET_CAM_TRIGG_DIST, [w.trigger_distance_m, 0, 1, 0, 0, 0, 0])
        if w.take_photo:
            items.add(MAV_CMD_IMAGE_START_CAPTURE, [0, 0, 1, 0, math.nan, math.nan, math.nan])


def _add_finish(items: _MissionItems, finish: str, last_geo: NDArray[np.float64]) -> None:
    """Land at the last waypoint or return to launch."""
    if finish == "land":
        items.add(
            MAV_CMD_NAV_LAND,
            [0, 0, 0, None, float(last_geo[0]), float(last_geo[1]), 0.0],
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
        )
    elif finish == "rtl":
        items.add(MAV_CMD_NAV_RETURN_TO_LAUNCH, [0, 0, 0, 0, 0, 0, 0])
    else:
        raise ValueError(f"finish must be 'rtl' or 'land', got {finish!r}")


def write_plan(route: Route, path: Path | str, **options: Any) -> Path:
    """Write a QGroundControl .plan file (see :func:`plan_document` for the options)."""
    p = Path(path)
    p.write_text(json.dumps(plan_document(route, **options), indent=2), encoding="utf-8")
    return p


def _photo_rows(route: Route) -> list[dict[str, float | int | None]]:
    shots = route_photos(route)
    if not shots:
        return []
    geo = _geo(route, np.array([s.position_in_world for s in shots]))
    rows: list[dict[str, float | int | None]] = []
    for i, (s, g) in enumerate(zip(shots, geo, strict=True)):
        rows.append(
            {
                "index": i + 1,
                "lat_deg": float(g[0]),
                "lon_deg": float(g[1]),
                "alt_m": float(s.position_in_world[2]),
                "heading_deg": None if s.yaw is None else heading_deg_from_yaw(s.yaw),
                "gimbal_pitch_deg": None
                if s.gimbal_pitch is None
                else math.degrees(s.gimbal_pitch),
            }
        )
    return rows


def write_csv(route: Route, path: Path | str, *, ceiling_m: float = DEFAULT_CEILING_M) -> Path:
    """One row per photo: index, lat_deg, lon_deg, alt_m (above take-off), heading_deg (compass),
    gimbal_pitch_deg (negative looks down)."""
    _check_heights(route, ceiling_m)
    p = Path(path)
    fields = ["index", "lat_deg", "lon_deg", "alt_m", "heading_deg", "gimbal_pitch_deg"]
    with p.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in _photo_rows(route):
            writer.writerow(
                {
                    k: ("" if v is None else (f"{v:.8f}" if k in ("lat_deg", "lon_deg") else
                                              (f"{v:.3f}" if isinstance(v, float) else v)))
                    for k, v in row.items()
                }
            )  # fmt: skip
    return p


def _path_lonlatalt(route: Route) -> list[list[float]]:
    geo = _geo(route, route.positions)
    return [[float(g[1]), float(g[0]), float(w.position_in_world[2])]
            for g, w in zip(geo, route.waypoints, strict=True)]  # fmt: skip


def write_geojson(route: Route, path: Path | str, *, ceiling_m: float = DEFAULT_CEILING_M) -> Path:
    """A FeatureCollection: the flight path (LineString, lon/lat/alt above take-off) and one
    Point per photo with its heading and gimbal pitch."""
    _check_heights(route, ceiling_m)
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": _path_lonlatalt(route)},
            "properties": {"name": route.name, "kind": "path", "length_m": route.length_m},
        }
    ]
    for row in _photo_rows(route):
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Point",
                    "coordinates": [row["lon_deg"], row["lat_deg"], row["alt_m"]],
                },
                "properties": {
                    "kind": "photo",
                    "index": row["index"],
                    "heading_deg": row["heading_deg"],
                    "gimbal_pitch_deg": row["gimbal_pitch_deg"],
                },
            }
        )
    p = Path(path)
    p.write_text(json.dumps({"type": "FeatureCollection", "features": features}, indent=1))
    return p


def write_kml(route: Route, path: Path | str, *, ceiling_m: float = DEFAULT_CEILING_M) -> Path:
    """Google Earth KML: the path as a LineString and the photos as placemarks (altitudes
    relative to the ground)."""
    _check_heights(route, ceiling_m)
    ns = "http://www.opengis.net/kml/2.2"
    ET.register_namespace("", ns)
    kml = ET.Element(f"{{{ns}}}kml")
    doc = ET.SubElement(kml, f"{{{ns}}}Document")
    ET.SubElement(doc, f"{{{ns}}}name").text = route.name
    pm = ET.SubElement(doc, f"{{{ns}}}Placemark")
    ET.SubElement(pm, f"{{{ns}}}name").text = f"{route.name} path"
    ls = ET.SubElement(pm, f"{{{ns}}}LineString")
    ET.SubElement(ls, f"{{{ns}}}altitudeMode").text = "relativeToGround"
    ET.SubElement(ls, f"{{{ns}}}coordinates").text = " ".join(
        f"{lon:.8f},{lat:.8f},{alt:.2f}" for lon, lat, alt in _path_lonlatalt(route)
    )
    folder = ET.SubElement(doc, f"{{{ns}}}Folder")
    ET.SubElement(folder, f"{{{ns}}}name").text = "photos"
    for row in _photo_rows(route):
        ph = ET.SubElement(folder, f"{{{ns}}}Placemark")
        ET.SubElement(ph, f"{{{ns}}}name").text = f"IMG {row['index']}"
        heading = row["heading_deg"]
        pitch = row["gimbal_pitch_deg"]
        ET.SubElement(ph, f"{{{ns}}}description").text = (
            f"heading {heading:.1f} deg, " if heading is not None else ""
        ) + (f"gimbal pitch {pitch:.1f} deg" if pitch is not None else "")
        pt = ET.SubElement(ph, f"{{{ns}}}Point")
        ET.SubElement(pt, f"{{{ns}}}altitudeMode").text = "relativeToGround"
        ET.SubElement(
            pt, f"{{{ns}}}coordinates"
        ).text = f"{row['lon_deg']:.8f},{row['lat_deg']:.8f},{row['alt_m']:.2f}"
    p = Path(path)
    ET.ElementTree(kml).write(p, encoding="utf-8", xml_declaration=True)
    return p


def export_route(
    route: Route, path: Path | str, *, ceiling_m: float = DEFAULT_CEILING_M, **plan_options: Any
) -> Path:
    """Write ``route`` in the format the file suffix names (.plan, .kml, .csv, .geojson); a
    route above ``ceiling_m`` is refused in every format."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".plan":
        return write_plan(route, p, ceiling_m=ceiling_m, **plan_options)
    if suffix == ".kml":
        return write_kml(route, p, ceiling_m=ceiling_m)
    if suffix == ".csv":
        return write_csv(route, p, ceiling_m=ceiling_m)
    if suffix in (".geojson", ".json"):
        return write_geojson(route, p, ceiling_m=ceiling_m)
    raise ValueError(
        f"cannot export to {p.name!r}: unknown suffix {suffix or '(none)'}; accepted: "
        + ", ".join(EXPORT_SUFFIXES)
    )


MAX_POLYGON_VERTICES = 100_000


def _find_ring(obj: Any, depth: int = 0) -> tuple[Any, str | None]:
    """The outer ring of the first Polygon (or a MultiPolygon's first polygon) in a GeoJSON
    object, else None and the geometry type found instead (for the message)."""
    if not isinstance(obj, dict) or depth > 2:
        return None, None
    kind = obj.get("type")
    if kind == "FeatureCollection":
        features = obj.get("features")
        other = None
        for f in features if isinstance(features, list) else []:
            ring, found = _find_ring(f, depth + 1)
            if ring is not None:
                return ring, None
            other = other or found
        return None, other
    if kind == "Feature":
        return _find_ring(obj.get("geometry"), depth + 1)
    coords = obj.get("coordinates")
    if kind == "Polygon" and isinstance(coords, list) and coords:
        return coords[0], None
    if kind == "MultiPolygon" and isinstance(coords, list) and coords:
        first = coords[0]
        if isinstance(first, list) and first:
            return first[0], None
    return None, kind if isinstance(kind, str) else None


def read_polygon_geojson(path: Path | str) -> NDArray[np.float64]:
    """The outer ring (N, 2) of the first Polygon in a GeoJSON file, as (lon, lat) degrees.

    Accepts a FeatureCollection, a Feature or a bare geometry (Polygon or MultiPolygon: its first
    polygon). Every problem (not a file, not UTF-8, not JSON, no polygon, a malformed or
    out-of-range position) is one ValueError naming the file.
    """
    p = Path(path)
    data = load_json(read_text_file(p, "polygon file"), p)
    ring, found = _find_ring(data)
    if ring is None:
        instead = f" (it holds a {found[:40]!r} geometry)" if found else ""
        raise ValueError(
            f"{p}: no Polygon found{instead}; accepted: a GeoJSON Polygon, MultiPolygon, Feature "
            "or FeatureCollection with one"
        )
    if not isinstance(ring, list) or not 3 <= len(ring) <= MAX_POLYGON_VERTICES:
        n = len(ring) if isinstance(ring, list) else 0
        raise ValueError(
            f"{p}: the polygon's outer ring must be a list of 3 to {MAX_POLYGON_VERTICES} "
            f"[lon, lat] positions, got {n}"
        )
    pts = np.empty((len(ring), 2))
    for i, c in enumerate(ring):
        ok = (
            isinstance(c, list)
            and 2 <= len(c) <= 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in c)
        )
        if not ok or not (abs(float(c[0])) <= 180 and abs(float(c[1])) <= 90):
            text = repr(c)
            raise ValueError(
                f"{p}: polygon position {i} {text[:40]} is not accepted; accepted: [lon, lat] "
                "numbers, lon from -180 to 180 and lat from -90 to 90 degrees"
            )
        pts[i] = (float(c[0]), float(c[1]))
    if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    distinct = len(np.unique(pts, axis=0))
    if distinct < 3:
        raise ValueError(f"{p}: the polygon needs at least 3 distinct vertices, got {distinct}")
    return pts

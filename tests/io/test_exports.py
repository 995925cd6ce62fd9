"""Exports: QGroundControl .plan files that MAVSDK's own importer parses, KML, CSV, GeoJSON."""

import asyncio
import csv
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mavlink_heartbeat import HeartbeatPeer, free_udp_port

from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.budget import route_photos
from orbitscan.core.planning.orbit import OrbitParams, plan_orbit
from orbitscan.core.planning.route import GeodeticOrigin, Route, Waypoint
from orbitscan.core.planning.survey import SurveyParams, plan_survey
from orbitscan.io.cameras import find_camera
from orbitscan.io.exports import (
    export_route,
    plan_document,
    read_polygon_geojson,
    write_csv,
    write_geojson,
    write_kml,
    write_plan,
)

ORIGIN = GeodeticOrigin(lat_deg=45.47, lon_deg=9.19, alt_m=120.0)
CAM = find_camera("phantom4").intrinsics


def _routes():
    orbit = plan_orbit(
        CAM,
        OrbitParams(object_radius_m=4, object_height_m=3.5, gsd_m=0.002, levels="auto"),
        origin=ORIGIN,
    ).route
    capped = plan_orbit(
        CAM,
        OrbitParams(
            object_radius_m=6,
            object_height_m=12,
            standoff_m=10,
            levels=3,
            top_cap=True,
            angle_step_rad=math.radians(15),
        ),
        origin=ORIGIN,
    ).route
    lshape = [(0, 0), (30, 0), (30, 10), (10, 10), (10, 25), (0, 25)]
    footprint = plan_orbit(
        CAM,
        OrbitParams(shape="polygon", standoff_m=8, object_height_m=6, side_overlap=0.7),
        footprint=lshape,
        origin=ORIGIN,
    ).route
    survey = plan_survey(
        CAM,
        [(0, 0), (120, 0), (140, 80), (0, 60)],
        SurveyParams(altitude_m=40, crosshatch=True, speed_m_s=6.0),
        origin=ORIGIN,
    ).route
    return {
        "orbit": (orbit, {}),
        "capped": (capped, {"heading": "roi", "gimbal_command": 1000, "finish": "land"}),
        "footprint": (footprint, {}),
        "survey": (survey, {}),
    }


async def _import_all(paths, port):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    out = {}
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=8.0)
        assert system is not None, "MAVSDK saw no heartbeat"
        mission_raw = MissionRawAsync(system)
        for name, path in paths.items():
            try:
                out[name] = await mission_raw.import_qgroundcontrol_mission(str(path))
            except Exception as exc:  # MissionRawError for files it cannot parse
                out[name] = exc
    return out


def test_mavsdk_imports_every_exported_plan(tmp_path):
    routes = _routes()
    paths = {}
    for name, (route, opts) in routes.items():
        paths[name] = write_plan(route, tmp_path / f"{name}.plan", **opts)
    # a control: the importer really parses (a truncated file is refused)
    broken = tmp_path / "broken.plan"
    broken.write_text(paths["orbit"].read_text()[:200])
    port = free_udp_port()
    with HeartbeatPeer(port, rate_hz=2.0):
        imported = asyncio.run(
            asyncio.wait_for(_import_all({**paths, "broken": broken}, port), timeout=30.0)
        )
    assert isinstance(imported.pop("broken"), Exception)
    for name, (route, _opts) in routes.items():
        doc = json.loads(paths[name].read_text())
        items = doc["mission"]["items"]
        got = imported[name].mission_items
        assert len(got) == len(items), name
        assert [it.command for it in got] == [it["command"] for it in items], name
        nav = [(it, mi) for it, mi in zip(items, got, strict=True) if it["command"] == 16]
        assert len(nav) == len(route.waypoints)
        geo = geodetic_from_enu(route.positions, route.origin)
        for (_it, mi), g, w in zip(nav, geo, route.waypoints, strict=True):
            assert mi.x == pytest.approx(g[0] * 1e7, abs=1.0)
            assert mi.y == pytest.approx(g[1] * 1e7, abs=1.0)
            assert mi.z == pytest.approx(w.position_in_world[2], abs=1e-3)
            assert mi.frame == 3
        captures = sum(1 for mi in got if mi.command == 2000)
        assert captures == sum(1 for w in route.waypoints if w.take_photo)
        commands = {mi.command for mi in got}
        assert got[0].command == 22
        if name == "capped":
            assert {201, 1000, 21} <= commands and 115 not in commands
        elif name == "survey":
            assert {206, 205, 178, 20} <= commands
            starts = [mi.param1 for mi in got if mi.command == 206 and mi.param1 > 0]
            assert len(starts) == sum(1 for w in route.waypoints if w.trigger_distance_m)
        else:
            assert {115, 205, 2000, 20} <= commands


def test_plan_document_items_in_order():
    route = _routes()["orbit"][0]
    doc = plan_document(route)
    cmds = [it["command"] for it in doc["mission"]["items"]]
    assert cmds[0] == 22 and cmds[-1] == 20
    # first waypoint: waypoint, yaw, gimbal, capture
    assert cmds[1:5] == [16, 115, 205, 2000]
    yaw_item = doc["mission"]["items"][2]
    w0 = route.waypoints[0]
    assert yaw_item["params"][0] == pytest.approx((90.0 - math.degrees(w0.yaw)) % 360.0)
    assert doc["mission"]["items"][3]["params"][0] == pytest.approx(math.degrees(w0.gimbal_pitch))
    json.dumps(doc, allow_nan=False)  # strict JSON: NaN written as null


def test_csv_kml_geojson_one_entry_per_photo(tmp_path):
    for name, (route, _) in _routes().items():
        shots = route_photos(route)
        assert shots, name
        rows = list(csv.DictReader(write_csv(route, tmp_path / f"{name}.csv").open()))
        assert len(rows) == len(shots)
        geo = geodetic_from_enu(np.array([s.position_in_world for s in shots]), route.origin)
        assert float(rows[0]["lat_deg"]) == pytest.approx(geo[0, 0], abs=1e-7)
        assert float(rows[-1]["lon_deg"]) == pytest.approx(geo[-1, 1], abs=1e-7)
        assert set(rows[0]) == {
            "index",
            "lat_deg",
            "lon_deg",
            "alt_m",
            "heading_deg",
            "gimbal_pitch_deg",
        }
        kml = ET.parse(write_kml(route, tmp_path / f"{name}.kml"))
        ns = {"k": "http://www.opengis.net/kml/2.2"}
        assert len(kml.findall(".//k:Point", ns)) == len(shots)
        line = kml.find(".//k:LineString/k:coordinates", ns).text.split()
        assert len(line) == len(route.waypoints)
        gj = json.loads(write_geojson(route, tmp_path / f"{name}.geojson").read_text())
        kinds = [f["properties"]["kind"] for f in gj["features"]]
        assert kinds.count("photo") == len(shots) and kinds.count("path") == 1


def test_survey_photo_rows_follow_trigger_distance():
    plan = plan_survey(
        CAM,
        [(0, 0), (100, 0), (100, 50), (0, 50)],
        SurveyParams(altitude_m=30, turnaround_m=5),
        origin=ORIGIN,
    )
    shots = route_photos(plan.route)
    p = np.array([s.position_in_world for s in shots])
    first_line = p[np.isclose(p[:, 1], p[0, 1])]
    gaps = np.diff(first_line[:, 0])
    assert np.allclose(np.abs(gaps), plan.trigger_distance_m, atol=1e-6)
    assert first_line[:, 0].min() >= -1e-6 and first_line[:, 0].max() <= 100 + 1e-6


def test_export_by_suffix_and_bad_suffix(tmp_path):
    route = _routes()["orbit"][0]
    for suffix in (".plan", ".kml", ".csv", ".geojson"):
        assert export_route(route, tmp_path / f"r{suffix}").stat().st_size > 100
    with pytest.raises(ValueError, match=r"accepted: \.plan, \.kml, \.csv, \.geojson"):
        export_route(route, tmp_path / "r.gpx")


def test_read_polygon_geojson(tmp_path):
    ring = [[9.19, 45.47], [9.191, 45.47], [9.191, 45.471], [9.19, 45.47]]
    f = tmp_path / "a.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [ring]}}
    ]}))  # fmt: skip
    pts = read_polygon_geojson(f)
    assert pts.shape == (3, 2) and pts[1].tolist() == [9.191, 45.47]
    bad = tmp_path / "b.geojson"
    bad.write_text(json.dumps({"type": "Point", "coordinates": [9, 45]}))
    with pytest.raises(ValueError, match="no Polygon"):
        read_polygon_geojson(bad)
    with pytest.raises(ValueError, match="does not exist"):
        read_polygon_geojson(tmp_path / "missing.geojson")


def test_every_format_refuses_a_route_above_the_ceiling(tmp_path):
    route = Route(
        waypoints=(
            Waypoint(position_in_world=(0.0, 0.0, 30.0), take_photo=True),
            Waypoint(position_in_world=(50.0, 0.0, 130.0), take_photo=True),
        ),
        origin=GeodeticOrigin(lat_deg=45.0, lon_deg=9.0),
    )
    for suffix in (".plan", ".kml", ".csv", ".geojson"):
        path = tmp_path / f"r{suffix}"
        with pytest.raises(ValueError, match=r"flies up to 130\.0 m, above the ceiling of 120 m"):
            export_route(route, path)
        assert not path.exists()
        assert export_route(route, path, ceiling_m=150).stat().st_size > 0
    with pytest.raises(ValueError, match="ceiling_m must be a finite height"):
        export_route(route, tmp_path / "r.csv", ceiling_m=float("nan"))
    with pytest.raises(ValueError, match="cruise_speed_m_s must be a finite speed"):
        export_route(route, tmp_path / "r.plan", ceiling_m=150, cruise_speed_m_s=float("inf"))


def test_polygon_of_repeated_points_is_refused(tmp_path):
    f = tmp_path / "same.geojson"
    f.write_text(json.dumps({"type": "Polygon", "coordinates": [[[9, 45]] * 5]}))
    with pytest.raises(ValueError, match="at least 3 distinct vertices, got 1"):
        read_polygon_geojson(f)

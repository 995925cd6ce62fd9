"""Reading obstacle worlds (TOML, GeoJSON) and Moving AI files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.avoid.world import Cylinder, Prism
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.io.obstacles import read_movingai, read_world

WORLD_TOML = """
name = "yard"
margin_m = 2.5
z_min_m = 3
z_max_m = 100
bounds_m = [0, 0, 80, 60]
[origin]
lat_deg = 45.5
lon_deg = 9.2
[[obstacles]]
type = "tower"
center_m = [20, 30]
radius_m = 1.2
height_m = 40
[[obstacles]]
type = "house"
center_m = [50, 20]
size_m = [12, 8]
height_m = 7
"""


def test_read_world_toml(tmp_path: Path) -> None:
    p = tmp_path / "w.toml"
    p.write_text(WORLD_TOML)
    w = read_world(p)
    assert w.name == "yard" and w.margin_m == 2.5 and w.bounds_xy_m == (0, 0, 80, 60)
    assert w.origin.lat_deg == 45.5
    assert isinstance(w.obstacles[0], Cylinder) and isinstance(w.obstacles[1], Prism)


def test_read_world_geojson_converts_lonlat_to_enu(tmp_path: Path) -> None:
    origin = GeodeticOrigin(lat_deg=45.0, lon_deg=9.0)
    tower = geodetic_from_enu([[50.0, 20.0, 0.0]], origin)[0]
    corners = geodetic_from_enu(
        [[0, 40, 0], [10, 40, 0], [10, 50, 0], [0, 50, 0], [0, 40, 0]], origin
    )
    data = {
        "type": "FeatureCollection",
        "orbitscan": {"margin_m": 3, "origin": {"lat_deg": 45.0, "lon_deg": 9.0}},
        "features": [
            {
                "type": "Feature",
                "properties": {"radius_m": 2, "height_m": 30, "name": "mast"},
                "geometry": {"type": "Point", "coordinates": [tower[1], tower[0]]},
            },
            {
                "type": "Feature",
                "properties": {"height_m": 8},
                "geometry": {"type": "Polygon", "coordinates": [[[c[1], c[0]] for c in corners]]},
            },
        ],
    }
    p = tmp_path / "w.geojson"
    p.write_text(json.dumps(data))
    w = read_world(p)
    mast, house = w.obstacles
    assert isinstance(mast, Cylinder) and mast.center_xy_m == pytest.approx((50, 20), abs=1e-3)
    assert isinstance(house, Prism) and len(house.footprint_xy_m) == 4
    assert house.footprint_xy_m[2] == pytest.approx((10, 50), abs=1e-3)
    assert w.margin_m == 3


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("bad.toml", "margin_m = [", "not valid TOML"),
        (
            "bad.toml",
            "[[obstacles]]\ntype = 'tower'\ncenter_m = [1, 2]\nheight_m = 5\n",
            "missing 'radius_m'",
        ),
        ("bad.geojson", "{", "not valid JSON"),
        ("bad.geojson", '{"type": "Feature"}', "FeatureCollection"),
        ("bad.txt", "x", "unknown suffix"),
    ],
)
def test_malformed_world_files(tmp_path: Path, name: str, text: str, match: str) -> None:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_world(p)


def test_missing_world_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        read_world(tmp_path / "nope.toml")


def test_read_movingai(tmp_path: Path) -> None:
    (tmp_path / "m.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    (tmp_path / "m.map.scen").write_text("version 1\n0\tm.map\t3\t2\t0\t1\t2\t1\t2.82842712\n")
    grid, scen = read_movingai(tmp_path / "m.map", tmp_path / "m.map.scen")
    assert grid.free.shape == (2, 3) and len(scen) == 1

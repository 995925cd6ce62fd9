"""Bad input files of the planners: world TOML/GeoJSON, survey polygons, Moving AI maps and
scenarios. Every problem is one ValueError naming the file; random bytes and truncated copies
never raise anything else."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orbitscan.io.exports import read_polygon_geojson
from orbitscan.io.obstacles import read_movingai, read_world
from orbitscan.io.textfile import read_text_file

WORLD_TOML = """name = "yard"
margin_m = 2.5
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
type = "polygon"
footprint_m = [[50, 10], [60, 10], [55, 20]]
height_m = 7
"""
WORLD_GEOJSON = json.dumps(
    {
        "type": "FeatureCollection",
        "orbitscan": {"margin_m": 2.0, "origin": {"lat_deg": 45.0, "lon_deg": 9.0}},
        "features": [
            {"type": "Feature", "properties": {"radius_m": 1, "height_m": 20},
             "geometry": {"type": "Point", "coordinates": [9.0002, 45.0002]}},
            {"type": "Feature", "properties": {"height_m": 8},
             "geometry": {"type": "Polygon", "coordinates": [[[9.0004, 45.0], [9.0005, 45.0],
                                                              [9.0005, 45.0001], [9.0004, 45.0]]]}},
        ],
    }
)  # fmt: skip
POLYGON = json.dumps(
    {"type": "Polygon", "coordinates": [[[9.19, 45.47], [9.191, 45.47], [9.191, 45.471]]]}
)
MAP = "type octile\nheight 3\nwidth 4\nmap\n.@..\n.T..\n....\n"
SCEN = "version 1\n0\tm.map\t4\t3\t0\t0\t3\t0\t6.41421356\n"


def _write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8")
    return p


def test_the_valid_files_read(tmp_path: Path) -> None:
    assert len(read_world(_write(tmp_path, "w.toml", WORLD_TOML)).obstacles) == 2
    assert len(read_world(_write(tmp_path, "w.geojson", WORLD_GEOJSON)).obstacles) == 2
    assert read_polygon_geojson(_write(tmp_path, "a.geojson", POLYGON)).shape == (3, 2)
    grid, scen = read_movingai(_write(tmp_path, "m.map", MAP), _write(tmp_path, "m.scen", SCEN))
    assert grid.free.shape == (3, 4) and len(scen) == 1


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("w.toml", b"name = '\xff\xfe'\n", r"w\.toml is not UTF-8 text"),
        ("w.toml", WORLD_TOML[:100], r"w\.toml: not valid TOML"),
        ("w.toml", "a = " + "[" * 50_000 + "]" * 50_000, "nested too deeply"),
        ("w.toml", "[[obstacles]]\ntype='tower'\ncenter_m=[1,2]\nradius_m=inf\nheight_m=5\n",
         "radius_m must be a number, not NaN or infinite"),
        ("w.toml", "[[obstacles]]\ntype='tower'\ncenter_m=[nan,2]\nradius_m=1\nheight_m=5\n",
         r"obstacles\[0\]: center_m must be \[x, y\], two finite numbers"),
        ("w.toml", "bounds_m = [0, 0, 1e9, 1e9]\n", r"w\.toml: bounds_m .* within \+-50000 m"),
        ("w.toml", "[[obstacles]]\ntype='tower'\ncenter_m=[1e6,2]\nradius_m=1\nheight_m=5\n",
         r"w\.toml: obstacles\[0\]: .*center_m must be .* within \+-50000 m"),
        ("w.toml", "[[obstacles]]\ntype='tower'\ncenter_m=[1,2]\nradius_m=1\nheight_m=1e5\n",
         r"obstacles\[0\]: .*height_m must be above 0 and at most 1000 m"),
        ("w.toml", "z_max_m = 1000\n", "z_max_m <= 500"),
        ("w.toml", "margin_m = 1e4\n", "margin_m must be from 0 to 100 m"),
        ("w.toml", "[origin]\nlat_deg = 95\nlon_deg = 0\n", r"w\.toml: origin: lat_deg"),
        ("w.toml", "[origin]\nlat_deg = 45\nlon_deg = 9\nheight = 3\n", "unknown origin key"),
        ("w.toml", "name = {a = 1}\n", "name must be a text"),
        ("w.toml", "[[obstacles]]\ntype='polygon'\nfootprint_m=[[0,0],[1,0],'x']\nheight_m=5\n",
         r"obstacles\[0\]: footprint_m: corner 2 must be \[x, y\]"),
        ("w.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"geometry": {"type": "Point", "coordinates": [9.0]}, "properties": {}}]}',
         r"features\[0\]: a position must be \[lon, lat\]"),
        ("w.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"geometry": {"type": "Point", "coordinates": [200, 45]}, "properties": {}}]}',
         "lon from -180 to 180"),
        ("w.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"geometry": {"type": "Point", "coordinates": [NaN, 45]}, "properties": {}}]}',
         "lon from -180 to 180"),
        ("w.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"geometry": {"type": "LineString", "coordinates": [[9, 45], [9.1, 45]]}}]}',
         "geometry 'LineString' not supported"),
        ("w.geojson", '{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"geometry": {"type": "Polygon", "coordinates": "x"}}]}', "list of rings"),
        ("w.geojson", '{"type": "FeatureCollection", "features": {}}', "'features' must be a list"),
        ("w.geojson", WORLD_GEOJSON[:80], r"w\.geojson: not valid JSON"),
        ("w.geojson", "[" * 100_000, "nested too deeply"),
        ("w.txt", "x", "unknown suffix"),
    ],
)  # fmt: skip
def test_bad_world_files(tmp_path: Path, name: str, content: str | bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        read_world(_write(tmp_path, name, content))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"\x89PNG\r\n\x1a\n", r"a\.geojson is not UTF-8 text"),
        (POLYGON[:40], r"a\.geojson: not valid JSON"),
        ('{"type": "Point", "coordinates": [9, 45]}', "no Polygon found .*'Point'"),
        ('{"type": "Polygon", "coordinates": [[["a", 1], [2, 3], [4, 5]]]}', "position 0"),
        ('{"type": "Polygon", "coordinates": [[[9, 45], [9, NaN], [9.1, 45]]]}', "position 1"),
        ('{"type": "Polygon", "coordinates": [[[9, 45], [9, 95], [9.1, 45]]]}', "lat from -90"),
        ('{"type": "Polygon", "coordinates": [[[9, 45], [9.1, 45]]]}', "3 to 100000"),
        ('{"type": "Polygon", "coordinates": 5}', "no Polygon found"),
        ('{"type": "MultiPolygon", "coordinates": [[]]}', "no Polygon found"),
        ('{"type": "Feature", "geometry": null}', "no Polygon found"),
        ("[]", "no Polygon found"),
    ],
)
def test_bad_polygon_files(tmp_path: Path, content: str | bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        read_polygon_geojson(_write(tmp_path, "a.geojson", content))


def test_text_file_kind_and_size(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="is not a file"):
        read_text_file(tmp_path, "world file")
    with pytest.raises(ValueError, match="does not exist"):
        read_text_file(tmp_path / "nope.toml", "world file")
    big = _write(tmp_path, "big.toml", "x" * 2000)
    with pytest.raises(ValueError, match=r"big\.toml is 0\.0 MiB; accepted: at most"):
        read_text_file(big, "world file", max_bytes=1000)


@pytest.mark.parametrize(
    ("map_text", "scen_text", "match"),
    [
        ("type octile\nheight 99999\nwidth 99999\nmap\n..\n", SCEN,
         r"m\.map: a 99999 x 99999 map is not accepted; accepted: width and height from 1 to 4096"),
        ("type octile\nheight 0\nwidth 4\nmap\n", SCEN, "a 4 x 0 map is not accepted"),
        (MAP, "version 1\n0\tm.map\t4\t3\t0\t0\t9\t0\t6\n", r"m\.scen:2: goal \(9, 0\) is outside"),
        (MAP, "version 1\n0\tm.map\t4\t3\t0\t0\t3\t0\tnan\n", "optimal length nan is not accepted"),
        (MAP, "version 1\n0\tm.map\t4\t3\t0\t0\t3\t0\tinf\n", "optimal length inf is not accepted"),
        (MAP, "version 1\n0\tm.map\t-4\t3\t0\t0\t3\t0\t6\n", "map size -4 x 3 is not accepted"),
        (MAP.replace(".T..", ".T.\u00e9"), SCEN, "unknown terrain 'é' at row 1, column 3"),
    ],
)  # fmt: skip
def test_bad_movingai_files(tmp_path: Path, map_text: str, scen_text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        read_movingai(_write(tmp_path, "m.map", map_text), _write(tmp_path, "m.scen", scen_text))


_VALID = {"w.toml": WORLD_TOML, "w.geojson": WORLD_GEOJSON, "a.geojson": POLYGON, "m.map": MAP,
          "m.scen": SCEN}  # fmt: skip


def _read(path: Path, tmp_path: Path) -> None:
    if path.name == "a.geojson":
        read_polygon_geojson(path)
    elif path.suffix in (".toml", ".geojson"):
        read_world(path)
    elif path.suffix == ".map":
        read_movingai(path, _write(tmp_path, "ok.scen", SCEN))
    else:
        read_movingai(_write(tmp_path, "ok.map", MAP), path)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    name=st.sampled_from(sorted(_VALID)),
    cut=st.floats(0.0, 1.0),
    noise=st.binary(max_size=40),
    mode=st.sampled_from(["truncate", "insert", "bytes"]),
)
def test_random_and_truncated_files_give_value_errors_only(
    tmp_path: Path, name: str, cut: float, noise: bytes, mode: str
) -> None:
    """Truncated copies, copies with random bytes inserted and pure random bytes: either the
    file still reads or it is a ValueError (which the CLI prints as one line)."""
    valid = _VALID[name].encode()
    at = int(cut * len(valid))
    content = {
        "truncate": valid[:at],
        "insert": valid[:at] + noise + valid[at:],
        "bytes": noise,
    }[mode]
    path = _write(tmp_path, name, content)
    try:
        _read(path, tmp_path)
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc)

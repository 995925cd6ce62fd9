"""Read obstacle worlds (TOML or GeoJSON) and Moving AI benchmark files."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.planning.avoid.world import World, world_from_mapping
from orbitscan.core.planning.movingai import MovingAIMap, Scenario, parse_map, parse_scenarios
from orbitscan.core.planning.route import GeodeticOrigin

__all__ = ["read_movingai", "read_world", "world_from_geojson"]


def _read_text(path: Path, what: str) -> str:
    if not path.is_file():
        raise ValueError(f"{what} {path} does not exist")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {what} {path}: {exc}") from exc


def read_world(path: Path | str) -> World:
    """Read a world file: ``.toml`` (see
    :func:`orbitscan.core.planning.avoid.world.world_from_mapping`) or ``.geojson`` / ``.json``
    (see :func:`world_from_geojson`)."""
    p = Path(path)
    text = _read_text(p, "world file")
    suffix = p.suffix.lower()
    if suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{p}: not valid TOML ({exc})") from exc
        return world_from_mapping(data, source=str(p))
    if suffix in (".geojson", ".json"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{p}: not valid JSON ({exc})") from exc
        return world_from_geojson(data, source=str(p))
    raise ValueError(f"world file {p.name!r}: unknown suffix; accepted: .toml, .geojson, .json")


def world_from_geojson(data: Any, *, source: str = "geojson") -> World:
    """A world from a GeoJSON FeatureCollection in WGS84 (lon, lat).

    A Point feature is a tower/pole (properties ``radius_m``, ``height_m``, optional ``name``); a
    Polygon feature is a house/building (``height_m``). World settings (``margin_m``,
    ``z_min_m``, ``z_max_m``, ``origin`` = {lat_deg, lon_deg, alt_m}) may sit in a top-level
    ``"orbitscan"`` member; without an origin, the first feature's first coordinate is used.
    """
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise ValueError(f"{source}: expected a GeoJSON FeatureCollection")
    features = data.get("features")
    if not isinstance(features, list):
        raise ValueError(f"{source}: 'features' must be a list")
    settings = data.get("orbitscan", {})
    if not isinstance(settings, dict):
        raise ValueError(f"{source}: 'orbitscan' must be an object of world settings")
    origin_d = settings.get("origin")
    lonlat_first = None
    parsed: list[tuple[str, dict[str, Any], Any]] = []
    for i, f in enumerate(features):
        where = f"{source}: features[{i}]"
        if not isinstance(f, dict) or not isinstance(f.get("geometry"), dict):
            raise ValueError(f"{where}: expected a Feature with a geometry")
        geom = f["geometry"]
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise ValueError(f"{where}: properties must be an object")
        gtype = geom.get("type")
        coords = geom.get("coordinates")
        try:
            if gtype == "Point":
                pts = np.asarray(coords, dtype=float).reshape(1, -1)[:, :2]
            elif gtype == "Polygon":
                pts = np.asarray(coords[0], dtype=float).reshape(
                    -1, 2 if len(coords[0][0]) == 2 else 3
                )[:, :2]
            else:
                raise ValueError(f"{where}: geometry {gtype!r} not supported; use Point or Polygon")
        except (TypeError, IndexError) as exc:
            raise ValueError(f"{where}: malformed coordinates") from exc
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"{where}: coordinates must be finite numbers")
        if lonlat_first is None:
            lonlat_first = pts[0]
        parsed.append((gtype, props, pts))
    if origin_d is None:
        if lonlat_first is None:
            origin_d = {"lat_deg": 0.0, "lon_deg": 0.0}
        else:
            origin_d = {"lat_deg": float(lonlat_first[1]), "lon_deg": float(lonlat_first[0])}
    if not isinstance(origin_d, dict):
        raise ValueError(f"{source}: origin must be an object with lat_deg, lon_deg, alt_m")
    origin = GeodeticOrigin(
        lat_deg=float(origin_d.get("lat_deg", 0.0)),
        lon_deg=float(origin_d.get("lon_deg", 0.0)),
        alt_m=float(origin_d.get("alt_m", 0.0)),
    )
    obstacles: list[dict[str, Any]] = []
    for i, (gtype, props, pts) in enumerate(parsed):
        enu = enu_from_geodetic(np.column_stack([pts[:, 1], pts[:, 0]]), origin)[:, :2]
        entry: dict[str, Any] = {
            k: v for k, v in props.items() if k in ("name", "height_m", "radius_m")
        }
        entry.setdefault("name", f"feature {i}")
        if gtype == "Point":
            entry["type"] = "cylinder"
            entry["center_m"] = [float(enu[0, 0]), float(enu[0, 1])]
        else:
            ring = enu
            if len(ring) > 1 and math.dist(ring[0], ring[-1]) < 1e-6:
                ring = ring[:-1]
            entry.pop("radius_m", None)
            entry["type"] = "polygon"
            entry["footprint_m"] = ring.tolist()
        obstacles.append(entry)
    mapping = {k: v for k, v in settings.items() if k != "origin"}
    mapping["obstacles"] = obstacles
    mapping["origin"] = {
        "lat_deg": origin.lat_deg,
        "lon_deg": origin.lon_deg,
        "alt_m": origin.alt_m,
    }
    return world_from_mapping(mapping, source=source)


def read_movingai(
    map_path: Path | str, scen_path: Path | str
) -> tuple[MovingAIMap, tuple[Scenario, ...]]:
    """Read a Moving AI ``.map`` and its ``.scen`` file."""
    mp, sp = Path(map_path), Path(scen_path)
    grid = parse_map(_read_text(mp, "map file"), name=mp.name)
    scen = parse_scenarios(_read_text(sp, "scenario file"), name=sp.name)
    return grid, scen

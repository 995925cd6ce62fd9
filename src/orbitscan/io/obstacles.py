"""Read obstacle worlds (TOML or GeoJSON) and Moving AI benchmark files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.planning.avoid.world import (
    MAX_CORNERS,
    MAX_OBSTACLES,
    World,
    world_from_mapping,
)
from orbitscan.core.planning.movingai import MovingAIMap, Scenario, parse_map, parse_scenarios
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.io.textfile import load_json, load_toml, read_text_file

__all__ = ["read_movingai", "read_world", "world_from_geojson"]


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_world(path: Path | str) -> World:
    """Read a world file: ``.toml`` (see
    :func:`orbitscan.core.planning.avoid.world.world_from_mapping`) or ``.geojson`` / ``.json``
    (see :func:`world_from_geojson`). Any problem is one ValueError naming the file."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".geojson", ".json"):
        raise ValueError(f"world file {p.name!r}: unknown suffix; accepted: .toml, .geojson, .json")
    text = read_text_file(p, "world file")
    if suffix == ".toml":
        return world_from_mapping(load_toml(text, p), source=str(p))
    return world_from_geojson(load_json(text, p), source=str(p))


def _lonlat(c: Any, where: str) -> tuple[float, float]:
    """One GeoJSON position: [lon, lat] or [lon, lat, alt], numbers within range."""
    if (
        not isinstance(c, list)
        or not 2 <= len(c) <= 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in c)
    ):
        raise ValueError(f"{where}: a position must be [lon, lat] or [lon, lat, alt] numbers, "
                         f"got {_short(c)}")  # fmt: skip
    lon, lat = float(c[0]), float(c[1])
    if not (math.isfinite(lon) and math.isfinite(lat) and abs(lon) <= 180 and abs(lat) <= 90):
        raise ValueError(
            f"{where}: position {_short(c)} is not accepted; accepted: lon from -180 to 180 and "
            "lat from -90 to 90 degrees"
        )
    return (lon, lat)


def _feature_points(f: Any, where: str) -> tuple[str, dict[str, Any], NDArray[np.float64]]:
    """A Point or Polygon feature: its type, properties and (lon, lat) points (N, 2)."""
    if not isinstance(f, dict) or not isinstance(f.get("geometry"), dict):
        raise ValueError(f"{where}: expected a Feature with a geometry")
    geom = f["geometry"]
    props = f.get("properties") or {}
    if not isinstance(props, dict):
        raise ValueError(f"{where}: properties must be an object")
    gtype, coords = geom.get("type"), geom.get("coordinates")
    if gtype == "Point":
        return gtype, props, np.array([_lonlat(coords, where)])
    if gtype != "Polygon":
        raise ValueError(f"{where}: geometry {_short(gtype)} not supported; use Point or Polygon")
    if not isinstance(coords, list) or not coords or not isinstance(coords[0], list):
        raise ValueError(f"{where}: a Polygon's coordinates must be a list of rings")
    ring = coords[0]
    if not 3 <= len(ring) <= MAX_CORNERS + 1:
        raise ValueError(
            f"{where}: a Polygon's outer ring needs 3 to {MAX_CORNERS} positions, got {len(ring)}"
        )
    return gtype, props, np.array([_lonlat(c, where) for c in ring])


def _origin(settings: dict[str, Any], first: NDArray[np.float64] | None, source: str) -> Any:
    """The ENU origin: ``orbitscan.origin`` or the first feature's first position."""
    origin_d = settings.get("origin")
    if origin_d is None:
        lon, lat = (0.0, 0.0) if first is None else (float(first[0]), float(first[1]))
        return GeodeticOrigin(lat_deg=lat, lon_deg=lon)
    if not isinstance(origin_d, dict):
        raise ValueError(f"{source}: origin must be an object with lat_deg, lon_deg, alt_m")
    # the core parser checks every field (types, ranges, unknown keys) and names the file
    return world_from_mapping({"origin": origin_d}, source=source).origin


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
    if not isinstance(features, list) or len(features) > MAX_OBSTACLES:
        raise ValueError(f"{source}: 'features' must be a list of at most {MAX_OBSTACLES}")
    settings = data.get("orbitscan", {})
    if not isinstance(settings, dict):
        raise ValueError(f"{source}: 'orbitscan' must be an object of world settings")
    parsed = [_feature_points(f, f"{source}: features[{i}]") for i, f in enumerate(features)]
    origin = _origin(settings, parsed[0][2][0] if parsed else None, source)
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
    grid = parse_map(read_text_file(mp, "map file"), name=mp.name)
    scen = parse_scenarios(read_text_file(sp, "scenario file"), name=sp.name)
    return grid, scen

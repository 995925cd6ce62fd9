"""Files of a marker layout (`orbitscan plan markers`): the balls as CSV or GeoJSON, a top view."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.markers import MarkerLayout
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.figures import load_pyplot, save_figure

__all__ = ["LAYOUT_SUFFIXES", "plot_marker_layout", "write_marker_layout"]

LAYOUT_SUFFIXES = (".csv", ".geojson")


def write_marker_layout(layout: MarkerLayout, origin: GeodeticOrigin, path: Path) -> None:
    """The balls, one row (CSV: index, east, north, lat, lon, diameter) or one Point (GeoJSON)
    each; the suffix picks the format."""
    lla = geodetic_from_enu(np.c_[layout.balls_xy, np.zeros(len(layout.balls_xy))], origin)
    if path.suffix.lower() == ".csv":
        rows = ["index,east_m,north_m,lat_deg,lon_deg,diameter_m"]
        for i, ((x, y), (lat, lon, _h)) in enumerate(zip(layout.balls_xy, lla, strict=True)):
            rows.append(f"{i},{x:.3f},{y:.3f},{lat:.8f},{lon:.8f},{layout.diameter_m:.3f}")
        text = "\n".join(rows) + "\n"
    elif path.suffix.lower() == ".geojson":
        features = [
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]},
                "properties": {"index": i, "diameter_m": layout.diameter_m},
            }
            for i, (lat, lon, _h) in enumerate(lla)
        ]
        text = json.dumps({"type": "FeatureCollection", "features": features}, indent=1)
    else:
        raise ValueError(f"{path}: unknown layout format; accepted: {', '.join(LAYOUT_SUFFIXES)}")
    write_text_atomic(path, text)


def plot_marker_layout(layout: MarkerLayout, object_xy: np.ndarray | None, path: Path) -> None:
    """Top view: the object, the orbit's camera positions and the balls, numbered."""
    plt = load_pyplot()
    fig, ax = plt.subplots(figsize=(6, 6), dpi=110)
    if object_xy is not None and len(object_xy):
        ring = np.vstack([object_xy, object_xy[:1]])
        ax.fill(ring[:, 0], ring[:, 1], color="0.8", label="object")
    v = np.vstack([layout.views_xyz[:, :2], layout.views_xyz[:1, :2]])
    ax.plot(v[:, 0], v[:, 1], "-", color="tab:blue", lw=1, label="orbit")
    ax.scatter(layout.balls_xy[:, 0], layout.balls_xy[:, 1], s=40, color="tab:red", zorder=3,
               label=f"{layout.count} balls, {layout.diameter_m * 100:.0f} cm")  # fmt: skip
    for i, (x, y) in enumerate(layout.balls_xy):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"balls in view: {layout.min_visible} to {int(layout.visible.max())} per shot")
    ax.legend(loc="upper right", fontsize=7)
    save_figure(fig, path)

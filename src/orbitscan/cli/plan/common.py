"""What the `orbitscan plan` verbs share: option help texts, GSD / overlap / origin parsing, the
polygon file in ENU, the flight-budget rows and the export and plot files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from orbitscan.cli.common import CliError, console, parse_length_m, parse_xy
from orbitscan.core.camera import CameraSpec
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.planning.budget import FlightBudget
from orbitscan.core.planning.route import GeodeticOrigin, Route

__all__ = [
    "CAMERAS_FILE_HELP",
    "CAMERA_HELP",
    "EXPORT_HELP",
    "budget_json",
    "budget_rows",
    "export_and_plot",
    "parse_fraction",
    "parse_gsd",
    "parse_origin",
    "positive_length",
    "print_table",
    "read_polygon_enu",
]

CAMERA_HELP = "Camera key from `orbitscan cameras` (e.g. phantom4, mavic3e, sony_qx1)."
CAMERAS_FILE_HELP = "Extra camera TOML file merged into the database."
EXPORT_HELP = "Write the route to FILE; the suffix picks the format: .plan, .kml, .csv, .geojson."


def positive_length(text: str, what: str) -> float:
    value = parse_length_m(text, what=what)
    if not value > 0:
        raise CliError(f"{what} must be > 0, got {text!r}; use e.g. 2mm, 1.5cm, 0.02m")
    return value


def parse_gsd(text: str, what: str = "--gsd") -> float:
    return positive_length(text, what)


def parse_fraction(value: float, what: str) -> float:
    """Overlaps may be given as 0.7 or 70."""
    f = value / 100.0 if value > 1.0 else value
    if not 0.0 <= f < 1.0:
        raise CliError(
            f"{what} must be a fraction in [0, 1) or a percentage below 100, got {value}"
        )
    return f


def print_table(title: str, rows: list[tuple[str, str]]) -> None:
    table = Table(title=title, show_header=False)
    table.add_column("quantity", style="bold")
    table.add_column("value")
    for k, v in rows:
        table.add_row(k, v)
    console.print(table)


def budget_rows(b: FlightBudget) -> list[tuple[str, str]]:
    rows = [
        ("photos", f"{b.photos}"),
        ("flight distance", f"{b.distance_m:.0f} m"),
        ("flight time", f"{b.time_s / 60:.1f} min"),
        ("battery use", f"{b.battery_fraction:.0%} of one battery ({b.energy_wh:.1f} Wh)"),
    ]
    if b.warning:
        rows.append(("batteries", f"{b.batteries}"))
        rows.append(("[red]warning[/red]", b.warning))
    return rows


def budget_json(b: FlightBudget) -> dict[str, Any]:
    return {
        "photos": b.photos,
        "distance_m": b.distance_m,
        "time_s": b.time_s,
        "energy_wh": b.energy_wh,
        "battery_fraction": b.battery_fraction,
        "batteries": b.batteries,
        "one_battery": b.one_battery,
        "split_after_waypoint": b.split_after,
        "split_points": list(b.split_points),
        "warning": b.warning,
    }


def read_polygon_enu(
    path: Path, origin: GeodeticOrigin | None
) -> tuple[np.ndarray, GeodeticOrigin]:
    """Polygon file (lon/lat) -> ENU vertices and the origin (the given one or its centroid)."""
    from orbitscan.io.exports import read_polygon_geojson

    lonlat = read_polygon_geojson(path)
    if origin is None:
        lat0, lon0 = float(lonlat[:, 1].mean()), float(lonlat[:, 0].mean())
        origin = GeodeticOrigin(lat_deg=lat0, lon_deg=lon0)
    enu = enu_from_geodetic(np.stack([lonlat[:, 1], lonlat[:, 0]], axis=1), origin)
    return enu[:, :2], origin


def parse_origin(center: str | None) -> GeodeticOrigin | None:
    if center is None:
        return None
    lat, lon = parse_xy(center, what="--center")
    try:
        return GeodeticOrigin(lat_deg=lat, lon_deg=lon)
    except ValueError as exc:
        raise CliError(f"--center {center!r}: {exc}; use LAT,LON in degrees") from exc


def export_and_plot(
    route: Route,
    export: Path | None,
    plot: Path | None,
    spec: CameraSpec,
    plan_options: dict[str, Any],
    **plot_kw: Any,
) -> dict[str, str]:
    out: dict[str, str] = {}
    if export is not None:
        from orbitscan.io.exports import export_route

        opts = plan_options if export.suffix.lower() == ".plan" else {}
        out["export"] = str(export_route(route, export, **opts))
    if plot is not None:
        from orbitscan.io.plan_plots import plot_plan

        top, three = plot_plan(route, plot, camera=spec.intrinsics, **plot_kw)
        out["plot"] = str(top)
        out["plot_3d"] = str(three)
    return out

"""What the `orbitscan plan` verbs share: option help texts, GSD / overlap / origin parsing, the
polygon file in ENU, the flight-budget rows and the export and plot files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import shapely
from rich.table import Table

from orbitscan.cli.common import CliError, check_number, console, parse_length_m, parse_xy
from orbitscan.core.camera import CameraSpec
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.planning.budget import FlightBudget
from orbitscan.core.planning.route import GeodeticOrigin, Route

__all__ = [
    "CAMERAS_FILE_HELP",
    "CAMERA_HELP",
    "EXPORT_HELP",
    "GSD_MAX_M",
    "GSD_MIN_M",
    "MAX_DISTANCE_M",
    "MAX_PHOTOS",
    "MAX_SPEED_M_S",
    "budget_json",
    "budget_rows",
    "check_ceiling",
    "check_distance",
    "check_export",
    "check_finish",
    "check_height",
    "check_photo_options",
    "export_and_plot",
    "parse_fraction",
    "parse_gsd",
    "parse_length_in",
    "parse_origin",
    "print_table",
    "read_polygon_enu",
]

CAMERA_HELP = "Camera key from `orbitscan cameras` (e.g. phantom4, mavic3e, sony_qx1)."
CAMERAS_FILE_HELP = "Extra camera TOML file merged into the database."
EXPORT_HELP = "Write the route to FILE; the suffix picks the format: .plan, .kml, .csv, .geojson."


# The ranges every planning verb accepts (the messages name them).
MAX_HEIGHT_M = 500.0  # heights, ceilings, object and obstacle heights
MIN_HEIGHT_M = 0.1  # a flight height or ceiling (0 is the ground; 1e-300 m makes 0 px/m views)
MAX_DISTANCE_M = 10_000.0  # horizontal distances: radii, standoffs, turnarounds, regions
GSD_MIN_M, GSD_MAX_M = 1e-4, 1.0  # 0.1 mm to 1 m per pixel
MAX_OVERLAP = 0.99
MAX_SPEED_M_S = 50.0
MAX_EXPOSURE_S = 30.0
MAX_BLUR_PX = 100.0
MAX_PHOTOS = 50_000  # a plan's photos: days of flying; the files and plots stay fast
MAX_AREA_RADIUS_M = 50_000.0  # polygon vertices from its centre: the local ENU frame is flat
MAX_CENTER_DISTANCE_M = 10_000.0  # a --center this far from the polygon at most
FINISHES = ("rtl", "land")


def _length_range(lo_m: float, hi_m: float) -> str:
    def fmt(v: float) -> str:
        return f"{v * 1000:g}mm" if v < 0.01 else (f"{v * 100:g}cm" if v < 1 else f"{v:g}m")

    return f"a length from {fmt(lo_m)} to {fmt(hi_m)}"


def parse_length_in(text: str, what: str, lo_m: float, hi_m: float) -> float:
    """A length option ('2mm', '1.5cm', '3') within [lo_m, hi_m] metres, above 0."""
    value = parse_length_m(text, what=what)
    accepted = f"{_length_range(lo_m, hi_m)}, e.g. 2mm, 1.5cm, 0.02m"
    if not value > 0:
        raise CliError(f"{what} must be > 0, got {text!r}; accepted: {accepted}")
    if not lo_m <= value <= hi_m:
        raise CliError(f"{what} {text!r} is not accepted; accepted: {accepted}")
    return value


def parse_gsd(text: str, what: str = "--gsd") -> float:
    """A GSD option: a length from 0.1 mm to 1 m per pixel."""
    return parse_length_in(text, what, GSD_MIN_M, GSD_MAX_M)


def parse_fraction(value: float, what: str) -> float:
    """Overlaps may be given as 0.7 or 70; accepted up to 0.99 (99 %)."""
    v = float(value)
    f = v / 100.0 if v > 1.0 else v
    if not 0.0 <= f <= MAX_OVERLAP:  # also refuses NaN and infinities
        raise CliError(
            f"{what} {v:g} is not accepted; accepted: a fraction from 0 to {MAX_OVERLAP:g} or a "
            f"percentage from 1 to {MAX_OVERLAP * 100:g}"
        )
    return f


def check_height(value: float | None, what: str, *, zero_ok: bool = False) -> float | None:
    """A height option: from 0.1 m (or from 0) up to 500 m."""
    lo = 0.0 if zero_ok else MIN_HEIGHT_M
    return check_number(value, what=what, lo=lo, hi=MAX_HEIGHT_M, unit="m")


def check_distance(value: float | None, what: str, *, zero_ok: bool = True) -> float | None:
    """A horizontal distance option: from 0 (or from 0.1 m) up to 10 km."""
    lo = 0.0 if zero_ok else MIN_HEIGHT_M
    return check_number(value, what=what, lo=lo, hi=MAX_DISTANCE_M, unit="m")


def check_ceiling(ceiling: float) -> float:
    """``--ceiling``: the legal ceiling (120 m unless a larger one is given), at most 500 m."""
    v = check_height(ceiling, "--ceiling")
    assert v is not None
    return v


def check_photo_options(exposure: float | None, blur_px: float) -> None:
    """``--exposure`` (seconds) and ``--blur-px``."""
    check_number(exposure, what="--exposure", lo=0.0, lo_open=True, hi=MAX_EXPOSURE_S, unit="s")
    check_number(blur_px, what="--blur-px", lo=0.0, lo_open=True, hi=MAX_BLUR_PX, unit="px")


def check_finish(finish: str) -> str:
    if finish not in FINISHES:
        raise CliError(f"--finish {finish!r} is unknown; accepted: {', '.join(FINISHES)}")
    return finish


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
    """Polygon file (lon/lat) -> ENU vertices and the origin (the given one or its centroid).

    The ENU frame is a flat map, true only near its origin: an area reaching more than 50 km
    from its centre, or a given origin more than 10 km from the area, is refused (at 5,000 km
    a 100 m field comes out a third smaller and turned)."""
    from orbitscan.io.exports import read_polygon_geojson

    lonlat = read_polygon_geojson(path)
    latlon = np.stack([lonlat[:, 1], lonlat[:, 0]], axis=1)
    centre = GeodeticOrigin(lat_deg=float(lonlat[:, 1].mean()), lon_deg=float(lonlat[:, 0].mean()))
    around = enu_from_geodetic(latlon, centre)
    reach = float(np.linalg.norm(around, axis=1).max())
    if not reach <= MAX_AREA_RADIUS_M:
        raise CliError(
            f"{path}: the polygon reaches {reach / 1000:.0f} km from its centre; accepted: an "
            f"area within {MAX_AREA_RADIUS_M / 1000:g} km of its centre (the local frame is flat)"
        )
    if origin is None:
        return around[:, :2], centre
    o = enu_from_geodetic(np.array([[origin.lat_deg, origin.lon_deg]]), centre)[0]
    away = float(np.linalg.norm(o))
    if away <= 10 * MAX_CENTER_DISTANCE_M:  # near enough for the flat distance to mean something
        away = float(shapely.Polygon(around[:, :2]).distance(shapely.Point(o[:2])))
    if not away <= MAX_CENTER_DISTANCE_M:
        raise CliError(
            f"--center {origin.lat_deg:g},{origin.lon_deg:g} is {away / 1000:.1f} km from the "
            f"polygon in {path.name}; accepted: a centre within {MAX_CENTER_DISTANCE_M / 1000:g} "
            "km of the area (the local frame is flat), or no --center (the area's centre)"
        )
    enu = enu_from_geodetic(latlon, origin)
    return enu[:, :2], origin


def parse_origin(center: str | None) -> GeodeticOrigin | None:
    """``--center LAT,LON`` in degrees."""
    if center is None:
        return None
    lat, lon = parse_xy(center, what="--center")
    try:
        return GeodeticOrigin(lat_deg=lat, lon_deg=lon)
    except ValueError as exc:
        raise CliError(f"--center {center!r}: {exc}; use LAT,LON in degrees") from exc


def check_export(export: Path | None) -> None:
    """``--export``: refused before any planning when its suffix names no format."""
    from orbitscan.io.exports import EXPORT_SUFFIXES

    if export is not None and export.suffix.lower() not in (*EXPORT_SUFFIXES, ".json"):
        raise CliError(
            f"cannot export to {export.name!r}: unknown suffix {export.suffix or '(none)'}; "
            f"accepted: {', '.join(EXPORT_SUFFIXES)}"
        )


def export_and_plot(
    route: Route,
    export: Path | None,
    plot: Path | None,
    spec: CameraSpec,
    plan_options: dict[str, Any],
    *,
    ceiling_m: float,
    **plot_kw: Any,
) -> dict[str, str]:
    """Write the route (refused above ``ceiling_m`` in every format) and its plots."""
    out: dict[str, str] = {}
    if export is not None:
        from orbitscan.io.exports import export_route

        opts = plan_options if export.suffix.lower() == ".plan" else {}
        out["export"] = str(export_route(route, export, ceiling_m=ceiling_m, **opts))
    if plot is not None:
        from orbitscan.io.plan_plots import plot_plan

        top, three = plot_plan(route, plot, camera=spec.intrinsics, **plot_kw)
        out["plot"] = str(top)
        out["plot_3d"] = str(three)
    return out

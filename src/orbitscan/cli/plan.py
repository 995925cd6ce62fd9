"""`orbitscan plan ...`: flight heights, shooting angles, orbits and surveys from a target GSD."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from orbitscan.cli.common import CliError, console, parse_length_m, parse_xy, print_json
from orbitscan.core.camera import CameraSpec
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.photogrammetry import (
    AngleParams,
    HeightParams,
    best_shooting_angle,
    camera_calc,
    distance_from_gsd,
    footprint_at,
    gsd_from_distance,
    height_sloped,
    height_surround,
    max_speed_for_blur,
    max_speed_for_interval,
    plan_height_range,
)
from orbitscan.core.planning.budget import FlightBudget, estimate_flight
from orbitscan.core.planning.orbit import OrbitParams, plan_orbit
from orbitscan.core.planning.route import GeodeticOrigin, Route
from orbitscan.core.planning.survey import SurveyParams, plan_survey
from orbitscan.io.cameras import find_camera

plan_app = typer.Typer(
    help="Plan photography: heights and angles for a GSD, orbits around objects, area surveys.",
    no_args_is_help=True,
)

CAMERA_HELP = "Camera key from `orbitscan cameras` (e.g. phantom4, mavic3e, sony_qx1)."
CAMERAS_FILE_HELP = "Extra camera TOML file merged into the database."
EXPORT_HELP = "Write the route to FILE; the suffix picks the format: .plan, .kml, .csv, .geojson."


# --- helpers -------------------------------------------------------------------------------------
def _camera(key: str, extra: Path | None) -> CameraSpec:
    return find_camera(key, extra)


def _positive_length(text: str, what: str) -> float:
    value = parse_length_m(text, what=what)
    if not value > 0:
        raise CliError(f"{what} must be > 0, got {text!r}; use e.g. 2mm, 1.5cm, 0.02m")
    return value


def _gsd(text: str, what: str = "--gsd") -> float:
    return _positive_length(text, what)


def _fraction(value: float, what: str) -> float:
    """Overlaps may be given as 0.7 or 70."""
    f = value / 100.0 if value > 1.0 else value
    if not 0.0 <= f < 1.0:
        raise CliError(
            f"{what} must be a fraction in [0, 1) or a percentage below 100, got {value}"
        )
    return f


def _table(title: str, rows: list[tuple[str, str]]) -> None:
    table = Table(title=title, show_header=False)
    table.add_column("quantity", style="bold")
    table.add_column("value")
    for k, v in rows:
        table.add_row(k, v)
    console.print(table)


def _budget_rows(b: FlightBudget) -> list[tuple[str, str]]:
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


def _budget_json(b: FlightBudget) -> dict[str, Any]:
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


def _read_polygon(path: Path, origin: GeodeticOrigin | None) -> tuple[np.ndarray, GeodeticOrigin]:
    """Polygon file (lon/lat) -> ENU vertices and the origin (the given one or its centroid)."""
    from orbitscan.io.exports import read_polygon_geojson

    lonlat = read_polygon_geojson(path)
    if origin is None:
        lat0, lon0 = float(lonlat[:, 1].mean()), float(lonlat[:, 0].mean())
        origin = GeodeticOrigin(lat_deg=lat0, lon_deg=lon0)
    enu = enu_from_geodetic(np.stack([lonlat[:, 1], lonlat[:, 0]], axis=1), origin)
    return enu[:, :2], origin


def _origin(center: str | None) -> GeodeticOrigin | None:
    if center is None:
        return None
    lat, lon = parse_xy(center, what="--center")
    try:
        return GeodeticOrigin(lat_deg=lat, lon_deg=lon)
    except ValueError as exc:
        raise CliError(f"--center {center!r}: {exc}; use LAT,LON in degrees") from exc


def _export_and_plot(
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


# --- plan height ---------------------------------------------------------------------------------
@plan_app.command("height")
def height(
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    gsd: str = typer.Option(..., "--gsd", help="Required (coarsest acceptable) GSD, e.g. 2cm."),
    gsd_min: str | None = typer.Option(
        None, "--gsd-min", help="Finest useful GSD (default GSD/2)."
    ),
    ceiling: float = typer.Option(120.0, "--ceiling", help="Legal height ceiling (m)."),
    obstacle_height: float = typer.Option(0.0, "--obstacle-height", help="Tallest obstacle (m)."),
    clearance: float = typer.Option(5.0, "--clearance", help="Margin above obstacles (m)."),
    relief: float = typer.Option(
        0.0, "--relief", help="Ground may lie this far below take-off (m)."
    ),
    slope_deg: float = typer.Option(0.0, "--slope-deg", help="Sloped route: terrain slope (deg)."),
    horizontal: float = typer.Option(
        0.0, "--horizontal", help="Sloped route: L, metres from take-off."
    ),
    pitch_deg: float = typer.Option(
        45.0, "--pitch-deg", help="Surround route: depression angle (deg)."
    ),
    route: str = typer.Option("fixed", "--route", help="Route kind: fixed, sloped or surround."),
    front_overlap: float = typer.Option(
        0.75, "--front-overlap", help="Front overlap (0.75 or 75)."
    ),
    side_overlap: float = typer.Option(0.65, "--side-overlap", help="Side overlap (0.65 or 65)."),
    exposure: float | None = typer.Option(None, "--exposure", help="Exposure (s); camera default."),
    blur_px: float = typer.Option(1.0, "--blur-px", help="Largest acceptable motion blur (px)."),
    cameras_file: Path | None = typer.Option(None, "--cameras", help=CAMERAS_FILE_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Flight height for a GSD (fixed, sloped and surround routes), the height range and the best
    height, footprint, photo spacing and speed limits."""
    spec = _camera(camera, cameras_file)
    cam = spec.intrinsics
    g = _gsd(gsd)
    gmin = _gsd(gsd_min, "--gsd-min") if gsd_min is not None else None
    if route not in ("fixed", "sloped", "surround"):
        raise CliError(f"--route {route!r} is unknown; accepted: fixed, sloped, surround")
    params = HeightParams(
        gsd_max_m=g,
        gsd_min_m=gmin,
        ceiling_m=ceiling,
        obstacle_height_m=obstacle_height,
        clearance_m=clearance,
        terrain_relief_m=relief,
        route=route,  # type: ignore[arg-type]
        slope_rad=math.radians(slope_deg),
        horizontal_m=horizontal,
        depression_rad=math.radians(pitch_deg),
    )
    hr = plan_height_range(cam, params)
    if not hr:
        raise CliError(hr.reason)
    d = distance_from_gsd(cam, g)
    fo, so = _fraction(front_overlap, "--front-overlap"), _fraction(side_overlap, "--side-overlap")
    calc = camera_calc(spec, g, front_overlap=fo, side_overlap=so)
    t = exposure if exposure is not None else spec.shutter_s
    v_blur = max_speed_for_blur(g, t, blur_px)
    v_interval = max_speed_for_interval(calc.adjusted_footprint_front_m, spec.min_photo_interval_s)
    result = {
        "camera": spec.key,
        "gsd_m": g,
        "distance_m": d,
        "fixed_height_m": d,
        "sloped_height_m": height_sloped(d, horizontal, math.radians(slope_deg)),
        "surround_height_m": height_surround(d, math.radians(pitch_deg)),
        "route": route,
        "height_range_m": [hr.low_m, hr.high_m],
        "best_height_m": hr.best_m,
        "best_reason": hr.reason,
        "footprint_m": [calc.image_footprint_side_m, calc.image_footprint_front_m],
        "trigger_distance_m": calc.adjusted_footprint_front_m,
        "line_spacing_m": calc.adjusted_footprint_side_m,
        "max_speed_blur_m_s": v_blur,
        "max_speed_interval_m_s": v_interval,
        "speed_m_s": min(spec.cruise_speed_m_s, v_blur, v_interval),
    }
    if json_out:
        print_json(result)
        return
    _table(
        f"{spec.name} at GSD {g * 1000:.4g} mm/px",
        [
            ("object distance D", f"{d:.1f} m"),
            ("fixed-height route f = D", f"{d:.1f} m"),
            (
                f"sloped route f = L tan a + D cos a (L {horizontal:g} m, a {slope_deg:g}°)",
                f"{result['sloped_height_m']:.1f} m",
            ),
            (f"surround route f = D sin {pitch_deg:g}°", f"{result['surround_height_m']:.1f} m"),
            (f"height range ({route} route)", f"{hr.low_m:.1f} - {hr.high_m:.1f} m"),
            ("best height", f"{hr.best_m:.1f} m ({hr.reason})"),
            (
                "footprint",
                f"{calc.image_footprint_side_m:.1f} x {calc.image_footprint_front_m:.1f} m",
            ),
            (f"trigger distance ({fo:.0%} front)", f"{calc.adjusted_footprint_front_m:.1f} m"),
            (f"line spacing ({so:.0%} side)", f"{calc.adjusted_footprint_side_m:.1f} m"),
            (f"speed limit: blur <= {blur_px:g} px at {t:g} s", f"{v_blur:.1f} m/s"),
            (f"speed limit: 1 photo / {spec.min_photo_interval_s:g} s", f"{v_interval:.1f} m/s"),
        ],
    )


# --- plan angle ----------------------------------------------------------------------------------
@plan_app.command("angle")
def angle(
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    height_m: float = typer.Option(..., "--height", help="Flight height above the ground (m)."),
    speed: float = typer.Option(5.0, "--speed", help="Ground speed (m/s)."),
    near: float = typer.Option(0.0, "--near", help="Target region starts this far ahead (m)."),
    far: float = typer.Option(30.0, "--far", help="Target region ends this far ahead (m)."),
    width: float = typer.Option(10.0, "--width", help="Target region width across track (m)."),
    exposure: float | None = typer.Option(None, "--exposure", help="Exposure (s); camera default."),
    blur_px: float = typer.Option(1.0, "--blur-px", help="Largest acceptable motion blur (px)."),
    plot: Path | None = typer.Option(None, "--plot", help="Write the objective curve as PNG."),
    cameras_file: Path | None = typer.Option(None, "--cameras", help=CAMERAS_FILE_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Best gimbal pitch at a fixed height and speed for a ground region ahead of the drone."""
    spec = _camera(camera, cameras_file)
    params = AngleParams(
        height_m=height_m,
        speed_m_s=speed,
        exposure_s=exposure if exposure is not None else spec.shutter_s,
        blur_px=blur_px,
        near_m=near,
        far_m=far,
        width_m=width,
    )
    r = best_shooting_angle(spec.intrinsics, params)
    plot_path = None
    if plot is not None:
        from orbitscan.io.plan_plots import plot_angle_objective

        plot_path = str(plot_angle_objective(r, plot))
    if not r:
        raise CliError(r.reason)
    result = {
        "camera": spec.key,
        "best_pitch_deg": math.degrees(r.pitch_rad),
        "feasible_pitch_deg": [math.degrees(r.feasible_min_rad), math.degrees(r.feasible_max_rad)],
        "gsd_range_m": [r.gsd_min_m, r.gsd_max_m],
        "blur_px": r.blur_px,
        "reason": r.reason,
        "plot": plot_path,
    }
    if json_out:
        print_json(result)
        return
    _table(
        f"{spec.name}: shooting angle at {height_m:g} m, {speed:g} m/s",
        [
            ("best gimbal pitch", f"{result['best_pitch_deg']:.1f}° ({r.reason})"),
            (
                "feasible pitch range",
                f"{math.degrees(r.feasible_min_rad):.1f}° .. {math.degrees(r.feasible_max_rad):.1f}°",
            ),
            ("GSD over the region", f"{r.gsd_min_m * 1000:.1f} - {r.gsd_max_m * 1000:.1f} mm/px"),
            ("motion blur", f"{r.blur_px:.2f} px"),
            *([("plot", plot_path)] if plot_path else []),
        ],
    )


# --- plan orbit ----------------------------------------------------------------------------------
@plan_app.command("orbit")
def orbit(
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    center: str | None = typer.Option(None, "--center", help="Object centre LAT,LON (degrees)."),
    polygon: Path | None = typer.Option(
        None, "--polygon", help="Object footprint as a GeoJSON polygon (lon/lat)."
    ),
    radius: float = typer.Option(
        0.0, "--radius", help="Object radius (m); orbit = radius + standoff."
    ),
    semi_minor: float | None = typer.Option(
        None, "--semi-minor", help="Ellipse: object semi-minor axis (m)."
    ),
    rotation_deg: float = typer.Option(
        0.0, "--rotation-deg", help="Ellipse: major-axis heading (deg from north)."
    ),
    object_height: float = typer.Option(0.0, "--object-height", help="Object height (m)."),
    gsd: str | None = typer.Option(None, "--gsd", help="Target GSD on the object, e.g. 2mm."),
    standoff: float | None = typer.Option(None, "--standoff", help="Distance to the object (m)."),
    altitude: float | None = typer.Option(
        None, "--altitude", help="Single level: flight height (m)."
    ),
    levels: str = typer.Option(
        "1", "--levels", help="Number of levels or 'auto' (vertical overlap)."
    ),
    vertical_overlap: float = typer.Option(0.6, "--vertical-overlap", help="Between levels."),
    angle_step_deg: float = typer.Option(10.0, "--angle-step-deg", help="Degrees between shots."),
    side_overlap: float | None = typer.Option(
        None, "--side-overlap", help="Space shots by overlap instead."
    ),
    top_cap: bool = typer.Option(False, "--top-cap", help="Add a ring above the top looking down."),
    heading: str = typer.Option(
        "yaw", "--heading", help=".plan heading: yaw (per waypoint) or roi."
    ),
    gimbal_cmd: int = typer.Option(205, "--gimbal-cmd", help=".plan gimbal command: 205 or 1000."),
    finish: str = typer.Option("rtl", "--finish", help=".plan ending: rtl or land."),
    export: Path | None = typer.Option(None, "--export", help=EXPORT_HELP),
    plot: Path | None = typer.Option(None, "--plot", help="Write top and 3D views as PNG."),
    cameras_file: Path | None = typer.Option(None, "--cameras", help=CAMERAS_FILE_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Orbit an object (circle, ellipse or footprint polygon), on one or more levels."""
    spec = _camera(camera, cameras_file)
    cam = spec.intrinsics
    origin = _origin(center)
    footprint = None
    if polygon is not None:
        footprint, origin = _read_polygon(polygon, origin)
    if origin is None:
        raise CliError("give --center LAT,LON or --polygon FILE.geojson")
    if levels != "auto":
        try:
            n_levels: int | str = int(levels)
        except ValueError:
            raise CliError(f"--levels {levels!r}: accepted: auto or a whole number >= 1") from None
    else:
        n_levels = "auto"
    if gsd is None and standoff is None:
        raise CliError("give --gsd (e.g. 2mm) or --standoff (metres)")
    shape = (
        "polygon" if footprint is not None else ("ellipse" if semi_minor is not None else "circle")
    )
    params = OrbitParams(
        shape=shape,  # type: ignore[arg-type]
        object_radius_m=radius,
        object_semi_minor_m=semi_minor,
        rotation_rad=yaw_from_heading_deg(rotation_deg),
        object_height_m=object_height,
        standoff_m=standoff,
        gsd_m=_gsd(gsd) if gsd is not None and standoff is None else None,
        altitude_m=altitude,
        levels=n_levels,  # type: ignore[arg-type]
        vertical_overlap=_fraction(vertical_overlap, "--vertical-overlap"),
        angle_step_rad=math.radians(angle_step_deg),
        side_overlap=_fraction(side_overlap, "--side-overlap")
        if side_overlap is not None
        else None,
        top_cap=top_cap,
    )
    plan = plan_orbit(cam, params, footprint=footprint, origin=origin)
    budget = estimate_flight(plan.route, spec)
    files = _export_and_plot(
        plan.route,
        export,
        plot,
        spec,
        {"heading": heading, "gimbal_command": gimbal_cmd, "finish": finish,
         "cruise_speed_m_s": spec.cruise_speed_m_s},
        object_xy=plan.object_xy,
        object_height_m=plan.object_height_m,
        footprint_range_m=plan.standoff_m * 1.5,
    )  # fmt: skip
    result = {
        "camera": spec.key,
        "shape": shape,
        "standoff_m": plan.standoff_m,
        "gsd_m": plan.gsd_m,
        "angle_step_deg": math.degrees(plan.angle_step_rad),
        "ring_length_m": plan.path_length_m,
        "levels": [
            {
                "altitude_m": lv.altitude_m,
                "gimbal_pitch_deg": math.degrees(lv.gimbal_pitch_rad),
                "aim_height_m": lv.aim_z_m,
                "shots": lv.shots,
                "top_cap": lv.cap,
            }
            for lv in plan.levels
        ],
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg},
        "budget": _budget_json(budget),
        **files,
    }
    if json_out:
        print_json(result)
        return
    table = Table(title=f"{spec.name}: {shape} orbit, standoff {plan.standoff_m:.2f} m, "
                  f"GSD {plan.gsd_m * 1000:.2f} mm/px, a shot every "
                  f"{result['angle_step_deg']:.1f}°")  # fmt: skip
    for col in ("level", "altitude (m)", "gimbal pitch", "aim height (m)", "shots"):
        table.add_column(col)
    for i, lv in enumerate(plan.levels):
        table.add_row(
            "top cap" if lv.cap else str(i + 1),
            f"{lv.altitude_m:.2f}",
            f"{math.degrees(lv.gimbal_pitch_rad):.1f}°",
            f"{lv.aim_z_m:.2f}",
            str(lv.shots),
        )
    console.print(table)
    _table("Flight", _budget_rows(budget) + [(k, v) for k, v in files.items()])


# --- plan survey ---------------------------------------------------------------------------------
@plan_app.command("survey")
def survey(
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    polygon: Path = typer.Option(
        ..., "--polygon", help="Survey area as a GeoJSON polygon (lon/lat)."
    ),
    center: str | None = typer.Option(
        None, "--center", help="Local origin LAT,LON (default: area centre)."
    ),
    gsd: str | None = typer.Option(None, "--gsd", help="Target GSD, e.g. 1.5cm (height follows)."),
    altitude: float | None = typer.Option(
        None, "--altitude", help="Flight height (m) instead of --gsd."
    ),
    front_overlap: float = typer.Option(
        0.75, "--front-overlap", help="Front overlap (0.75 or 75)."
    ),
    side_overlap: float = typer.Option(0.65, "--side-overlap", help="Side overlap (0.65 or 65)."),
    angle_deg: float = typer.Option(0.0, "--angle-deg", help="Line direction, compass degrees."),
    crosshatch: bool = typer.Option(False, "--crosshatch", help="Fly a second pass at 90 degrees."),
    turnaround: float = typer.Option(10.0, "--turnaround", help="Turnaround distance (m)."),
    ceiling: float = typer.Option(120.0, "--ceiling", help="Legal height ceiling (m)."),
    blur_px: float = typer.Option(1.0, "--blur-px", help="Largest acceptable motion blur (px)."),
    finish: str = typer.Option("rtl", "--finish", help=".plan ending: rtl or land."),
    export: Path | None = typer.Option(None, "--export", help=EXPORT_HELP),
    plot: Path | None = typer.Option(None, "--plot", help="Write top and 3D views as PNG."),
    cameras_file: Path | None = typer.Option(None, "--cameras", help=CAMERAS_FILE_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Grid or crosshatch survey over a polygon with distance-triggered photos."""
    spec = _camera(camera, cameras_file)
    cam = spec.intrinsics
    area, origin = _read_polygon(polygon, _origin(center))
    if (gsd is None) == (altitude is None):
        raise CliError("give exactly one of --gsd (e.g. 1.5cm) and --altitude (metres)")
    alt = altitude if altitude is not None else distance_from_gsd(cam, _gsd(gsd or ""))
    if alt > ceiling:
        raise CliError(
            f"flight height {alt:.1f} m is above the ceiling {ceiling:g} m; accepted: a finer "
            "GSD or a higher --ceiling"
        )
    g = gsd_from_distance(cam, alt)
    fo, so = _fraction(front_overlap, "--front-overlap"), _fraction(side_overlap, "--side-overlap")
    fp = footprint_at(cam, alt)
    trigger = fp.height_m * (1.0 - fo)
    v = min(
        spec.cruise_speed_m_s,
        max_speed_for_blur(g, spec.shutter_s, blur_px),
        max_speed_for_interval(trigger, spec.min_photo_interval_s),
    )
    params = SurveyParams(
        altitude_m=alt,
        front_overlap=fo,
        side_overlap=so,
        angle_rad=yaw_from_heading_deg(angle_deg),
        crosshatch=crosshatch,
        turnaround_m=turnaround,
        speed_m_s=v,
    )
    plan = plan_survey(cam, area, params, origin=origin)
    budget = estimate_flight(plan.route, spec)
    files = _export_and_plot(
        plan.route,
        export,
        plot,
        spec,
        {"finish": finish, "cruise_speed_m_s": v},
        area_xy=plan.polygon_xy,
    )
    result = {
        "camera": spec.key,
        "altitude_m": plan.altitude_m,
        "gsd_m": plan.gsd_m,
        "line_spacing_m": plan.line_spacing_m,
        "trigger_distance_m": plan.trigger_distance_m,
        "lines": plan.lines,
        "speed_m_s": v,
        "crosshatch": crosshatch,
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg},
        "budget": _budget_json(budget),
        **files,
    }
    if json_out:
        print_json(result)
        return
    _table(
        f"{spec.name}: {'crosshatch' if crosshatch else 'grid'} survey",
        [
            ("flight height", f"{plan.altitude_m:.1f} m"),
            ("GSD", f"{plan.gsd_m * 100:.2f} cm/px"),
            ("lines", f"{plan.lines} spaced {plan.line_spacing_m:.1f} m"),
            ("trigger distance", f"{plan.trigger_distance_m:.1f} m"),
            ("speed", f"{v:.1f} m/s (cruise, blur and photo-interval limits)"),
            *_budget_rows(budget),
            *files.items(),
        ],
    )


def register(app: typer.Typer) -> None:
    app.add_typer(plan_app, name="plan")

"""`orbitscan plan orbit`: an orbit (or stacked orbits) around an object, with its flight budget."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from orbitscan.cli.common import (
    CliError,
    check_count,
    check_number,
    check_work,
    console,
    print_json,
)
from orbitscan.cli.plan.common import (
    CAMERA_HELP,
    CAMERAS_FILE_HELP,
    EXPORT_HELP,
    MAX_PHOTOS,
    budget_json,
    budget_rows,
    check_ceiling,
    check_distance,
    check_export,
    check_finish,
    check_height,
    export_and_plot,
    parse_fraction,
    parse_gsd,
    parse_origin,
    print_table,
    read_polygon_enu,
)
from orbitscan.core.camera import CameraSpec
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.planning.budget import FlightBudget, estimate_flight
from orbitscan.core.planning.orbit import OrbitParams, OrbitPlan, orbit_photo_count, plan_orbit
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.io.cameras import find_camera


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
    ceiling: float = typer.Option(
        120.0, "--ceiling", help="Legal height ceiling (m); no shot is planned above it."
    ),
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
    origin = parse_origin(center)
    n_levels = _parse_levels(levels)
    if gsd is None and standoff is None:
        raise CliError("give --gsd (e.g. 2mm) or --standoff (metres)")
    _check_orbit_numbers(
        radius=radius,
        semi_minor=semi_minor,
        rotation_deg=rotation_deg,
        object_height=object_height,
        standoff=standoff,
        altitude=altitude,
        angle_step_deg=angle_step_deg,
        ceiling=ceiling,
    )
    _check_plan_file_options(heading, gimbal_cmd, finish, export)
    gsd_m = parse_gsd(gsd) if gsd is not None else None  # checked even when --standoff wins
    spec = find_camera(camera, cameras_file)
    footprint = None
    if polygon is not None:
        footprint, origin = read_polygon_enu(polygon, origin)
    if origin is None:
        raise CliError("give --center LAT,LON or --polygon FILE.geojson")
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
        gsd_m=gsd_m if standoff is None else None,  # a standoff wins; the GSD follows
        altitude_m=altitude,
        levels=n_levels,  # type: ignore[arg-type]
        vertical_overlap=parse_fraction(vertical_overlap, "--vertical-overlap"),
        angle_step_rad=math.radians(angle_step_deg),
        side_overlap=parse_fraction(side_overlap, "--side-overlap")
        if side_overlap is not None
        else None,
        top_cap=top_cap,
        ceiling_m=ceiling,
        max_photos=MAX_PHOTOS,
    )
    plan = _plan_within_limits(spec, params, footprint, origin)
    budget = estimate_flight(plan.route, spec)
    plan_options = {"heading": heading, "gimbal_command": gimbal_cmd, "finish": finish,
                    "cruise_speed_m_s": spec.cruise_speed_m_s}  # fmt: skip
    files = _write_files(plan, spec, export, plot, plan_options, ceiling)
    result = _orbit_result(spec, shape, plan, origin, budget, files)
    if json_out:
        print_json(result)
        return
    _print_orbit(spec, shape, plan, budget, files)


MAX_LEVELS = 100


def _parse_levels(levels: str) -> int | str:
    """``--levels``: "auto" or a whole number from 1 to 100."""
    if levels == "auto":
        return "auto"
    try:
        n = int(levels)
    except ValueError:
        raise CliError(
            f"--levels {levels!r}: accepted: auto or a whole number from 1 to {MAX_LEVELS}"
        ) from None
    return check_count(n, what="--levels", lo=1, hi=MAX_LEVELS) or 1


def _check_orbit_numbers(
    *,
    radius: float,
    semi_minor: float | None,
    rotation_deg: float,
    object_height: float,
    standoff: float | None,
    altitude: float | None,
    angle_step_deg: float,
    ceiling: float,
) -> None:
    """Every number of `plan orbit` finite and in its range (the message names it)."""
    check_distance(radius, "--radius")
    check_distance(semi_minor, "--semi-minor")
    check_number(rotation_deg, what="--rotation-deg", lo=-360, hi=360, unit="deg")
    check_height(object_height, "--object-height", zero_ok=True)
    check_distance(standoff, "--standoff", zero_ok=False)
    check_number(angle_step_deg, what="--angle-step-deg", lo=0, lo_open=True, hi=180,
                 unit="deg")  # fmt: skip
    check_ceiling(ceiling)
    check_height(altitude, "--altitude")
    if altitude is not None and altitude > ceiling:
        raise CliError(
            f"--altitude {altitude:g} is above the ceiling of {ceiling:g} m; accepted: a height "
            "up to --ceiling (120 m unless a higher one is given, at most 500 m)"
        )


def _check_plan_file_options(
    heading: str, gimbal_cmd: int, finish: str, export: Path | None
) -> None:
    """The export's format and the .plan options, checked whether or not a .plan is written."""
    if heading not in ("yaw", "roi"):
        raise CliError(f"--heading {heading!r} is unknown; accepted: yaw, roi")
    if gimbal_cmd not in (205, 1000):
        raise CliError(f"--gimbal-cmd {gimbal_cmd} is unknown; accepted: 205, 1000")
    check_finish(finish)
    check_export(export)


def _plan_within_limits(
    spec: CameraSpec,
    params: OrbitParams,
    footprint: np.ndarray | None,
    origin: GeodeticOrigin,
) -> OrbitPlan:
    """The orbit, refused first when its photo count (estimated without building it) is over
    the limit."""
    check_work(
        orbit_photo_count(spec.intrinsics, params, footprint=footprint),
        what="the orbit",
        limit=MAX_PHOTOS,
        unit="photos",
        hint="accepted: a larger --angle-step-deg, a smaller --side-overlap or fewer --levels",
    )
    return plan_orbit(spec.intrinsics, params, footprint=footprint, origin=origin)


def _write_files(
    plan: OrbitPlan,
    spec: CameraSpec,
    export: Path | None,
    plot: Path | None,
    plan_options: dict[str, Any],
    ceiling: float,
) -> dict[str, str]:
    """The export (refused above the ceiling) and the plots."""
    return export_and_plot(
        plan.route,
        export,
        plot,
        spec,
        plan_options,
        ceiling_m=ceiling,
        object_xy=plan.object_xy,
        object_height_m=plan.object_height_m,
        footprint_range_m=plan.standoff_m * 1.5,
    )


def _orbit_result(
    spec: CameraSpec,
    shape: str,
    plan: OrbitPlan,
    origin: GeodeticOrigin,
    budget: FlightBudget,
    files: dict[str, str],
) -> dict[str, Any]:
    """The orbit, its levels, origin, flight budget and written files (the ``--json`` output)."""
    return {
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
        "budget": budget_json(budget),
        **files,
    }


def _print_orbit(
    spec: CameraSpec, shape: str, plan: OrbitPlan, budget: FlightBudget, files: dict[str, str]
) -> None:
    """The levels table and the flight table."""
    table = Table(title=f"{spec.name}: {shape} orbit, standoff {plan.standoff_m:.2f} m, "
                  f"GSD {plan.gsd_m * 1000:.2f} mm/px, a shot every "
                  f"{math.degrees(plan.angle_step_rad):.1f}°")  # fmt: skip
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
    print_table("Flight", budget_rows(budget) + [(k, v) for k, v in files.items()])

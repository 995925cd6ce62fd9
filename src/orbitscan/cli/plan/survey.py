"""`orbitscan plan survey`: a grid or crosshatch survey over a polygon, with its flight budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer

from orbitscan.cli.common import CliError, check_number, check_work, print_json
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
    check_photo_options,
    export_and_plot,
    parse_fraction,
    parse_gsd,
    parse_origin,
    print_table,
    read_polygon_enu,
)
from orbitscan.core.camera import CameraIntrinsics, CameraSpec
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.photogrammetry import (
    distance_from_gsd,
    footprint_at,
    gsd_from_distance,
    max_speed_for_blur,
    max_speed_for_interval,
)
from orbitscan.core.planning.budget import FlightBudget, estimate_flight
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.planning.survey import (
    SurveyParams,
    SurveyPlan,
    plan_survey,
    survey_photo_count,
)
from orbitscan.io.cameras import find_camera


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
    if (gsd is None) == (altitude is None):
        raise CliError("give exactly one of --gsd (e.g. 1.5cm) and --altitude (metres)")
    g_asked = parse_gsd(gsd) if gsd is not None else None
    _check_survey_numbers(ceiling, altitude, angle_deg, turnaround, blur_px)
    check_finish(finish)
    check_export(export)
    fo, so = (
        parse_fraction(front_overlap, "--front-overlap"),
        parse_fraction(side_overlap, "--side-overlap"),
    )
    origin = parse_origin(center)
    spec = find_camera(camera, cameras_file)
    cam = spec.intrinsics
    area, origin = read_polygon_enu(polygon, origin)
    alt = altitude if altitude is not None else distance_from_gsd(cam, g_asked or 0.0)
    if alt > ceiling:
        what = f"--altitude {alt:g}" if altitude is not None else f"flight height {alt:.1f} m"
        raise CliError(
            f"{what} is above the ceiling {ceiling:g} m; accepted: a finer GSD, a lower "
            "--altitude or a higher --ceiling (at most 500 m)"
        )
    g = gsd_from_distance(cam, alt)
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
        ceiling_m=ceiling,
        max_photos=MAX_PHOTOS,
    )
    plan = _plan_within_limits(cam, area, params, origin)
    budget = estimate_flight(plan.route, spec)
    files = export_and_plot(
        plan.route,
        export,
        plot,
        spec,
        {"finish": finish, "cruise_speed_m_s": v},
        ceiling_m=ceiling,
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
        "budget": budget_json(budget),
        **files,
    }
    if json_out:
        print_json(result)
        return
    _print_survey(spec, plan, budget, files, speed_m_s=v, crosshatch=crosshatch)


def _check_survey_numbers(
    ceiling: float, altitude: float | None, angle_deg: float, turnaround: float, blur_px: float
) -> None:
    """Every number of `plan survey` finite and in its range (the message names it)."""
    check_ceiling(ceiling)
    check_height(altitude, "--altitude")
    check_number(angle_deg, what="--angle-deg", lo=-360, hi=360, unit="deg")
    check_distance(turnaround, "--turnaround")
    check_photo_options(None, blur_px)


def _plan_within_limits(
    cam: CameraIntrinsics, area: np.ndarray, params: SurveyParams, origin: GeodeticOrigin
) -> SurveyPlan:
    """The survey, refused first when its photo count (estimated without building its lines)
    is over the limit."""
    check_work(
        survey_photo_count(cam, area, params),
        what="the survey",
        limit=MAX_PHOTOS,
        unit="photos",
        hint="accepted: a coarser --gsd, a higher --altitude, smaller overlaps or a smaller area",
    )
    return plan_survey(cam, area, params, origin=origin)


def _print_survey(
    spec: CameraSpec,
    plan: SurveyPlan,
    budget: FlightBudget,
    files: dict[str, str],
    *,
    speed_m_s: float,
    crosshatch: bool,
) -> None:
    print_table(
        f"{spec.name}: {'crosshatch' if crosshatch else 'grid'} survey",
        [
            ("flight height", f"{plan.altitude_m:.1f} m"),
            ("GSD", f"{plan.gsd_m * 100:.2f} cm/px"),
            ("lines", f"{plan.lines} spaced {plan.line_spacing_m:.1f} m"),
            ("trigger distance", f"{plan.trigger_distance_m:.1f} m"),
            ("speed", f"{speed_m_s:.1f} m/s (cruise, blur and photo-interval limits)"),
            *budget_rows(budget),
            *files.items(),
        ],
    )

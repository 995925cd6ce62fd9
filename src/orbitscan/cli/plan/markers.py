"""`orbitscan plan markers`: how many ground balls to lay for a marker orbit, how big, where,
and in which colour for the site's ground."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer

from orbitscan.cli.common import CliError, check_count, check_number, console, print_json
from orbitscan.cli.detect import read_rgb
from orbitscan.cli.plan.common import (
    CAMERA_HELP,
    CAMERAS_FILE_HELP,
    check_distance,
    check_height,
    parse_origin,
    print_table,
    read_polygon_enu,
)
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.markers.ball_colour import BALL_COLOURS, ColourChoice, choose_ball_colour
from orbitscan.core.planning.markers import MarkerLayout, MarkerLayoutParams, plan_marker_layout
from orbitscan.core.planning.orbit import OrbitParams
from orbitscan.io.cameras import find_camera
from orbitscan.io.marker_layout import LAYOUT_SUFFIXES, plot_marker_layout, write_marker_layout


def markers(
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    center: str | None = typer.Option(None, "--center", help="Object centre LAT,LON (degrees)."),
    polygon: Path | None = typer.Option(
        None, "--polygon", help="Object footprint as a GeoJSON polygon (lon/lat)."
    ),
    radius: float = typer.Option(0.0, "--radius", help="Object radius (m)."),
    semi_minor: float | None = typer.Option(
        None, "--semi-minor", help="Ellipse: object semi-minor axis (m)."
    ),
    rotation_deg: float = typer.Option(
        0.0, "--rotation-deg", help="Ellipse: major-axis heading (deg from north)."
    ),
    standoff: float = typer.Option(..., "--standoff", help="Distance to the object (m)."),
    height: float = typer.Option(..., "--height", help="Flight height (m)."),
    gimbal_pitch_deg: float = typer.Option(
        ..., "--gimbal-pitch", help="Gimbal pitch (deg, negative looks down)."
    ),
    detect_width: int | None = typer.Option(
        None, "--detect-width", help="Width (px) of the frames the detector sees (the video)."
    ),
    angle_step_deg: float = typer.Option(10.0, "--angle-step-deg", help="Degrees between views."),
    ground: Path | None = typer.Option(
        None, "--ground", help="Photo of the site's ground: pick the ball colour."
    ),
    colours: str | None = typer.Option(
        None, "--colours", help=f"Colours to choose from (default: {', '.join(BALL_COLOURS)})."
    ),
    export: Path | None = typer.Option(
        None, "--export", help="Write the balls to FILE: .csv or .geojson."
    ),
    plot: Path | None = typer.Option(None, "--plot", help="Write a top view PNG."),
    cameras_file: Path | None = typer.Option(None, "--cameras", help=CAMERAS_FILE_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Advise the ground balls of a marker orbit: count, diameter, positions, colour."""
    check_distance(radius, "--radius")
    check_distance(semi_minor, "--semi-minor")
    check_number(rotation_deg, what="--rotation-deg", lo=-360, hi=360, unit="deg")
    check_distance(standoff, "--standoff", zero_ok=False)
    check_height(height, "--height")
    check_number(gimbal_pitch_deg, what="--gimbal-pitch", lo=-90, hi=0, hi_open=True, unit="deg",
                 hint="a pitch looking down, e.g. -35")  # fmt: skip
    check_number(angle_step_deg, what="--angle-step-deg", lo=1, hi=60, unit="deg")
    if detect_width is not None:
        check_count(detect_width, what="--detect-width", lo=64, hi=20000)
    if export is not None and export.suffix.lower() not in LAYOUT_SUFFIXES:
        raise CliError(f"--export {str(export)!r}: unknown format; accepted: .csv, .geojson")
    palette = _palette(colours)
    origin = parse_origin(center)
    footprint = None
    if polygon is not None:
        footprint, origin = read_polygon_enu(polygon, origin)
    if origin is None:
        raise CliError("give --center LAT,LON or --polygon FILE.geojson")
    if footprint is None and not radius > 0:
        raise CliError(
            "give the object: --radius (m, with --semi-minor for an ellipse) or --polygon"
        )
    spec = find_camera(camera, cameras_file)
    cam = spec.intrinsics
    if detect_width is not None:
        cam = cam.scaled(detect_width, round(detect_width * cam.height_px / cam.width_px))
    shape = "polygon" if footprint is not None else ("ellipse" if semi_minor else "circle")
    orbit = OrbitParams(
        shape=shape,  # type: ignore[arg-type]
        object_radius_m=radius,
        object_semi_minor_m=semi_minor,
        rotation_rad=yaw_from_heading_deg(rotation_deg),
        standoff_m=standoff,
        angle_step_rad=math.radians(angle_step_deg),
    )
    layout = plan_marker_layout(
        cam,
        orbit,
        MarkerLayoutParams(height_m=height, gimbal_pitch=math.radians(gimbal_pitch_deg)),
        footprint=footprint,
    )
    choice = choose_ball_colour(read_rgb(ground)[..., :3], palette) if ground else None
    files: dict[str, str] = {}
    if export is not None:
        write_marker_layout(layout, origin, export)
        files["export"] = str(export)
    if plot is not None:
        plot_marker_layout(layout, footprint, plot)
        files["plot"] = str(plot)
    result = _result(spec.key, cam.width_px, layout, choice, files)
    if json_out:
        print_json(result)
        return
    _print(result, layout)


def _palette(colours: str | None) -> dict[str, tuple[int, int, int]]:
    if colours is None:
        return BALL_COLOURS
    names = [c.strip().lower() for c in colours.split(",") if c.strip()]
    unknown = [n for n in names if n not in BALL_COLOURS]
    if not names or unknown:
        raise CliError(
            f"--colours {colours!r}: unknown colour(s) {unknown}; accepted: {', '.join(BALL_COLOURS)}"
        )
    return {n: BALL_COLOURS[n] for n in names}


def _result(
    camera: str,
    width_px: int,
    layout: MarkerLayout,
    choice: ColourChoice | None,
    files: dict[str, str],
) -> dict[str, Any]:
    """Everything the advice says (the ``--json`` output)."""
    out: dict[str, Any] = {
        "camera": camera,
        "detect_width_px": width_px,
        "feasible": layout.feasible,
        "reason": layout.reason,
        "count": layout.count,
        "diameter_m": round(layout.diameter_m, 4),
        "diameter_range_m": [round(d, 4) for d in layout.diameter_range_m],
        "radius_px_farthest_nearest": [round(float(r), 2) for r in layout.radius_px],
        "ring_length_m": round(layout.ring_length_m, 3),
        "spacing_m": round(layout.spacing_m, 3),
        "visible_min": layout.min_visible,
        "visible_max": int(layout.visible.max()),
        "visible_required": layout.required,
        "visible_margin": layout.margin,
        "visible_per_view": [int(v) for v in layout.visible],
        "balls": [
            {"east_m": round(float(x), 3), "north_m": round(float(y), 3)}
            for x, y in layout.balls_xy
        ],
    }
    if choice is not None:
        out["colour"] = {
            "best": choice.best.name,
            "margin_deg": round(choice.best.margin_deg, 1),
            "hue_tolerance_deg": round(choice.hue_tol_deg, 1),
            "margin_beyond_tolerance_deg": round(choice.margin_beyond_tolerance_deg, 1),
            "scores": [
                {
                    "name": c.name,
                    "margin_deg": round(c.margin_deg, 1),
                    "ground_fraction": round(c.ground_fraction, 5),
                }
                for c in choice.scores
            ],
        }
    return {**out, **files}


def _print(result: dict[str, Any], layout: MarkerLayout) -> None:
    verdict = "feasible" if layout.feasible else f"NOT feasible: {layout.reason}"
    console.print(f"Marker layout: {verdict}", markup=False, highlight=False, soft_wrap=True)
    rows = [
        ("balls", str(layout.count)),
        ("diameter", f"{layout.diameter_m * 100:.0f} cm (usable "
                     f"{layout.diameter_range_m[0] * 100:.1f} to "
                     f"{layout.diameter_range_m[1] * 100:.1f} cm)"),
        ("image radius", f"{layout.radius_px[0]:.1f} px farthest, {layout.radius_px[1]:.1f} px nearest"),
        ("spacing", f"{layout.spacing_m:.2f} m on a {layout.ring_length_m:.1f} m ring"),
        ("balls in view", f"{layout.min_visible} to {int(layout.visible.max())} "
                          f"(needed {layout.required}, margin {layout.margin})"),
    ]  # fmt: skip
    if "colour" in result:
        c = result["colour"]
        rows.append(("colour", f"{c['best']}: nearest ground hue {c['margin_deg']:.0f} deg away "
                               f"({c['margin_beyond_tolerance_deg']:.0f} deg beyond the "
                               "detector's tolerance)"))  # fmt: skip
    rows += [(k, str(result[k])) for k in ("export", "plot") if k in result]
    print_table("Balls", rows)
    print_table("Positions (east, north m)", [
        (str(i), f"{x:.2f}, {y:.2f}") for i, (x, y) in enumerate(layout.balls_xy)])  # fmt: skip

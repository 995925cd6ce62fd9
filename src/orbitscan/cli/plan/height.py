"""`orbitscan plan height`: flight heights for a GSD, the height range and the speed limits."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer

from orbitscan.cli.common import CliError, check_number, print_json
from orbitscan.cli.plan.common import (
    CAMERA_HELP,
    CAMERAS_FILE_HELP,
    check_ceiling,
    check_distance,
    check_height,
    check_photo_options,
    parse_fraction,
    parse_gsd,
    print_table,
)
from orbitscan.core.camera import CameraSpec
from orbitscan.core.photogrammetry import (
    HeightParams,
    HeightRange,
    camera_calc,
    distance_from_gsd,
    height_sloped,
    height_surround,
    max_speed_for_blur,
    max_speed_for_interval,
    plan_height_range,
)
from orbitscan.io.cameras import find_camera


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
    g = parse_gsd(gsd)
    gmin = parse_gsd(gsd_min, "--gsd-min") if gsd_min is not None else None
    if route not in ("fixed", "sloped", "surround"):
        raise CliError(f"--route {route!r} is unknown; accepted: fixed, sloped, surround")
    _check_height_options(
        ceiling=ceiling,
        obstacle_height=obstacle_height,
        clearance=clearance,
        relief=relief,
        slope_deg=slope_deg,
        horizontal=horizontal,
        pitch_deg=pitch_deg,
    )
    check_photo_options(exposure, blur_px)
    spec = find_camera(camera, cameras_file)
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
    hr = plan_height_range(spec.intrinsics, params)
    if not hr:
        raise CliError(hr.reason)
    fo, so = (
        parse_fraction(front_overlap, "--front-overlap"),
        parse_fraction(side_overlap, "--side-overlap"),
    )
    t = exposure if exposure is not None else spec.shutter_s
    result = _height_result(
        spec, g, hr, params, front_overlap=fo, side_overlap=so, exposure_s=t, blur_px=blur_px
    )
    if json_out:
        print_json(result)
        return
    _print_height(
        spec,
        result,
        slope_deg=slope_deg,
        pitch_deg=pitch_deg,
        horizontal_m=horizontal,
        front_overlap=fo,
        side_overlap=so,
        exposure_s=t,
        blur_px=blur_px,
    )


def _check_height_options(
    *,
    ceiling: float,
    obstacle_height: float,
    clearance: float,
    relief: float,
    slope_deg: float,
    horizontal: float,
    pitch_deg: float,
) -> None:
    """Every number of `plan height` finite and in its range (the message names it)."""
    check_ceiling(ceiling)
    check_height(obstacle_height, "--obstacle-height", zero_ok=True)
    check_height(clearance, "--clearance", zero_ok=True)
    check_height(relief, "--relief", zero_ok=True)
    check_number(slope_deg, what="--slope-deg", lo=-90, hi=90, lo_open=True, hi_open=True,
                 unit="deg")  # fmt: skip
    check_distance(horizontal, "--horizontal")
    check_number(pitch_deg, what="--pitch-deg", lo=0, hi=90, unit="deg")


def _height_result(
    spec: CameraSpec,
    g: float,
    hr: HeightRange,
    params: HeightParams,
    *,
    front_overlap: float,
    side_overlap: float,
    exposure_s: float,
    blur_px: float,
) -> dict[str, Any]:
    """Heights per route kind, the height range, footprint, spacing and speed limits."""
    d = distance_from_gsd(spec.intrinsics, g)
    calc = camera_calc(spec, g, front_overlap=front_overlap, side_overlap=side_overlap)
    v_blur = max_speed_for_blur(g, exposure_s, blur_px)
    v_interval = max_speed_for_interval(calc.adjusted_footprint_front_m, spec.min_photo_interval_s)
    return {
        "camera": spec.key,
        "gsd_m": g,
        "distance_m": d,
        "fixed_height_m": d,
        "sloped_height_m": height_sloped(d, params.horizontal_m, params.slope_rad),
        "surround_height_m": height_surround(d, params.depression_rad),
        "route": params.route,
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


def _print_height(
    spec: CameraSpec,
    result: dict[str, Any],
    *,
    slope_deg: float,
    pitch_deg: float,
    horizontal_m: float,
    front_overlap: float,
    side_overlap: float,
    exposure_s: float,
    blur_px: float,
) -> None:
    """The table of :func:`_height_result`'s values (as the user gave the angles)."""
    d = result["distance_m"]
    low, high = result["height_range_m"]
    side, front = result["footprint_m"]
    print_table(
        f"{spec.name} at GSD {result['gsd_m'] * 1000:.4g} mm/px",
        [
            ("object distance D", f"{d:.1f} m"),
            ("fixed-height route f = D", f"{d:.1f} m"),
            (
                f"sloped route f = L tan a + D cos a (L {horizontal_m:g} m, a {slope_deg:g}°)",
                f"{result['sloped_height_m']:.1f} m",
            ),
            (f"surround route f = D sin {pitch_deg:g}°", f"{result['surround_height_m']:.1f} m"),
            (f"height range ({result['route']} route)", f"{low:.1f} - {high:.1f} m"),
            ("best height", f"{result['best_height_m']:.1f} m ({result['best_reason']})"),
            ("footprint", f"{side:.1f} x {front:.1f} m"),
            (
                f"trigger distance ({front_overlap:.0%} front)",
                f"{result['trigger_distance_m']:.1f} m",
            ),
            (f"line spacing ({side_overlap:.0%} side)", f"{result['line_spacing_m']:.1f} m"),
            (
                f"speed limit: blur <= {blur_px:g} px at {exposure_s:g} s",
                f"{result['max_speed_blur_m_s']:.1f} m/s",
            ),
            (
                f"speed limit: 1 photo / {spec.min_photo_interval_s:g} s",
                f"{result['max_speed_interval_m_s']:.1f} m/s",
            ),
        ],
    )

"""`orbitscan plan angle`: the best gimbal pitch for a ground region ahead of the drone."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from orbitscan.cli.common import CliError, check_number, print_json
from orbitscan.cli.plan.common import (
    CAMERA_HELP,
    CAMERAS_FILE_HELP,
    MAX_DISTANCE_M,
    MAX_SPEED_M_S,
    check_distance,
    check_height,
    check_photo_options,
    print_table,
)
from orbitscan.core.photogrammetry import AngleParams, best_shooting_angle
from orbitscan.io.cameras import find_camera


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
    check_height(height_m, "--height")
    check_number(speed, what="--speed", lo=0, hi=MAX_SPEED_M_S, unit="m/s")
    check_number(near, what="--near", lo=-MAX_DISTANCE_M, hi=MAX_DISTANCE_M, unit="m")
    check_number(far, what="--far", lo=-MAX_DISTANCE_M, hi=MAX_DISTANCE_M, unit="m")
    if not far > near:
        raise CliError(f"--far {far:g} is not beyond --near {near:g}; accepted: --far > --near")
    check_distance(width, "--width")
    check_photo_options(exposure, blur_px)
    spec = find_camera(camera, cameras_file)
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
    print_table(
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

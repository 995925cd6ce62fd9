"""`orbitscan reconstruct RUN`: COLMAP Structure-from-Motion of a run folder, then its dense 3D
model (mesh.ply, mesh.glb, points.ply), with a report."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)

from orbitscan.cli.common import (
    CliError,
    check_count,
    check_number,
    console,
    err_console,
    print_json,
)
from orbitscan.io.reconstruct import ReconstructionReport, ReconstructParams, reconstruct_run
from orbitscan.io.reconstruct.dense import QUALITIES, dense_params_for

_DEFAULTS = ReconstructParams()

_STAGES = {
    "features": "SIFT features",
    "matching": "matching pairs",
    "mapping": "mapping (images tried)",
    "refinement": "point filter + final BA",
    "evaluation": "comparing with truth",
    "undistort": "dense: undistort",
    "depth": "dense: depth maps",
    "filter": "dense: consistency",
    "fusion": "dense: TSDF fusion",
    "mesh": "dense: mesh + clean",
    "colour": "dense: colours",
}


def reconstruct(
    run: Path = typer.Argument(..., help="Run folder with images/ (as written by orbitscan fly)."),
    matcher: str = typer.Option(
        "sequential",
        "--matcher",
        help="sequential: orbit neighbours, cyclic (closes the loop) plus nearest by position; "
        "exhaustive: every pair (small sets).",
    ),
    max_image_size: int = typer.Option(
        0, "--max-image-size", help="Longest image side SIFT sees in px; 0 = full resolution."
    ),
    max_features: int = typer.Option(
        _DEFAULTS.max_num_features, "--max-features", help="SIFT features per image."
    ),
    overlap: int = typer.Option(
        _DEFAULTS.overlap, "--overlap", help="Neighbours matched on each side (sequential)."
    ),
    refine_focal: bool = typer.Option(
        False,
        "--refine-focal/--fixed-focal",
        help="Let bundle adjustment change the EXIF focal (unreliable on a single-height orbit).",
    ),
    max_point_error: float = typer.Option(
        _DEFAULTS.max_point_error_px,
        "--max-point-error",
        help="Keep points whose mean reprojection error is at most this (px).",
    ),
    min_tri_angle: float = typer.Option(
        _DEFAULTS.min_tri_angle_deg,
        "--min-tri-angle",
        help="Keep points whose rays meet at this angle or more (deg) for some image pair.",
    ),
    min_track_length: int = typer.Option(
        _DEFAULTS.min_track_length,
        "--min-track-length",
        help="Keep points seen in at least this many images.",
    ),
    dense: bool = typer.Option(
        True, "--dense/--no-dense", help="Make the dense 3D model after the sparse one."
    ),
    quality: str = typer.Option(
        "normal",
        "--quality",
        help="Dense model quality: draft (800 px, 1 cm voxels), normal (1200 px, 6 mm), "
        "high (full size, 4 mm; slower).",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the report as one JSON object."),
) -> None:
    """Reconstruct RUN with COLMAP (CPU) and write RUN/colmap/: binary model, cloud.ply,
    preview.png, report.json, report.html; the reconstruction section also goes into
    RUN/report.html when the flight wrote one. Every figure counts the points the filter keeps
    (--max-point-error, --min-tri-angle, --min-track-length). Exit code 1 when not every image
    registered in one model, or the dense model (RUN/model/) was asked for and not made; the
    sparse result is kept either way."""
    _check_flags(max_features, max_image_size, overlap, max_point_error, min_track_length)
    if quality not in QUALITIES:
        raise CliError(f"--quality must be one of {', '.join(QUALITIES)}, got {quality!r}")
    params = ReconstructParams(
        matcher=matcher,
        max_image_size=max_image_size,
        max_num_features=max_features,
        overlap=overlap,
        refine_focal=refine_focal,
        max_point_error_px=max_point_error,
        min_tri_angle_deg=min_tri_angle,
        min_track_length=min_track_length,
    )
    tasks: dict[str, TaskID] = {}
    with Progress(
        TextColumn("{task.description:<24}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=json_out,
        disable=json_out and not err_console.is_terminal,
    ) as bar:

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(_STAGES.get(stage, stage), total=total)
            bar.update(tasks[stage], completed=done, total=total)

        report = reconstruct_run(
            run, params, progress=progress, dense=dense_params_for(quality) if dense else None
        )
    if json_out:
        print_json(report.to_dict())
    else:
        _print_summary(report)
    if not report:
        raise typer.Exit(1)


def _check_flags(
    max_features: int,
    max_image_size: int,
    overlap: int,
    max_point_error: float,
    min_track_length: int,
) -> None:
    """Bounds COLMAP needs beyond ReconstructParams' own checks: its options are 32-bit (a
    larger count was an internal error), and an infinite point error would keep every point."""
    check_count(max_features, what="--max-features", lo=100, hi=1_000_000)
    check_count(
        max_image_size, what="--max-image-size", lo=0, hi=100_000, hint="0 = full resolution"
    )
    check_count(overlap, what="--overlap", lo=1, hi=10_000)
    check_count(min_track_length, what="--min-track-length", lo=2, hi=10_000)
    check_number(max_point_error, what="--max-point-error", lo=0, lo_open=True, hi=1000, unit="px")


def _print_summary(r: ReconstructionReport) -> None:
    ok = "[green]complete[/]" if r else "[red]incomplete[/]"
    console.print(
        f"Reconstruction {ok}: {r.images_registered}/{r.images_total} images registered, {r.models} model(s)"
    )
    console.print(
        f"  reprojection {r.reprojection_error_px:.3f} px, {r.points} points "
        f"(of {r.points_mapped} mapped; kept: >= {r.min_track_length} images, "
        f"<= {r.max_point_error_px:g} px, rays >= {r.min_tri_angle_deg:g} deg), "
        f"track length {r.mean_track_length:.2f}, {r.camera_model} camera, {r.wall_s:.1f} s "
        f"({', '.join(f'{k} {v:.1f} s' for k, v in r.stage_wall_s.items())})"
    )
    if r.camera_rmse_m is not None:
        console.print(
            f"  camera centres: RMSE {100 * r.camera_rmse_m:.2f} cm = "
            f"{r.camera_rmse_pct_radius:.3f} % of the {r.orbit_radius_m:.2f} m radius"
        )
    if r.accuracy_frac_within_1cm is not None:
        console.print(
            f"  object points within {100 * r.tolerance_m:g} cm of the true surface: "
            f"{100 * r.accuracy_frac_within_1cm:.1f} % of {r.object_points}"
            + (
                f" (all mapped: {100 * r.accuracy_frac_within_1cm_mapped:.1f} % of "
                f"{r.object_points_mapped})"
                if r.accuracy_frac_within_1cm_mapped is not None
                else ""
            )
            + "; "
            f"surface covered: {100 * (r.completeness_frac or 0):.1f} %"
        )
    for p in r.problems:
        console.print(f"  [yellow]problem:[/] {p}", highlight=False)
    for s in r.suggestions:
        console.print(f"  try: {s}", highlight=False)
    console.print(f"  wrote {', '.join(r.outputs.values())}", highlight=False)
    if r.dense is not None:
        _print_dense(r.dense)


def _print_dense(d: dict) -> None:
    ok = d.get("failed_stage") is None and d.get("faces", 0) > 0
    if not ok:
        for p in d.get("problems", []):
            err_console.print(f"orbitscan: error: {p}", highlight=False)
        return
    console.print(
        f"3D model [green]made[/]: {d['faces']} triangles, {d['points']} dense points, "
        f"{d['views']} views, {d['backend']}, {d['wall_s']:.1f} s "
        f"({', '.join(f'{k} {v:.1f} s' for k, v in d['stage_wall_s'].items())})"
    )
    scale = f"  scale and up: {d['scale_source']}"
    if d.get("scale_residual_rmse_m") is not None:
        scale += f", fit residual {d['scale_residual_rmse_m']:.3f} m, ± {d['scale_std_pct']:.3f} %"
    if d.get("scale_error_pct") is not None:
        scale += f", error against the truth {d['scale_error_pct']:+.3f} %"
    console.print(scale, highlight=False)
    t = d.get("truth") or {}
    if "accuracy_1cm" in t:
        console.print(
            f"  against the truth: accuracy {100 * t['accuracy_1cm']:.1f} % within 1 cm "
            f"({100 * t['accuracy_2cm']:.1f} % within 2 cm), completeness "
            f"{100 * t['completeness_1cm']:.1f} % ({100 * t['completeness_2cm']:.1f} %), "
            f"F-score {t['fscore_1cm']:.3f}"
        )
    for p in d.get("problems", []):
        console.print(f"  [yellow]problem:[/] {p}", highlight=False)
    console.print(f"  wrote {', '.join(d.get('outputs', {}).values())}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("reconstruct")(reconstruct)

"""`orbitscan pose`: where the camera was, from known points or lines in one photo, or
relative to another photo."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from orbitscan.cli.common import CliError, check_image_size, console, native_stderr_held, print_json
from orbitscan.core.pose import (
    CameraPose,
    RelativePose,
    estimate_pose_from_lines,
    estimate_pose_from_points,
    estimate_relative_pose,
    intrinsics_for_image,
)
from orbitscan.io.cameras import find_camera
from orbitscan.io.pose_inputs import (
    read_image_rgb,
    read_line_correspondences,
    read_point_correspondences,
)

CAMERA_HELP = "Camera key from `orbitscan cameras` (e.g. phantom4); its intrinsics are used."
CAMERA_FILE_HELP = "Extra camera TOML file merged into the database."

pose_app = typer.Typer(
    help="Camera pose: from known world points (--points) or lines (--lines) seen in a photo, "
    "or `relative A.jpg B.jpg` for the pose of one photo relative to another.",
    invoke_without_command=True,
)


def _print_rows(title: str, rows: list[tuple[str, str]]) -> None:
    console.print(title, markup=False, highlight=False)
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        console.print(f"  {k:<{width}}  {v}", markup=False, highlight=False)


def _absolute_json(pose: CameraPose) -> dict[str, Any]:
    return {
        "heading_deg": pose.heading_deg,
        "pitch_deg": pose.pitch_deg,
        "roll_deg": pose.roll_deg,
        "position_m": pose.position_in_world.tolist(),
        "height_m": pose.height_m,
        "reprojection_rms_px": pose.reprojection_rms_px,
        "inliers": pose.inliers,
        "correspondences": len(pose.inlier_mask),
        "method": pose.method,
        "world_from_camera": pose.world_from_camera.tolist(),
    }


@pose_app.callback()
def pose(
    ctx: typer.Context,
    camera: str | None = typer.Option(None, "--camera", help=CAMERA_HELP),
    points: Path | None = typer.Option(
        None, "--points", help="CSV x,y,z,u,v: world ENU metres and pixels, a row each."
    ),
    lines: Path | None = typer.Option(
        None,
        "--lines",
        help="CSV x1,y1,z1,x2,y2,z2,u1,v1,u2,v2: two world points on a line, two pixels on its "
        "image.",
    ),
    camera_file: Path | None = typer.Option(
        None, "--camera-file", "--cameras", help=CAMERA_FILE_HELP
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Camera pose from known points or lines in one photo (or `relative` for two photos)."""
    if ctx.invoked_subcommand is not None:
        if points is not None or lines is not None:
            raise CliError(
                f"--points/--lines belong to `orbitscan pose`, not to `{ctx.invoked_subcommand}`"
            )
        return
    if (points is None) == (lines is None):
        raise CliError(
            "give one of --points P.csv or --lines L.csv (or `orbitscan pose relative A.jpg B.jpg`)"
        )
    if camera is None:
        raise CliError("--camera is required; e.g. --camera phantom4 (see `orbitscan cameras`)")
    k = find_camera(camera, camera_file).intrinsics
    if points is not None:
        world, uv = read_point_correspondences(points)
        result = estimate_pose_from_points(world, uv, k)
    else:
        assert lines is not None
        ends, uv_lines = read_line_correspondences(lines)
        result = estimate_pose_from_lines(ends, uv_lines, k)
    if not isinstance(result, CameraPose):
        raise CliError(f"no pose: {result.reason}")
    if json_out:
        print_json(_absolute_json(result))
        return
    x, y, z = result.position_in_world
    _print_rows(
        f"camera pose from {len(result.inlier_mask)} {result.method}",
        [
            ("heading", f"{result.heading_deg:.2f}° (clockwise from north)"),
            ("pitch", f"{result.pitch_deg:.2f}° (0 level, -90 straight down)"),
            ("roll", f"{result.roll_deg:.2f}°"),
            ("position", f"E {x:.3f} m, N {y:.3f} m, U {z:.3f} m"),
            ("height", f"{result.height_m:.3f} m"),
            ("reprojection RMS", f"{result.reprojection_rms_px:.3f} px"),
            ("inliers", f"{result.inliers} of {len(result.inlier_mask)}"),
        ],
    )


def _read_photo(path: Path) -> Any:
    """A photo as RGB, its size checked from the header first and the decoder's own complaints
    (libpng, libjpeg on file descriptor 2) folded into the one error line."""
    if path.is_file():
        check_image_size(path)
    try:
        with native_stderr_held() as decoder_said:
            return read_image_rgb(path)
    except ValueError as exc:
        said = (
            "; ".join(line for line in decoder_said[0].splitlines() if line) if decoder_said else ""
        )
        raise ValueError(f"{exc}{f' ({said})' if said else ''}") from None


@pose_app.command("relative")
def relative(
    image_a: Path = typer.Argument(..., help="The first photo (the reference)."),
    image_b: Path = typer.Argument(..., help="The second photo."),
    camera: str = typer.Option(..., "--camera", help=CAMERA_HELP),
    camera_file: Path | None = typer.Option(
        None, "--camera-file", "--cameras", help=CAMERA_FILE_HELP
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Pose of photo B relative to photo A (SIFT, essential matrix), translation up to scale."""
    spec = find_camera(camera, camera_file)
    a = _read_photo(image_a)
    b = _read_photo(image_b)
    if a.shape != b.shape:
        raise CliError(
            f"{image_a} is {a.shape[1]}x{a.shape[0]} px but {image_b} {b.shape[1]}x{b.shape[0]}; "
            "accepted: two photos of the same size from one camera"
        )
    k = intrinsics_for_image(spec.intrinsics, a.shape[1], a.shape[0])
    result = estimate_relative_pose(a, b, k)
    if not isinstance(result, RelativePose):
        raise CliError(f"no relative pose: {result.reason}")
    out = {
        "rotation_deg": result.rotation_deg,
        "heading_deg": result.heading_deg,
        "pitch_deg": result.pitch_deg,
        "roll_deg": result.roll_deg,
        "translation_dir": result.translation_dir.tolist(),
        "inliers": result.inliers,
        "matches": result.matches,
        "epipolar_rms_px": result.epipolar_rms_px,
        "parallax_deg": result.parallax_deg,
    }
    if json_out:
        print_json(out)
        return
    tx, ty, tz = out["translation_dir"]
    _print_rows(
        f"{image_b.name} relative to {image_a.name}",
        [
            ("rotation", f"{out['rotation_deg']:.3f}°"),
            ("heading", f"{out['heading_deg']:.3f}° (right of A's axis positive)"),
            ("pitch", f"{out['pitch_deg']:.3f}° (up positive)"),
            ("roll", f"{out['roll_deg']:.3f}°"),
            ("translation direction", f"({tx:.4f}, {ty:.4f}, {tz:.4f}) in A's optical frame"),
            ("inliers", f"{out['inliers']} of {out['matches']} matches"),
            ("epipolar RMS", f"{out['epipolar_rms_px']:.3f} px"),
            ("parallax", f"{out['parallax_deg']:.2f}° (median)"),
        ],
    )


def register(app: typer.Typer) -> None:
    app.add_typer(pose_app, name="pose")

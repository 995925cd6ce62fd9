"""`orbitscan calibrate` and `orbitscan detect`: marker colour calibration and ball detection."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import typer

from orbitscan.cli.common import (
    CliError,
    check_file_numbers,
    check_image_size,
    check_number,
    console,
    err_console,
    native_stderr_held,
    parse_xy,
    print_json,
)
from orbitscan.core.markers import Marker, calibrate_markers, detect_markers, params_for_image
from orbitscan.core.markers.ground import ground_advice
from orbitscan.io.calibration import load_calibration, save_calibration
from orbitscan.io.jsonable import to_jsonable


def read_rgb(path: Path) -> np.ndarray:
    """An image file as RGB (uint8 or uint16); ValueError with a clear reason otherwise."""
    if not path.is_file():
        raise ValueError(f"image {str(path)!r} does not exist")
    check_image_size(path)
    data = np.fromfile(str(path), dtype=np.uint8)
    with native_stderr_held() as decoder_said:  # libpng and libjpeg complain on fd 2
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    said = "; ".join(line for line in decoder_said[0].splitlines() if line) if decoder_said else ""
    if img is None or "premature end" in said.lower():  # truncated: part of it is made up
        why = f": {said}" if said else ""
        raise ValueError(
            f"image {str(path)!r} cannot be decoded (corrupt, truncated or not an image{why}); "
            "give a PNG or JPEG file"
        )
    if img.ndim == 2:
        return img  # detect_markers reports that colour is needed
    if img.shape[2] == 4:
        return np.ascontiguousarray(img[..., [2, 1, 0, 3]])
    return np.ascontiguousarray(img[..., ::-1])


def calibrate(
    reference: Path = typer.Argument(..., help="Reference photo of one marker."),
    point: str | None = typer.Option(None, "--point", help="Pixel U,V on the marker."),
    box: str | None = typer.Option(None, "--box", help="Pixel box X,Y,W,H around the marker."),
    output: Path = typer.Option(..., "-o", "--output", help="Calibration TOML file to write."),
    json_out: bool = typer.Option(False, "--json", help="Print the calibration as JSON."),
) -> None:
    """Measure the marker colour from one photo (automatic when no point or box is given)."""
    if point is not None and box is not None:
        raise CliError("give either --point or --box, not both")
    image = read_rgb(reference)
    pt = parse_xy(point, what="--point") if point is not None else None
    bx = parse_xy(box, what="--box", n=4) if box is not None else None
    cal = calibrate_markers(
        image,
        point=(pt[0], pt[1]) if pt is not None else None,
        box=tuple(round(b) for b in bx) if bx is not None else None,  # type: ignore[arg-type]
    )
    save_calibration(cal, output)
    if json_out:
        print_json(cal)
    else:
        r, g, b = cal.mean_rgb
        console.print(
            f"marker colour RGB ({r:.0f}, {g:.0f}, {b:.0f}) from {cal.n_pixels} pixels -> {output}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    advice = ground_advice(cal)
    if advice:  # the ball's colour against the photo's ground, on stderr (also with --json)
        err_console.print(advice, markup=False, highlight=False, soft_wrap=True)


def _draw_overlay(image: np.ndarray, markers: tuple[Marker, ...], path: Path) -> None:
    rgb = image[..., :3]
    if rgb.dtype != np.uint8:
        rgb = (rgb / 257).astype(np.uint8)
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    thick = max(1, round(max(bgr.shape[:2]) / 800))
    for m in markers:
        colour = (0, 200, 255) if m.partial else (0, 255, 0)
        centre = (round(m.u * 16), round(m.v * 16))
        cv2.circle(bgr, centre, round(m.radius_px * 16), colour, thick, cv2.LINE_AA, shift=4)
        s = max(3, round(m.radius_px * 0.3))
        cu, cv_ = round(m.u), round(m.v)
        cv2.line(bgr, (cu - s, cv_), (cu + s, cv_), (255, 0, 255), thick)
        cv2.line(bgr, (cu, cv_ - s), (cu, cv_ + s), (255, 0, 255), thick)
    if not cv2.imwrite(str(path), bgr):
        raise ValueError(f"cannot write overlay {str(path)!r}")


def _make_overlay_dir(folder: Path) -> None:
    """Create the --overlay folder up front: naming a file is an error before any image is read."""
    if folder.exists() and not folder.is_dir():
        raise CliError(f"--overlay {str(folder)!r} is a file; give a folder for the annotated PNGs")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(
            f"--overlay {str(folder)!r}: cannot create the folder ({exc.strerror or exc}); "
            "give a folder that can be written"
        ) from exc


def detect(
    images: list[Path] = typer.Argument(..., help="Images to search for markers."),
    calibration: Path = typer.Option(..., "--calibration", help="Calibration TOML file."),
    method: str = typer.Option("default", "--method", help="default or paper."),
    min_radius: float | None = typer.Option(
        None,
        "--min-radius",
        help="Smallest marker radius (px); default: half the calibrated ball's, at least 3.",
    ),
    max_radius: float | None = typer.Option(
        None, "--max-radius", help="Largest marker radius (px); default: twice the calibrated."
    ),
    json_out: bool = typer.Option(
        False, "--json", help="JSON Lines: one compact object per image."
    ),
    overlay: Path | None = typer.Option(None, "--overlay", help="Write annotated PNGs here."),
) -> None:
    """Detect ball markers; a bad image is reported in one line and the others still run."""
    if method not in ("default", "paper"):
        raise CliError(f"--method must be 'default' or 'paper', got {method!r}")
    check_file_numbers(calibration, what="calibration file")
    cal = load_calibration(calibration)
    if overlay is not None:
        _make_overlay_dir(overlay)
    for name, value in (("--min-radius", min_radius), ("--max-radius", max_radius)):
        if value is not None:
            check_number(value, what=name, lo=1.0, hi=10000.0, unit="px")
    if min_radius is not None and max_radius is not None and max_radius < min_radius:
        raise CliError(
            f"--max-radius {max_radius:g} is below --min-radius {min_radius:g}; accepted: "
            "a largest radius at least the smallest"
        )
    failures = 0
    for path in images:
        try:
            image = read_rgb(path)
            # the size limits follow from the calibrated ball, scaled to this image's width
            params = params_for_image(
                cal, image.shape[1], min_radius_px=min_radius, max_radius_px=max_radius
            )
            markers = detect_markers(image, cal, method=method, params=params)  # type: ignore[arg-type]
        except ValueError as exc:
            err_console.print(
                f"orbitscan: error: {exc}", markup=False, highlight=False, soft_wrap=True
            )
            failures += 1
            continue
        if overlay is not None:
            _draw_overlay(image, markers, overlay / f"{path.stem}_markers.png")
        if json_out:
            rows: list[dict[str, Any]] = [
                {
                    "u": round(m.u, 3),
                    "v": round(m.v, 3),
                    "radius_px": round(m.radius_px, 3),
                    "circularity": round(m.circularity, 3),
                    "score": round(m.score, 3),
                    "partial": m.partial,
                }
                for m in markers
            ]
            doc = {
                "image": str(path),
                "min_radius_px": round(params.min_radius_px, 3),
                "max_radius_px": round(params.max_radius_px, 3),
                "markers": rows,
            }
            print(json.dumps(to_jsonable(doc), separators=(",", ":")), flush=True)
        else:
            console.print(
                f"{path}: {len(markers)} marker(s)", markup=False, highlight=False, soft_wrap=True
            )
            for m in markers:
                flag = " partial" if m.partial else ""
                console.print(
                    f"  u={m.u:.2f} v={m.v:.2f} r={m.radius_px:.2f}px "
                    f"circ={m.circularity:.2f} score={m.score:.2f}{flag}",
                    markup=False,
                    highlight=False,
                    soft_wrap=True,
                )
    if failures:
        raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    app.command("calibrate")(calibrate)
    app.command("detect")(detect)

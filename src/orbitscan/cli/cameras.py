"""`orbitscan cameras`: the camera database."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from orbitscan.cli.common import check_file_numbers, console, print_json
from orbitscan.io.cameras import load_camera_database


def cameras(
    file: Path | None = typer.Option(None, "--file", help="Extra camera TOML file to merge in."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """List the known cameras (the shipped database plus an optional user file)."""
    check_file_numbers(file, what="camera file")
    db = load_camera_database(file)
    rows: list[dict[str, Any]] = []
    for key, spec in sorted(db.items()):
        k = spec.intrinsics
        rows.append(
            {
                "key": key,
                "name": spec.name,
                "sensor_mm": [spec.sensor_width_mm, spec.sensor_height_mm],
                "focal_mm": spec.focal_mm,
                "focal_35mm": round(spec.focal_35mm, 1),
                "resolution_px": [spec.width_px, spec.height_px],
                "hfov_deg": round(k.hfov_deg, 2),
                "vfov_deg": round(k.vfov_deg, 2),
                "min_photo_interval_s": spec.min_photo_interval_s,
            }
        )
    if json_out:
        print_json(rows)
        return
    table = Table(title="Cameras")
    for col in ("key", "name", "sensor (mm)", "focal (mm)", "35mm eq", "pixels", "HFOV", "VFOV"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["key"],
            r["name"],
            "{} x {}".format(*r["sensor_mm"]),
            f"{r['focal_mm']}",
            f"{r['focal_35mm']}",
            "{} x {}".format(*r["resolution_px"]),
            f"{r['hfov_deg']}°",
            f"{r['vfov_deg']}°",
        )
    console.print(table)


def register(app: typer.Typer) -> None:
    app.command("cameras")(cameras)

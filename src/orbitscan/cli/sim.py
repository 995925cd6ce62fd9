"""`orbitscan sim ...`: look at simulator scenes before flying them."""

from __future__ import annotations

from pathlib import Path

import typer

from orbitscan.cli.common import CliError, check_file_numbers, console, print_json

__all__ = ["register"]

# Two views of this width take about 1 GB to render (2400 px: 1.1 GB, 4000 px: 1.9 GB and 9 s).
MAX_WIDTH_PX = 1920

sim_app = typer.Typer(
    name="sim",
    help="The built-in simulator: preview and list scenes.",
    no_args_is_help=True,
)


def _check_out(out: Path) -> None:
    """Refuse an --out the PNG cannot be written to before rendering it (and make its folder)."""
    if out.is_dir():
        raise CliError(f"--out {out} is a folder; give a .png file name")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(
            f"--out {out}: cannot create its folder ({exc.strerror or exc}); "
            "give a .png file name in a folder that can be written"
        ) from exc


@sim_app.command("preview")
def preview(
    scene_file: Path | None = typer.Argument(
        None, help="Scene TOML file or shipped scene name (default: the shipped default scene)."
    ),
    out: Path = typer.Option(Path("preview.png"), "-o", "--out", help="Output PNG file."),
    width: int = typer.Option(
        960,
        "--width",
        min=160,
        max=MAX_WIDTH_PX,
        help=f"Width of each view (px, 160 to {MAX_WIDTH_PX}).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Also print the scene summary as JSON."),
) -> None:
    """Draw the scene from the start pose (left) and from above (right) into one PNG."""
    import numpy as np
    from PIL import Image

    from orbitscan.io.cameras import find_camera
    from orbitscan.sim.preview import render_preview
    from orbitscan.sim.scene import load_scene

    if out.suffix.lower() != ".png":
        raise ValueError(f"--out {out}: give a .png file name")
    _check_out(out)
    check_file_numbers(scene_file, what="scene file")
    scene = load_scene(scene_file)
    image, summary = render_preview(scene, find_camera(scene.camera), width_px=width)
    Image.fromarray(np.asarray(image)).save(out)
    if as_json:
        print_json({**summary, "out": str(out)})
    else:
        console.print(
            f"[bold]{scene.name}[/]: {summary['object']}, {summary['markers']} markers; start "
            f"{summary['start_orbit_radius_m']:.1f} m out, {summary['start_height_m']:.1f} m up, "
            f"gimbal {summary['start_gimbal_pitch_deg']:.0f} deg; "
            f"{summary['markers_in_start_view']} markers in view -> {out}"
        )


@sim_app.command("scenes")
def scenes(as_json: bool = typer.Option(False, "--json", help="Print as JSON.")) -> None:
    """List the scenes shipped with orbitscan (use a name wherever a scene file is accepted)."""
    from orbitscan.sim.scene import load_scene, scene_names

    rows = []
    for name in scene_names():
        s = load_scene(name)
        rows.append(
            {
                "name": name,
                "object": s.object.kind,
                "height_m": s.object.height_m,
                "markers": len(s.markers_in_world()),
                "wind_m_s": s.wind.speed_m_s,
                "sun_elevation_deg": s.sun.elevation_deg,
                "backlit": s.sun.backlit,
            }
        )
    if as_json:
        print_json(rows)
        return
    for r in rows:
        console.print(
            f"{r['name']:<12} {r['object']:<9} {r['height_m']:>5.1f} m  {r['markers']:>2} balls  "
            f"wind {r['wind_m_s']:.0f} m/s  sun {r['sun_elevation_deg']:.0f} deg"
            + ("  backlit" if r["backlit"] else "")
        )


def register(app: typer.Typer) -> None:
    app.add_typer(sim_app, name="sim")

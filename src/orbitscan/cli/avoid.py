"""`orbitscan avoid`: obstacle-avoiding routes past towers, poles and houses (seed 003 task 4),
and the Moving AI grid benchmark format."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from orbitscan.cli.common import (
    CliError,
    check_number,
    check_work,
    console,
    parse_length_m,
    parse_xy,
    print_json,
)
from orbitscan.cli.plan.common import GSD_MAX_M, GSD_MIN_M, check_export, parse_length_in
from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.core.planning.avoid.aco import AcoParams
from orbitscan.core.planning.avoid.grid import grid_cells
from orbitscan.core.planning.avoid.legs import (
    LegSetting,
    PhotoLimits,
    apply_leg_settings,
    plan_leg_settings,
)
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.planners import PLANNERS, plan_route
from orbitscan.core.planning.avoid.result import AvoidResult
from orbitscan.core.planning.avoid.rrt3d import OmplParams
from orbitscan.core.planning.avoid.world import MAX_EXTENT_M, World
from orbitscan.io.cameras import find_camera

MAX_SPEED_M_S = 50.0
MAX_MARGIN_M = 100.0


def _world_with_margin(world: World, margin: str | None) -> World:
    if margin is None:
        return world
    value = parse_length_m(margin, what="--margin")
    if not 0 <= value <= MAX_MARGIN_M:
        raise CliError(
            f"--margin {margin!r} is not accepted; accepted: a length from 0 to "
            f"{MAX_MARGIN_M:g}m, e.g. 3m"
        )
    return replace(world, margin_m=value)


def _parse_point(text: str, what: str, world: World) -> tuple[float, float, float]:
    """``--start`` / ``--goal`` X,Y,Z: x and y near the origin, z in the world's band."""
    x, y, z = parse_xy(text, what=what, n=3)
    if not (abs(x) <= MAX_EXTENT_M and abs(y) <= MAX_EXTENT_M):
        raise CliError(
            f"{what} {text!r} is not accepted; accepted: x and y within +-{MAX_EXTENT_M:g} m of "
            "the world's origin (the local frame is flat)"
        )
    if not world.z_min_m <= z <= world.z_max_m:
        raise CliError(
            f"{what} {text!r}: height {z:g} m is not accepted; accepted: z from "
            f"{world.z_min_m:g} to {world.z_max_m:g} m (the world's z_min_m and z_max_m)"
        )
    return (x, y, z)


def _check_grid_work(
    world: World, s: tuple[float, ...], g: tuple[float, ...], planner: str, params: AvoidParams
) -> None:
    """Refuse a planner whose grid (the ant colony's or the 3D height map, built on every run)
    would be too large, before it is allocated; the default planner checks its own grids, which
    it builds only when the straight line is blocked."""
    sizes = {
        "aco": (AcoParams().cell_m, params.max_grid_cells, "ant-colony grid"),
        "rrt": (OmplParams().cell_m, OmplParams().max_cells, "3D height map"),
    }
    if planner not in sizes:
        return
    cell, limit, what = sizes[planner]
    bounds = world.bounds_for(np.array([s, g]))
    check_work(
        grid_cells(bounds, cell),
        what=f"the {cell:g} m {what} over {bounds[2] - bounds[0]:.6g} x "
        f"{bounds[3] - bounds[1]:.6g} m",
        limit=limit,
        unit="cells",
        hint="accepted: a smaller world (bounds_m) or start and goal closer together",
    )


def _result_dict(
    result: AvoidResult, legs: Sequence[LegSetting], elapsed_s: float
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "ok": result.ok,
        "planner": result.planner,
        "reason": result.reason,
        "planning_time_s": elapsed_s,
        "notes": list(result.trace.notes),
    }
    if result.check is not None:
        out["min_clearance_m"] = result.check.min_clearance_m
        out["max_heading_change_deg"] = math.degrees(result.check.max_heading_change_rad)
    if result.route is not None:
        route = result.route
        geo = geodetic_from_enu(route.positions, route.origin)
        out["length_m"] = route.length_m
        out["waypoints"] = [
            {
                "enu_m": list(w.position_in_world),
                "lat_deg": float(g[0]),
                "lon_deg": float(g[1]),
                "alt_m": float(g[2]),
                "speed_m_s": w.speed_m_s,
                "gimbal_pitch_deg": None
                if w.gimbal_pitch is None
                else math.degrees(w.gimbal_pitch),
            }
            for w, g in zip(route.waypoints, geo, strict=True)
        ]
        out["legs"] = [
            {
                "index": leg.index,
                "length_m": leg.length_m,
                "height_m": leg.height_m,
                "max_height_for_gsd_m": leg.max_height_for_gsd_m,
                "speed_m_s": leg.speed_m_s,
                "gimbal_pitch_deg": math.degrees(leg.gimbal_pitch_rad),
                "gsd_cm": leg.gsd_m * 100,
                "blur_px": leg.blur_px,
                "ok": leg.ok,
                "note": leg.note,
            }
            for leg in legs
        ]
    return out


def _print_result(result: AvoidResult, legs: Sequence[LegSetting], elapsed_s: float) -> None:
    if not result.ok or result.route is None:
        console.print(f"[bold red]no route[/]: {result.reason}")
        for n in result.trace.notes:
            console.print(f"  {n}")
        return
    route = result.route
    chk = result.check
    assert chk is not None
    console.print(
        f"[bold]{result.planner}[/]: {len(route.waypoints)} waypoints, {route.length_m:.1f} m, "
        f"min clearance {chk.min_clearance_m:.2f} m, max heading change "
        f"{math.degrees(chk.max_heading_change_rad):.1f} deg, planned in {elapsed_s * 1000:.0f} ms"
    )
    geo = geodetic_from_enu(route.positions, route.origin)
    table = Table(title="waypoints (ENU m and WGS84)")
    for col in ("#", "x", "y", "z", "lat", "lon", "alt", "speed m/s"):
        table.add_column(col, justify="right")
    for i, (w, g) in enumerate(zip(route.waypoints, geo, strict=True)):
        x, y, z = w.position_in_world
        table.add_row(
            str(i),
            f"{x:.1f}",
            f"{y:.1f}",
            f"{z:.1f}",
            f"{g[0]:.6f}",
            f"{g[1]:.6f}",
            f"{g[2]:.1f}",
            "-" if w.speed_m_s is None else f"{w.speed_m_s:.1f}",
        )
    console.print(table)
    bad = [leg for leg in legs if not leg.ok]
    if legs:
        v = min(leg.speed_m_s for leg in legs)
        gsd = max(leg.gsd_m for leg in legs)
        console.print(
            f"legs: speed {v:.1f}..{max(leg.speed_m_s for leg in legs):.1f} m/s, worst GSD "
            f"{gsd * 100:.2f} cm/px, gimbal {math.degrees(legs[0].gimbal_pitch_rad):.0f} deg, "
            f"height limit for the GSD {legs[0].max_height_for_gsd_m:.1f} m"
        )
    for leg in bad[:5]:
        console.print(f"  leg {leg.index}: {leg.note}")


def avoid(
    world_file: Path | None = typer.Option(
        None, "--world", help="World file (.toml or .geojson) with towers, poles and houses."
    ),
    start: str | None = typer.Option(None, "--start", help="Start X,Y,Z in ENU metres."),
    goal: str | None = typer.Option(None, "--goal", help="Goal X,Y,Z in ENU metres."),
    planner: str = typer.Option(
        "default",
        "--planner",
        help=f"One of: {', '.join(PLANNERS)} (apf and aco are the seed paper's methods).",
    ),
    margin: str | None = typer.Option(
        None, "--margin", help="Override the world's safety margin, e.g. 3m."
    ),
    camera: str = typer.Option(
        "phantom4", "--camera", help="Camera key for the per-leg GSD and blur limits."
    ),
    max_gsd: str = typer.Option(
        "3cm", "--max-gsd", help="Largest acceptable ground sample distance per pixel."
    ),
    max_blur: float = typer.Option(
        1.0, "--max-blur-px", help="Largest acceptable motion blur in pixels."
    ),
    speed: float = typer.Option(8.0, "--speed", help="Cruise speed in m/s (sets the turn radius)."),
    plot: Path | None = typer.Option(
        None, "--plot", help="Write a PNG with top view and side profile."
    ),
    export: Path | None = typer.Option(
        None, "--export", help="Write the route: .plan, .kml, .csv or .geojson."
    ),
    movingai: Path | None = typer.Option(
        None, "--movingai", help="Moving AI .map file (benchmark mode)."
    ),
    scen: Path | None = typer.Option(None, "--scen", help="Moving AI .scen file for --movingai."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
) -> None:
    """Plan a route around obstacles, or run Moving AI benchmark scenarios.

    Example: orbitscan avoid --world site.toml --start 0,0,15 --goal 90,80,15 --plot route.png
    """
    # every option is checked, also those the benchmark mode does not use
    if planner not in PLANNERS:
        raise CliError(f"--planner: unknown planner {planner!r}; accepted: {', '.join(PLANNERS)}")
    check_number(speed, what="--speed", lo=0, lo_open=True, hi=MAX_SPEED_M_S, unit="m/s")
    check_number(max_blur, what="--max-blur-px", lo=0, lo_open=True, hi=100, unit="px")
    max_gsd_m = parse_length_in(max_gsd, "--max-gsd", GSD_MIN_M, GSD_MAX_M)
    check_export(export)
    if movingai is not None or scen is not None:
        route_options = {"--world": world_file, "--start": start, "--goal": goal,
                         "--margin": margin, "--plot": plot, "--export": export}  # fmt: skip
        _refuse_route_options([k for k, v in route_options.items() if v is not None])
        _run_movingai(movingai, scen, as_json)
        return
    if world_file is None or start is None or goal is None:
        raise CliError("give --world, --start and --goal (or --movingai MAP --scen FILE)")
    from orbitscan.io.obstacles import read_world

    world = _world_with_margin(read_world(world_file), margin)
    s = _parse_point(start, "--start", world)
    g = _parse_point(goal, "--goal", world)
    params = AvoidParams(cruise_speed_m_s=speed)
    _check_grid_work(world, s, g, planner, params)
    limits = PhotoLimits(max_gsd_m=max_gsd_m, max_blur_px=max_blur)
    cam = find_camera(camera)
    t0 = time.perf_counter()
    result = plan_route(world, s, g, planner=planner, params=params)
    elapsed = time.perf_counter() - t0
    legs: tuple[LegSetting, ...] = ()
    if result.route is not None:
        legs = plan_leg_settings(result.route, cam, limits, max_speed_m_s=speed)
        result = replace(result, route=apply_leg_settings(result.route, legs))
    if plot is not None:
        from orbitscan.io.avoid_plots import plot_avoid

        plot_avoid(
            world, [result], plot, start=s, goal=g, title=f"{world.name}: {result.planner} planner"
        )
    if export is not None and result.route is not None:
        from orbitscan.io.exports import export_route

        export_route(result.route, export, ceiling_m=world.z_max_m)
    if as_json:
        out = _result_dict(result, legs, elapsed)
        if plot is not None:
            out["plot"] = str(plot)
        if export is not None and result.route is not None:
            out["export"] = str(export)
        print_json(out)
    else:
        _print_result(result, legs, elapsed)
        if plot is not None:
            console.print(f"plot: {plot}")
        if export is not None and result.route is not None:
            console.print(f"route written to {export}")
    if not result.ok:
        raise typer.Exit(1)


def _refuse_route_options(given: list[str]) -> None:
    """The Moving AI benchmark takes no route options: refused rather than ignored."""
    if given:
        raise CliError(
            f"{', '.join(given)}: not used by the Moving AI benchmark (--movingai, --scen); "
            "accepted: either --movingai MAP --scen FILE, or --world, --start and --goal"
        )


def _run_movingai(map_path: Path | None, scen_path: Path | None, as_json: bool) -> None:
    if map_path is None or scen_path is None:
        raise CliError("--movingai MAP.map needs --scen FILE.scen (and vice versa)")
    from orbitscan.core.planning.movingai import run_scenarios
    from orbitscan.io.obstacles import read_movingai

    grid, scenarios = read_movingai(map_path, scen_path)
    t0 = time.perf_counter()
    results = run_scenarios(grid, scenarios)
    elapsed = time.perf_counter() - t0
    n_ok = sum(r.ok for r in results)
    worst = max((abs(r.ratio - 1.0) for r in results if math.isfinite(r.ratio)), default=0.0)
    mismatches = [
        {
            "start": r.scenario.start_xy,
            "goal": r.scenario.goal_xy,
            "optimal": r.scenario.optimal_length,
            "astar": r.cost,
        }
        for r in results
        if not r.ok
    ][:20]
    summary: dict[str, Any] = {
        "map": grid.name,
        "width": grid.width,
        "height": grid.height,
        "scenarios": len(results),
        "matching_optimal": n_ok,
        "unreachable": sum(not r.scenario.reachable for r in results),
        "max_relative_error": worst,
        "time_s": elapsed,
        "mismatches": mismatches,
    }
    if as_json:
        print_json(summary)
    else:
        console.print(
            f"{grid.name} ({grid.width}x{grid.height}): A* matches the optimal length on "
            f"{n_ok}/{len(results)} scenarios (max relative error {worst:.2e}), {elapsed:.2f} s"
        )
        for m in mismatches:
            console.print(f"  mismatch {m}")
    if n_ok != len(results):
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("avoid")(avoid)

"""Plots of obstacle-avoiding routes: top view and side profile with obstacles, safety margin and
the route (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.result import AvoidResult
from orbitscan.core.planning.avoid.world import Cylinder, Prism, World
from orbitscan.io.figures import load_pyplot, save_figure

__all__ = ["plot_avoid"]

_STAGE_STYLE = {
    "grid": dict(color="0.6", lw=0.8, ls=":"),
    "shortcut": dict(color="tab:orange", lw=1.0, ls="--"),
    "taut": dict(color="tab:purple", lw=1.0, ls="--"),
    "visibility": dict(color="tab:olive", lw=1.0, ls="--"),
    "apf": dict(color="tab:orange", lw=1.0, ls="--"),
    "aco": dict(color="tab:orange", lw=1.0, ls="--"),
    "ompl": dict(color="0.6", lw=0.8, ls=":"),
    "simplified": dict(color="tab:orange", lw=1.0, ls="--"),
}


def _margin_outline(obstacle: Cylinder | Prism, margin_m: float) -> NDArray[np.float64]:
    import shapely

    if isinstance(obstacle, Cylinder):
        geom = shapely.Point(obstacle.center_xy_m).buffer(
            obstacle.radius_m + margin_m, quad_segs=16
        )
    else:
        geom = shapely.Polygon(obstacle.footprint_xy_m).buffer(margin_m, quad_segs=8)
    return np.asarray(geom.exterior.coords)


def plot_avoid(
    world: World,
    results: Sequence[AvoidResult],
    path: Path | str,
    *,
    start: Sequence[float],
    goal: Sequence[float],
    title: str | None = None,
) -> Path:
    """Write a PNG with the top view (obstacles, margin, every result's final path and, for the
    first, its intermediate stages) and the side profile (altitude along the first successful
    route, with the heights of the obstacles it passes within the margin + 3 m)."""
    plt = load_pyplot()
    fig, (ax, axp) = plt.subplots(
        1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1.0]}, constrained_layout=True
    )
    top = max([o.height_m for o in world.obstacles], default=1.0)
    _draw_obstacles(ax, world, plt.get_cmap("Greys"), top)
    first_ok = next((r for r in results if r.ok and r.route is not None), None)
    _draw_results(ax, results)
    _finish_top_view(ax, world, start, goal)
    if first_ok is not None and first_ok.route is not None:
        _draw_profile(axp, world, first_ok, top)
    else:
        axp.text(0.5, 0.5, "no valid route", ha="center", va="center", transform=axp.transAxes)
    if title:
        fig.suptitle(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out, tight=False)  # constrained_layout lays it out
    return out


def _draw_obstacles(ax: Any, world: World, cmap: Any, top: float) -> None:
    """Footprints shaded by height, with the safety margin dashed around them."""
    from matplotlib.patches import Circle, Polygon

    for o in world.obstacles:
        shade = cmap(0.35 + 0.55 * o.height_m / top)
        if isinstance(o, Cylinder):
            ax.add_patch(Circle(o.center_xy_m, o.radius_m, color=shade, zorder=2))
        else:
            ax.add_patch(Polygon(np.asarray(o.footprint_xy_m), closed=True, color=shade, zorder=2))
        ring = _margin_outline(o, world.margin_m)
        ax.plot(ring[:, 0], ring[:, 1], color="tab:red", lw=0.7, ls="--", zorder=3)


def _draw_results(ax: Any, results: Sequence[AvoidResult]) -> None:
    """Every result's route (or, for a failure, its last stage) and the first one's stages."""
    colors = ["tab:blue", "tab:green", "tab:red", "tab:cyan", "tab:brown"]
    for i, r in enumerate(results):
        if i == 0:
            for name, pts in r.trace.stages.items():
                if name in _STAGE_STYLE and len(pts) > 1:
                    ax.plot(
                        pts[:, 0],
                        pts[:, 1],
                        label=f"{r.planner}: {name}",
                        zorder=4,
                        **_STAGE_STYLE[name],
                    )  # type: ignore[arg-type]
        if r.ok and r.route is not None:
            p = r.route.positions
            ax.plot(
                p[:, 0],
                p[:, 1],
                color=colors[i % len(colors)],
                lw=2.2,
                zorder=5,
                label=f"{r.planner}: {r.route.length_m:.1f} m, clearance "
                f"{r.check.min_clearance_m:.2f} m"
                if r.check
                else r.planner,
            )
        else:
            last = list(r.trace.stages.values())[-1] if r.trace.stages else None
            if last is not None and len(last) > 1:
                ax.plot(
                    last[:, 0],
                    last[:, 1],
                    color=colors[i % len(colors)],
                    lw=1.2,
                    ls="-.",
                    zorder=5,
                    label=f"{r.planner}: FAILED ({r.reason[:40]})",
                )


def _finish_top_view(ax: Any, world: World, start: Sequence[float], goal: Sequence[float]) -> None:
    """Start and goal markers, limits, labels and legend of the top view."""
    ax.plot(*start[:2], marker="o", color="k", ms=8, zorder=6, label="start")
    ax.plot(*goal[:2], marker="*", color="gold", mec="k", ms=14, zorder=6, label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    if world.bounds_xy_m is not None:
        b = world.bounds_xy_m
        ax.set_xlim(b[0], b[2])
        ax.set_ylim(b[1], b[3])
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("top view (dashed red: safety margin)")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)


def _draw_profile(axp: Any, world: World, result: AvoidResult, top: float) -> None:
    """Altitude along the route, with the obstacles it passes within the margin + 3 m (their
    height over the stretch where they are that close, labelled with the horizontal gap)."""
    assert result.route is not None
    p = result.route.positions
    seg = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    dense_t = np.linspace(0, s[-1], 400)
    dense = np.column_stack([np.interp(dense_t, s, p[:, 0]), np.interp(dense_t, s, p[:, 1])])
    for o in world.obstacles:
        if isinstance(o, Cylinder):
            d = np.hypot(*(dense - np.asarray(o.center_xy_m)).T) - o.radius_m
        else:
            import shapely

            poly = shapely.Polygon(o.footprint_xy_m)
            d = shapely.distance(poly, shapely.points(dense))
        near = d < world.margin_m + 3.0
        if not near.any():
            continue
        k = int(np.argmin(d))
        along = dense_t[near]
        alpha = float(np.clip(1.0 - d[k] / (world.margin_m + 3.0), 0.15, 0.9))
        axp.fill_between([along.min(), along.max()], 0, o.height_m, color="0.4", alpha=alpha, lw=0)
        axp.text(dense_t[k], o.height_m, f"{d[k]:.1f} m", fontsize=6, ha="center", va="bottom")
    axp.plot(s, p[:, 2], color="tab:blue", lw=2, label=f"{result.planner} altitude")
    axp.axhline(world.z_min_m, color="tab:green", ls="--", lw=0.8, label="ground clearance")
    axp.axhline(world.z_max_m, color="tab:red", ls="--", lw=0.8, label="ceiling")
    axp.set_ylim(0, max(world.z_max_m, top) * 1.05)
    axp.set_xlabel("distance along route (m)")
    axp.set_ylabel("altitude (m)")
    axp.set_title("side profile (grey: obstacles near the route, label: horizontal gap)")
    axp.legend(fontsize=7)
    axp.grid(alpha=0.3)

"""PNG plots of plans: top view with photo footprints, 3D view with the object's bounding volume,
and the shooting-angle objective curve."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.patches import Polygon as MplPolygon
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.core.photogrammetry import ShootingAngle, ground_footprint
from orbitscan.core.planning.budget import PhotoShot, route_photos
from orbitscan.core.planning.route import Route

__all__ = ["plot_angle_objective", "plot_plan", "plot_route_3d", "plot_top_view"]

# Above this many shots each plot draws its footprints and rays as one collection: one artist per
# shot costs milliseconds, minutes for a large survey. Smaller plans draw as they always did.
MANY_SHOTS = 1000


def _photo_footprints(
    shots: Sequence[PhotoShot], camera: CameraIntrinsics, ground_z_m: float, max_range_m: float
) -> list[NDArray[np.float64]]:
    """Ground footprints of downward shots; for shots within 45° of the horizon (orbits) the
    horizontal field of view as a wedge ``max_range_m`` long, which is what reads on a map."""
    out = []
    half = camera.hfov / 2.0
    for s in shots:
        if s.yaw is None or s.gimbal_pitch is None:
            continue
        if s.gimbal_pitch > -math.pi / 4:
            x, y, _ = s.position_in_world
            t = s.yaw + np.linspace(-half, half, 9)
            rim = np.stack([x + max_range_m * np.cos(t), y + max_range_m * np.sin(t)], axis=1)
            out.append(np.vstack([[x, y], rim]))
            continue
        pose = world_from_camera(s.position_in_world, s.yaw, s.gimbal_pitch)
        out.append(
            ground_footprint(camera, pose, ground_z_m=ground_z_m, max_range_m=max_range_m)[:, :2]
        )
    return out


def plot_top_view(
    route: Route,
    path: Path | str,
    *,
    camera: CameraIntrinsics | None = None,
    object_xy: ArrayLike | None = None,
    area_xy: ArrayLike | None = None,
    footprint_range_m: float | None = None,
    title: str | None = None,
) -> Path:
    """Top view (ENU metres): path, photo positions with heading ticks, the object's outline or
    survey area, and each photo's ground footprint (rays cut at ``footprint_range_m``)."""
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    pos = route.positions
    shots = route_photos(route)
    if camera is not None and shots:
        span = float(np.ptp(pos[:, :2], axis=0).max()) if len(pos) > 1 else 10.0
        rng = footprint_range_m or max(span, 1.0)
        # Above MANY_SHOTS: one artist, and only every k-th footprint: filling thousands of
        # translucent wedges takes Agg a millisecond each, and they would cover the map anyway.
        k = math.ceil(len(shots) / MANY_SHOTS) if len(shots) > MANY_SHOTS else 1
        fps = _photo_footprints(shots[::k], camera, 0.0, rng)
        if k > 1:
            ax.add_collection(
                PolyCollection(fps, closed=True, facecolor="tab:blue", edgecolor="tab:blue",
                               alpha=0.05, lw=0.5, label=f"photo footprints / views (1 in {k})")
            )  # fmt: skip
        for i, fp in enumerate(fps if k == 1 else []):
            ax.add_patch(
                MplPolygon(fp, closed=True, facecolor="tab:blue", edgecolor="tab:blue",
                           alpha=0.05, lw=0.5,
                           label="photo footprints / views" if i == 0 else None)
            )  # fmt: skip
    if area_xy is not None:
        a = np.asarray(area_xy, dtype=float)
        ax.add_patch(MplPolygon(a, closed=True, fill=False, edgecolor="tab:green", lw=2,
                                label="survey area"))  # fmt: skip
    if object_xy is not None:
        o = np.asarray(object_xy, dtype=float)
        ax.add_patch(MplPolygon(o, closed=True, facecolor="0.6", edgecolor="k", lw=1.5,
                                label="object"))  # fmt: skip
    if len(pos):
        ax.plot(pos[:, 0], pos[:, 1], "-", color="tab:orange", lw=1.2, label="flight path")
        ax.plot(pos[0, 0], pos[0, 1], "^", color="tab:red", ms=10, label="start")
    if shots:
        sp = np.array([s.position_in_world for s in shots])
        ax.plot(sp[:, 0], sp[:, 1], "o", color="tab:red", ms=3.5, label=f"photos ({len(shots)})")
        arrow = 0.03 * max(float(np.ptp(sp[:, :2], axis=0).max()), 1.0)
        ticks = [
            ((x, y), (x + arrow * math.cos(s.yaw), y + arrow * math.sin(s.yaw)))
            for s in shots
            if s.yaw is not None
            for x, y in [s.position_in_world[:2]]
        ]
        if len(ticks) > MANY_SHOTS:
            ax.add_collection(LineCollection(ticks, colors="tab:red", linewidths=0.8))
        for p0, p1 in ticks if len(ticks) <= MANY_SHOTS else []:
            ax.plot([p0[0], p1[0]], [p0[1], p1[1]], "-", color="tab:red", lw=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or f"{route.name}: top view")
    p = Path(path)
    fig.tight_layout()
    fig.savefig(p)
    plt.close(fig)
    return p


def plot_route_3d(
    route: Route,
    path: Path | str,
    *,
    object_xy: ArrayLike | None = None,
    object_height_m: float = 0.0,
    title: str | None = None,
) -> Path:
    """3D view of the path, photo positions with viewing directions, and the object's bounding
    volume (its outline extruded to ``object_height_m``)."""
    fig = plt.figure(figsize=(8, 7), dpi=110)
    ax = fig.add_subplot(111, projection="3d")
    pos = route.positions
    if len(pos):
        ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], "-", color="tab:orange", lw=1.0, label="path")
    shots = route_photos(route)
    if shots:
        sp = np.array([s.position_in_world for s in shots])
        ax.scatter(sp[:, 0], sp[:, 1], sp[:, 2], color="tab:red", s=8, label="photos")
        L = 0.06 * max(float(np.ptp(sp, axis=0).max()), 1.0)
        rays = []
        for s in shots:
            if s.yaw is None:
                continue
            pitch = s.gimbal_pitch or 0.0
            d = np.array([math.cos(s.yaw) * math.cos(pitch), math.sin(s.yaw) * math.cos(pitch),
                          math.sin(pitch)])  # fmt: skip
            a = np.asarray(s.position_in_world)
            rays.append((a, a + L * d))
        if len(rays) > MANY_SHOTS:  # one artist for all: one per shot takes ms each
            ax.add_collection3d(Line3DCollection(rays, colors="tab:red", linewidths=0.6))
        for a, b in rays if len(rays) <= MANY_SHOTS else []:
            ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color="tab:red", lw=0.6)
    if object_xy is not None and object_height_m >= 0:
        o = np.asarray(object_xy, dtype=float)
        ring = np.vstack([o, o[:1]])
        for z in (0.0, object_height_m):
            ax.plot(ring[:, 0], ring[:, 1], np.full(len(ring), z), color="k", lw=1.0)
        step = max(1, len(o) // 12)
        for x, y in o[::step]:
            ax.plot([x, x], [y, y], [0.0, object_height_m], color="0.4", lw=0.8)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("up (m)")
    if len(pos):
        lo = np.minimum(pos.min(axis=0), 0.0)
        hi = pos.max(axis=0)
        span = float((hi - lo).max())
        mid = (hi + lo) / 2.0
        ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
        ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
        ax.set_zlim(0.0, max(float(hi[2]), object_height_m, 1.0) * 1.1)
    ax.set_title(title or f"{route.name}: 3D view")
    ax.legend(loc="upper left", fontsize=8)
    p = Path(path)
    fig.tight_layout()
    fig.savefig(p)
    plt.close(fig)
    return p


def plot_plan(
    route: Route,
    path: Path | str,
    *,
    camera: CameraIntrinsics | None = None,
    object_xy: ArrayLike | None = None,
    object_height_m: float = 0.0,
    area_xy: ArrayLike | None = None,
    footprint_range_m: float | None = None,
) -> tuple[Path, Path]:
    """Top view at ``path`` and 3D view next to it (``<stem>_3d.png``)."""
    p = Path(path)
    top = plot_top_view(route, p, camera=camera, object_xy=object_xy, area_xy=area_xy,
                        footprint_range_m=footprint_range_m)  # fmt: skip
    three = plot_route_3d(route, p.with_name(p.stem + "_3d" + (p.suffix or ".png")),
                          object_xy=object_xy if object_xy is not None else area_xy,
                          object_height_m=object_height_m)  # fmt: skip
    return top, three


def plot_angle_objective(result: ShootingAngle, path: Path | str) -> Path:
    """The shooting-angle objective: coarsest GSD over the target region against gimbal pitch,
    with the infeasible pitches shaded and the best one marked."""
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    deg = np.degrees(result.pitches_rad)
    gsd_mm = result.worst_gsd_m * 1000.0
    feasible = np.isfinite(gsd_mm)
    ax.plot(deg[feasible], gsd_mm[feasible], "-", color="tab:blue", lw=2,
            label="coarsest GSD over the region")  # fmt: skip
    step = float(np.diff(deg).mean()) if len(deg) > 1 else 1.0
    for d, ok_frame, ok_blur in zip(deg, result.in_frame, result.blur_ok, strict=True):
        if not ok_frame:
            ax.axvspan(d - step / 2, d + step / 2, color="0.85", lw=0)
        elif not ok_blur:
            ax.axvspan(d - step / 2, d + step / 2, color="mistyrose", lw=0)
    ax.plot([], [], "s", color="0.85", label="region not fully in frame")
    ax.plot([], [], "s", color="mistyrose", label="blur over bound")
    if result:
        best = math.degrees(result.pitch_rad)
        ax.axvline(best, color="tab:red", ls="--", lw=1.2)
        ax.plot(best, result.gsd_max_m * 1000.0, "o", color="tab:red",
                label=f"best {best:.1f}° ({result.gsd_max_m * 1000:.1f} mm/px)")  # fmt: skip
    ax.set_xlabel("gimbal pitch (deg, -90 = nadir)")
    ax.set_ylabel("coarsest GSD (mm/px)")
    ax.set_xlim(deg.min(), deg.max())
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    ax.set_title("Best shooting angle: resolution over the target region")
    p = Path(path)
    fig.tight_layout()
    fig.savefig(p)
    plt.close(fig)
    return p

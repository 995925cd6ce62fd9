"""A two-view PNG preview of a sparse cloud with its cameras: oblique and from above."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.figures import load_pyplot

__all__ = ["write_preview_png"]

_MAX_PLOTTED_POINTS = 30_000


def write_preview_png(
    path: Path,
    points: NDArray[np.float64],
    colours: NDArray[np.uint8],
    camera_centres: NDArray[np.float64],
) -> None:
    """Cloud (N, 3) coloured by (N, 3) uint8 RGB and camera centres (M, 3), seen obliquely and
    from above; written atomically as a PNG."""
    plt = load_pyplot()
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    rgb = np.asarray(colours, dtype=float).reshape(-1, 3) / 255.0
    cams = np.asarray(camera_centres, dtype=float).reshape(-1, 3)
    # Frame the cameras and what they look at, not the far ground: a cube around the camera
    # ring (or the central 90 % of the points without cameras); points outside are not drawn.
    if len(cams) >= 2:
        lo, hi = cams.min(axis=0), cams.max(axis=0)
        half = max(float(np.max(hi - lo)) / 2.0, 1e-3) * 1.15
        centre = (lo + hi) / 2.0
        centre[2] = hi[2] - half  # cameras near the top of the cube, the ground below
    elif len(pts):
        lo, hi = np.percentile(pts, 5, axis=0), np.percentile(pts, 95, axis=0)
        half = max(float(np.max(hi - lo)) / 2.0, 1e-3)
        centre = (lo + hi) / 2.0
    else:
        half, centre = 1.0, np.zeros(3)
    if len(pts):
        keep_box = np.all(np.abs(pts - centre) <= half, axis=1)
        pts, rgb = pts[keep_box], rgb[keep_box]
    if len(pts) > _MAX_PLOTTED_POINTS:
        keep = np.random.default_rng(0).choice(len(pts), _MAX_PLOTTED_POINTS, replace=False)
        pts, rgb = pts[keep], rgb[keep]
    fig = plt.figure(figsize=(12, 6), dpi=100)
    for k, (elev, azim, title) in enumerate(((25.0, -60.0, "oblique"), (89.0, -90.0, "top"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        if len(pts):
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                pts[:, 2],
                c=rgb,
                s=2.0 if len(pts) < 5000 else 0.8,
                depthshade=False,
                linewidths=0,
            )
        if len(cams):
            ax.scatter(
                cams[:, 0], cams[:, 1], cams[:, 2], c="red", s=14, marker="^", label="cameras"
            )
            ring = np.vstack([cams, cams[:1]])
            ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="red", lw=0.6, alpha=0.6)
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            setter(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        if elev > 80:
            ax.set_zticks([])
            ax.set_zlabel("")
        ax.set_title(f"{title}: {len(points)} points, {len(cams)} cameras")
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)

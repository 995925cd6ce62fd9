"""The undistorted views of a sparse model in the georeferenced world frame: pinhole
intrinsics, poses, the sparse points they see, and their stereo partners along the orbit."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.align import Similarity, align_similarity

__all__ = [
    "Georef",
    "View",
    "georeference",
    "load_views",
    "moved_view",
    "near_views",
    "orbit_order",
    "stereo_partners",
    "undistort_model",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class View:
    """One undistorted image: ``x_cam = rotation @ p_world + translation``; pinhole ``k``
    (3, 3) in pixels of the undistorted image (``width`` x ``height``)."""

    name: str
    path: Path
    k: NDArray[np.float64]
    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    width: int
    height: int
    depth_range_m: tuple[float, float]  # of the sparse points of the object region it sees

    @property
    def centre(self) -> NDArray[np.float64]:
        """Camera centre in the world frame (3,)."""
        return -self.rotation.T @ self.translation

    def project(
        self, p_world: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Pixel coordinates (N, 2) and depths (N,) of world points (N, 3)."""
        x = p_world @ self.rotation.T + self.translation
        z = x[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (x[:, :2] / z[:, None]) * [self.k[0, 0], self.k[1, 1]] + [
                self.k[0, 2],
                self.k[1, 2],
            ]
        return uv, z


@dataclass(frozen=True, kw_only=True, slots=True)
class Georef:
    """The model frame onto the world (local ENU, metres) and what fixed it."""

    sim: Similarity
    source: str  # "gps" (recorded positions), or "none" (model units, arbitrary orientation)
    residual_rmse_m: float  # camera centres against the recorded positions after the fit
    scale_std_frac: float  # 1-sigma relative scale uncertainty of the fit
    cameras: int


def undistort_model(
    sparse_dir: Path, images_dir: Path, dense_dir: Path, max_image_size: int
) -> None:
    """COLMAP undistortion of the model into ``dense_dir`` (``images/``, ``sparse/``)."""
    import pycolmap

    opts = pycolmap.UndistortCameraOptions()
    opts.max_image_size = max_image_size if max_image_size > 0 else -1
    pycolmap.undistort_images(dense_dir, sparse_dir, images_dir, undistort_options=opts)


def georeference(rec: Any, positions: dict[str, NDArray[np.float64]]) -> Georef:
    """Similarity of the model's camera centres onto the recorded positions (poses.csv: the
    drone's GNSS/barometer estimate, up = +z); the identity when there are too few."""
    centres = {
        rec.image(i).name: np.asarray(rec.image(i).projection_center()) for i in rec.reg_image_ids()
    }
    common = [n for n in sorted(centres) if n in positions]
    src = np.array([centres[n] for n in common]).reshape(-1, 3)
    dst = np.array([positions[n] for n in common]).reshape(-1, 3)
    sim = align_similarity(src, dst) if len(common) >= 3 else Similarity(reason="no positions")
    if not sim:
        return Georef(
            sim=Similarity(scale=1.0),
            source="none",
            residual_rmse_m=float("nan"),
            scale_std_frac=float("nan"),
            cameras=0,
        )
    res = sim.apply(src) - dst
    rmse = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
    spread = float(np.sqrt(np.sum((dst - dst.mean(axis=0)) ** 2)))
    return Georef(
        sim=sim,
        source="gps",
        residual_rmse_m=rmse,
        scale_std_frac=rmse / spread if spread > 0 else float("nan"),
        cameras=len(common),
    )


def load_views(
    rec: Any,
    images_dir: Path,
    sim: Similarity,
    roi_lo: NDArray[np.float64],
    roi_hi: NDArray[np.float64],
) -> list[View]:
    """The registered images of the undistorted model ``rec`` as :class:`View` in the world
    frame ``sim`` maps onto, in name order; depth ranges from the sparse points inside the
    box ``roi_lo``..``roi_hi`` (world)."""
    xyz_world = sim.apply(np.array([p.xyz for p in rec.points3D.values()]).reshape(-1, 3))
    inside = np.all((xyz_world >= roi_lo) & (xyz_world <= roi_hi), axis=1)
    obj = xyz_world[inside]
    views = []
    for i in sorted(rec.reg_image_ids(), key=lambda j: rec.image(j).name):
        im = rec.image(i)
        cam = im.camera
        m = np.asarray(im.cam_from_world().matrix())
        r_m, t_m = m[:, :3], m[:, 3]
        # x_cam (scaled by s) = R_m R^T (p_w - T) + s t_m
        rot = r_m @ sim.rotation.T
        trans = sim.scale * t_m - rot @ sim.translation
        k = np.asarray(cam.calibration_matrix(), dtype=float)
        x = obj @ rot.T + trans
        z = x[:, 2]
        uv = x[:, :2] / np.maximum(z[:, None], 1e-9) * [k[0, 0], k[1, 1]] + [k[0, 2], k[1, 2]]
        seen = (
            (z > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < cam.width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < cam.height)
        )
        zr = (
            (float(np.percentile(z[seen], 1)), float(np.percentile(z[seen], 99)))
            if seen.sum() >= 10
            else (math.nan, math.nan)
        )
        views.append(
            View(
                name=im.name,
                path=images_dir / im.name,
                k=k,
                rotation=rot,
                translation=trans,
                width=int(cam.width),
                height=int(cam.height),
                depth_range_m=zr,
            )
        )
    return views


def orbit_order(views: list[View], centre: NDArray[np.float64]) -> list[int]:
    """Indices of ``views`` sorted by bearing around ``centre`` (world, xy): neighbours in
    this order are neighbours on the ring, whatever the capture order was."""
    bearings = [math.atan2(v.centre[1] - centre[1], v.centre[0] - centre[0]) for v in views]
    return sorted(range(len(views)), key=lambda i: bearings[i])


def _bearings(views: list[View], centre: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([math.atan2(v.centre[1] - centre[1], v.centre[0] - centre[0]) for v in views])


def stereo_partners(
    views: list[View], centre: NDArray[np.float64], angles_deg: tuple[float, ...]
) -> list[list[int]]:
    """For each view, its partners: on each side of it on the ring (bearing about ``centre``,
    world x, y), the view whose bearing differs by the nearest to each angle (at most 1.5 x
    the angle, at least a third of it)."""
    b = _bearings(views, centre)
    out: list[list[int]] = []
    for i in range(len(views)):
        diff = np.degrees(np.angle(np.exp(1j * (b - b[i]))))  # signed, (-180, 180]
        chosen: list[int] = []
        for target in angles_deg:
            for side in (1.0, -1.0):
                err = np.abs(diff - side * target)
                err[(side * diff < target / 3) | (side * diff > 1.5 * target)] = np.inf
                j = int(np.argmin(err))
                if np.isfinite(err[j]) and j != i and j not in chosen:
                    chosen.append(j)
        out.append(chosen)
    return out


def near_views(
    views: list[View], centre: NDArray[np.float64], max_angle_deg: float
) -> list[list[int]]:
    """For each view, the other views within ``max_angle_deg`` of bearing about ``centre``."""
    b = _bearings(views, centre)
    out = []
    for i in range(len(views)):
        diff = np.abs(np.degrees(np.angle(np.exp(1j * (b - b[i])))))
        out.append([j for j in np.nonzero(diff <= max_angle_deg)[0].tolist() if j != i])
    return out


def moved_view(view: View, sim: Similarity) -> View:
    """``view`` in the frame that ``sim`` maps its frame onto (cameras rescaled with it)."""
    from dataclasses import replace

    rot = view.rotation @ sim.rotation.T
    trans = sim.scale * view.translation - rot @ sim.translation
    lo, hi = view.depth_range_m
    return replace(
        view, rotation=rot, translation=trans, depth_range_m=(sim.scale * lo, sim.scale * hi)
    )

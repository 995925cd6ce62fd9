"""What a reconstruction reads from a run folder: the stills, their EXIF focal prior, and the
recorded and true camera positions of poses.csv."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.exif import (
    TAG_EXIF_IFD,
    TAG_FOCAL_35MM,
    TAG_FOCAL_LENGTH,
    TAG_FP_UNIT,
    TAG_FP_XRES,
    TAG_FP_YRES,
    TAG_PIXEL_X,
    TAG_PIXEL_Y,
)

__all__ = ["IMAGE_SUFFIXES", "FocalPrior", "find_images", "read_focal_prior", "read_positions"]

IMAGE_SUFFIXES = (".jpg", ".jpeg")


def find_images(run_dir: Path) -> list[Path]:
    """The run's JPEG stills in capture order (sorted names); ValueError when there are none."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"run folder {run_dir} does not exist")
    img_dir = run_dir / "images"
    if not img_dir.is_dir():
        raise ValueError(
            f"{run_dir} has no images/ folder; expected a run written by orbitscan fly"
        )
    paths = sorted(p for p in img_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise ValueError(f"no JPEG images in {img_dir}; nothing to reconstruct")
    return paths


@dataclass(frozen=True, kw_only=True, slots=True)
class FocalPrior:
    """Focal lengths in pixels (x and y: pixels need not be square) and image size, from EXIF."""

    focal_px: float
    width_px: int
    height_px: int
    focal_y_px: float = float("nan")  # NaN: square pixels assumed


def read_focal_prior(path: Path) -> FocalPrior:
    """Focal length in pixels from EXIF FocalLength x FocalPlaneXResolution, else from the 35 mm
    equivalent. Raises ValueError for unreadable JPEGs and missing EXIF."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            width, height = im.size
            exif = im.getexif()
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"{path.name}: not a readable JPEG ({exc})") from exc
    sub = exif.get_ifd(TAG_EXIF_IFD)
    focal_mm = sub.get(TAG_FOCAL_LENGTH)
    fp_xres = sub.get(TAG_FP_XRES)
    fp_yres = sub.get(TAG_FP_YRES)
    fp_unit = sub.get(TAG_FP_UNIT, 2)
    f35 = sub.get(TAG_FOCAL_35MM)
    unit_mm = {2: 25.4, 3: 10.0, 4: 1.0}.get(int(fp_unit), 0.0)
    fy = float("nan")
    if focal_mm and fp_xres and unit_mm:
        exif_w = sub.get(TAG_PIXEL_X, width)
        f = float(focal_mm) * float(fp_xres) / unit_mm * width / float(exif_w)
        if fp_yres:
            exif_h = sub.get(TAG_PIXEL_Y, height)
            fy = float(focal_mm) * float(fp_yres) / unit_mm * height / float(exif_h)
    elif f35:
        # 35 mm equivalent is defined on the diagonal (36 x 24 mm frame).
        f = float(f35) * math.hypot(width, height) / math.hypot(36.0, 24.0)
    else:
        raise ValueError(
            f"{path.name}: no EXIF focal length (FocalLength with FocalPlaneXResolution, or "
            "FocalLengthIn35mmFilm); write the images with orbitscan's dataset writer or add it "
            "with exiftool"
        )
    if not f > 0:
        raise ValueError(f"{path.name}: EXIF focal length is not positive")
    return FocalPrior(focal_px=f, width_px=width, height_px=height, focal_y_px=fy)


def read_positions(run_dir: Path, *, truth: bool) -> dict[str, NDArray[np.float64]]:
    """Camera positions (3,) in the local ENU frame (m) by image name from ``poses.csv``: the
    true ones (``true_*`` columns, written when the simulator knew them) or the vehicle's
    estimate. Rows with a missing coordinate are left out; no poses.csv gives ``{}``."""
    path = run_dir / "poses.csv"
    if not path.is_file():
        return {}
    prefix = "true_" if truth else ""
    out: dict[str, NDArray[np.float64]] = {}
    for row in read_poses_csv(path):
        p = np.array([row.get(f"{prefix}{axis}_m") for axis in ("east", "north", "up")], float)
        if np.all(np.isfinite(p)):
            out[str(row["image"])] = p
    return out

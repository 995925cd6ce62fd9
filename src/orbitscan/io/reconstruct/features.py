"""The first two COLMAP stages: the one camera of a run (from the EXIF focal priors), SIFT
features written to the database, and matching over an explicit pair list."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orbitscan.io.reconstruct.inputs import FocalPrior
from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams

__all__ = ["ColmapCamera", "colmap_camera", "extract_features", "match_pairs"]

_SQUARE_PIXEL_TOL = 1e-3  # |fy/fx - 1| below this: one focal length


@dataclass(frozen=True, kw_only=True, slots=True)
class ColmapCamera:
    """The single camera of a run as COLMAP is told it: model, image size and focal prior (px)."""

    model: str
    width_px: int
    height_px: int
    focal_px: float
    focal_y_px: float

    def params_text(self) -> str:
        """The model's parameters as ``ImageReaderOptions.camera_params``, distortion zero."""
        focal, focal_y = self.focal_px, self.focal_y_px
        cx, cy = self.width_px / 2.0, self.height_px / 2.0  # COLMAP: pixel centres at +0.5
        return {
            "SIMPLE_RADIAL": f"{focal},{cx},{cy},0",
            "RADIAL": f"{focal},{cx},{cy},0,0",
            "PINHOLE": f"{focal},{focal_y},{cx},{cy}",
            "OPENCV": f"{focal},{focal_y},{cx},{cy},0,0,0,0",
        }[self.model]


def colmap_camera(priors: list[FocalPrior], camera_model: str) -> ColmapCamera:
    """One camera for all images: the median focal priors; ``camera_model`` "auto" picks
    SIMPLE_RADIAL for square pixels, else OPENCV. ValueError when the image sizes differ."""
    sizes = {(p.width_px, p.height_px) for p in priors}
    if len(sizes) != 1:
        raise ValueError(
            f"images have different sizes {sorted(sizes)}; one camera per run is supported"
        )
    width, height = next(iter(sizes))
    focal = float(np.median([p.focal_px for p in priors]))
    focal_y = float(np.median([p.focal_y_px for p in priors]))
    if not math.isfinite(focal_y):
        focal_y = focal
    model_name = camera_model
    if model_name == "auto":
        square = abs(focal_y / focal - 1.0) < _SQUARE_PIXEL_TOL
        model_name = "SIMPLE_RADIAL" if square else "OPENCV"
    return ColmapCamera(
        model=model_name, width_px=width, height_px=height, focal_px=focal, focal_y_px=focal_y
    )


def extract_features(
    db_path: Path,
    images_dir: Path,
    names: list[str],
    camera: ColmapCamera,
    params: ReconstructParams,
    prog: ProgressFn,
) -> None:
    """SIFT features of ``names`` into the database at ``db_path``, in chunks so the caller
    sees progress; later chunks reuse camera 1."""
    import pycolmap

    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = params.num_threads
    extraction.sift.max_num_features = params.max_num_features
    seen_px = max(camera.width_px, camera.height_px)
    if params.max_image_size:
        seen_px = min(seen_px, params.max_image_size)
    first_octave = params.sift_first_octave
    if first_octave is None:
        first_octave = 0 if seen_px >= 1000 else -1
    extraction.sift.first_octave = first_octave
    extraction.sift.upright = params.sift_upright
    if params.max_image_size:
        extraction.max_image_size = params.max_image_size
    cam_params = camera.params_text()
    chunk = max(1, min(8, math.ceil(len(names) / 10)))
    prog("features", 0, len(names))
    for start in range(0, len(names), chunk):
        reader = pycolmap.ImageReaderOptions(camera_model=camera.model, camera_params=cam_params)
        if start:
            reader.existing_camera_id = 1
        pycolmap.extract_features(
            db_path,
            images_dir,
            image_names=names[start : start + chunk],
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        prog("features", min(start + chunk, len(names)), len(names))


def match_pairs(
    db_path: Path,
    pair_file: Path,
    pairs: list[tuple[str, str]],
    params: ReconstructParams,
    prog: ProgressFn,
) -> None:
    """Match the image ``pairs`` in the database, a block at a time through ``pair_file`` (for
    progress), which holds the whole list afterwards."""
    import pycolmap

    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = params.num_threads
    pchunk = max(1, math.ceil(len(pairs) / 20))
    prog("matching", 0, len(pairs))
    for start in range(0, len(pairs), pchunk):
        block = pairs[start : start + pchunk]
        pair_file.write_text("".join(f"{a} {b}\n" for a, b in block), encoding="utf-8")
        pycolmap.match_image_pairs(
            db_path,
            matching_options=matching,
            pairing_options=pycolmap.ImportedPairingOptions(match_list_path=str(pair_file)),
            device=pycolmap.Device.cpu,
        )
        prog("matching", min(start + pchunk, len(pairs)), len(pairs))
    pair_file.write_text("".join(f"{a} {b}\n" for a, b in pairs), encoding="utf-8")

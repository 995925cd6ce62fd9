"""The photo writer of a run: io/dataset.py's DatasetWriter, or plain JPEGs when it is missing."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from orbitscan.core.camera import CameraSpec
from orbitscan.core.telemetry import Photo

__all__ = ["PlainWriter", "make_writer"]

log = logging.getLogger(__name__)


class PlainWriter:
    """Fallback when io/dataset.py is missing: plain JPEGs and a minimal poses.csv."""

    def __init__(self, run_dir: Path) -> None:
        self.dir = run_dir / "images"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.poses = run_dir / "poses.csv"
        self.poses.write_text("image,t_s,x,y,z,yaw,gimbal_pitch\n", encoding="utf-8")
        self.count = 0

    def add(self, photo: Photo) -> Path:
        from PIL import Image

        self.count += 1
        path = self.dir / f"IMG_{self.count:04d}.jpg"
        Image.fromarray(photo.image).save(path, quality=92)
        t = photo.telemetry
        p = t.position_in_world
        with self.poses.open("a", encoding="utf-8") as fh:
            fh.write(
                f"{path.name},{photo.t_s:.3f},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{t.yaw:.6f},{t.gimbal_pitch:.6f}\n"
            )
        return path

    def close(self) -> None:
        pass


def make_writer(
    run_dir: Path, camera: CameraSpec, origin: Any, *, t_offset_s: float = 0.0, images: bool = True
) -> Any:
    """The dataset writer of ``run_dir`` (images, poses.csv, geo.txt, COLMAP priors); a later
    sortie's poses.csv times are moved on by ``t_offset_s`` (the flight log's clock);
    ``images`` False writes the side files only (``fly --images none``)."""
    try:
        from orbitscan.core.planning.route import GeodeticOrigin
        from orbitscan.io.dataset import DatasetWriter
    except ImportError:
        log.warning("io.dataset not available: writing plain JPEGs and a minimal poses.csv")
        return PlainWriter(run_dir)
    geo = GeodeticOrigin(lat_deg=origin.lat_deg, lon_deg=origin.lon_deg, alt_m=origin.alt_m)
    return DatasetWriter(run_dir, camera=camera, origin=geo, t_offset_s=t_offset_s, images=images)

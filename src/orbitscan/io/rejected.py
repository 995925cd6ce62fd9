"""Photos the in-flight checks put aside: ``images/rejected/`` beside the dataset, never in it.

A photo that failed its check (and was shot again, or marked) is kept here with a line in
``images/rejected/rejected.csv`` saying when and why, so nothing taken is silently deleted while
``images/`` and ``poses.csv`` hold the good photos only.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from orbitscan.core.telemetry import Photo
from orbitscan.io.atomic import append_durable, write_bytes_atomic

__all__ = ["REJECTED_DIR", "put_aside"]

REJECTED_DIR = Path("images") / "rejected"
_HEADER = "name,t_s,action,reasons\n"


def put_aside(run_dir: Path, photo: Photo, *, index: int, action: str, reasons: str) -> Path:
    """Write ``photo`` as ``images/rejected/REJ_<index>.jpg`` (atomically) and its line in
    ``rejected.csv``; returns the JPEG's path. ``index`` counts the photos put aside (from 1)."""
    folder = Path(run_dir) / REJECTED_DIR
    folder.mkdir(parents=True, exist_ok=True)
    name = f"REJ_{index:04d}.jpg"
    data = photo.jpeg
    if data is None:
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(np.asarray(photo.image), cv2.COLOR_RGB2BGR))
        if not ok:
            raise ValueError("could not encode the rejected photo as JPEG")
        data = buf.tobytes()
    path = folder / name
    write_bytes_atomic(path, data)
    text = reasons.replace('"', "'")
    append_durable(folder / "rejected.csv", f'{name},{photo.t_s:.3f},{action},"{text}"\n',
                   header=_HEADER)  # fmt: skip
    return path

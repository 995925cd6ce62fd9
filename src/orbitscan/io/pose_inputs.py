"""The inputs of ``orbitscan pose``: point and line correspondence CSV files, and photos, read
with every problem reported as one ValueError naming the file, the line and what is accepted."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "LINE_HEADER",
    "POINT_HEADER",
    "read_image_rgb",
    "read_line_correspondences",
    "read_point_correspondences",
]

POINT_HEADER = ("x", "y", "z", "u", "v")
LINE_HEADER = ("x1", "y1", "z1", "x2", "y2", "z2", "u1", "v1", "u2", "v2")
MAX_CSV_BYTES = 64 * 1024 * 1024  # a million correspondences is ~50 MB
MAX_IMAGE_BYTES = 512 * 1024 * 1024


def _read_text(path: Path, what: str) -> str:
    p = Path(path)
    if not p.is_file():
        kind = "is not a file" if p.exists() else "does not exist"
        raise ValueError(f"{what} {p} {kind}")
    try:
        if p.stat().st_size > MAX_CSV_BYTES:
            raise ValueError(f"{what} {p} is larger than {MAX_CSV_BYTES // 2**20} MiB")
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read {what} {p}: {exc.strerror or exc}") from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {p} is not UTF-8 text (byte {exc.start})") from None


def _read_table(
    path: Path, header: tuple[str, ...], what: str, min_rows: int, unit: str
) -> NDArray[np.float64]:
    """The rows of a numeric CSV with exactly ``header`` as its first line, (N, len(header))."""
    text = _read_text(path, what)
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    expected = ",".join(header)
    if not rows:
        raise ValueError(f"{what} {path} is empty; accepted: a CSV file with the header {expected}")
    got = tuple(c.strip().lower() for c in rows[0])
    if got != header:
        raise ValueError(
            f"{what} {path}: header {','.join(c.strip() for c in rows[0])!r} is not {expected!r}"
        )
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise ValueError(
                f"{what} {path} line {line}: {len(row)} fields, {len(header)} expected ({expected})"
            )
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(
                    f"{what} {path} line {line}: {header[j]} {cell.strip()!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise ValueError(
                    f"{what} {path} line {line}: {header[j]} is {cell.strip()}; accepted: a "
                    "finite number"
                )
            values[i, j] = v
    if len(values) < min_rows:
        raise ValueError(f"{what} {path} has {len(values)} {unit}; at least {min_rows} are needed")
    return values


def read_point_correspondences(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World points (N, 3, ENU metres) and their pixels (N, 2) from a CSV with the header
    ``x,y,z,u,v``, one correspondence a row (at least 4)."""
    t = _read_table(Path(path), POINT_HEADER, "points file", 4, "points")
    return t[:, :3].copy(), t[:, 3:].copy()


def read_line_correspondences(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World lines (N, 2, 3: two points each, ENU metres) and two pixels on each image line
    (N, 2, 2) from a CSV with the header ``x1,y1,z1,x2,y2,z2,u1,v1,u2,v2`` (at least 3 rows)."""
    t = _read_table(Path(path), LINE_HEADER, "lines file", 3, "lines")
    return t[:, :6].reshape(-1, 2, 3).copy(), t[:, 6:].reshape(-1, 2, 2).copy()


def read_image_rgb(path: Path) -> NDArray[np.uint8]:
    """A photo as RGB uint8 (H, W, 3) (grey images are expanded, 16-bit ones scaled);
    ValueError when it is missing or cannot be decoded."""
    p = Path(path)
    if not p.is_file():
        kind = "is not a file" if p.exists() else "does not exist"
        raise ValueError(f"image {p} {kind}")
    try:
        if p.stat().st_size > MAX_IMAGE_BYTES:
            raise ValueError(f"image {p} is larger than {MAX_IMAGE_BYTES // 2**20} MiB")
        data = np.frombuffer(p.read_bytes(), dtype=np.uint8)
    except OSError as exc:
        raise ValueError(f"cannot read image {p}: {exc.strerror or exc}") from exc
    decoded = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    img = None if decoded is None else np.asarray(decoded)
    if img is None:
        raise ValueError(f"image {p} cannot be decoded (corrupt, truncated or not an image)")
    if img.dtype == np.uint16:
        img = (img // 257).astype(np.uint8)
    if img.dtype != np.uint8:
        raise ValueError(f"image {p} has {img.dtype} pixels; accepted: 8- or 16-bit images")
    if img.ndim == 2:
        return np.ascontiguousarray(np.repeat(img[..., None], 3, axis=2))
    if img.shape[2] == 4:
        img = img[..., :3]
    return np.ascontiguousarray(img[..., ::-1])

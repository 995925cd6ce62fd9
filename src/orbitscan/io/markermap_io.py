"""The marker map in a run folder: ``markers.csv``, one mapped ball per row.

Columns ``x_m, y_m, sigma_m, sightings``: the ball's position in the map frame (east, north
metres of the drone's own position estimate at the start of the flight), the one-sigma radius of
its uncertainty (m) and how many frames saw it. Only confirmed balls are written. A flight
resumed in the same run folder loads it (:func:`load_marker_map`) and goes on mapping on it.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markermap.model import Ball, MarkerMap, map_from_balls
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.io.atomic import open_atomic

__all__ = [
    "MARKERS_CSV",
    "load_marker_map",
    "marker_positions",
    "read_marker_balls",
    "save_marker_map",
    "save_mission_map",
]

MARKERS_CSV = "markers.csv"
_COLUMNS = ("x_m", "y_m", "sigma_m", "sightings")


def save_marker_map(m: MarkerMap, run_dir: Path, *, params: MarkerMapParams | None = None) -> Path:
    """Write the map's confirmed balls to ``run_dir/markers.csv`` (atomically); the path."""
    params = params or MarkerMapParams()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_COLUMNS)
    for b in m.balls(params.confirm_sightings):
        w.writerow([f"{b.x_m:.4f}", f"{b.y_m:.4f}", f"{b.sigma_m:.4f}", b.sightings])
    path = Path(run_dir) / MARKERS_CSV
    with open_atomic(path) as f:
        f.write(buf.getvalue().encode("utf-8"))
    return path


def save_mission_map(marker_map: object, run_dir: Path) -> Path | None:
    """:func:`save_marker_map` of a mission state's ``marker_map`` when it holds one (None:
    the flight made no map, e.g. the paper loop), for the end of a flight."""
    if not isinstance(marker_map, MarkerMap):
        return None
    return save_marker_map(marker_map, run_dir)


def read_marker_balls(path: Path) -> list[Ball]:
    """The balls of a ``markers.csv``; ValueError naming the row when one is malformed."""
    path = Path(path)
    with path.open(encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in _COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing column(s) {missing}; expected {list(_COLUMNS)}")
        out = []
        for k, row in enumerate(reader, start=2):
            try:
                b = Ball(
                    x_m=float(row["x_m"]),
                    y_m=float(row["y_m"]),
                    sigma_m=float(row["sigma_m"]),
                    sightings=int(row["sightings"]),
                )
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path}:{k}: not a ball row ({exc})") from None
            if not (math.isfinite(b.x_m) and math.isfinite(b.y_m) and b.sigma_m > 0):
                raise ValueError(f"{path}:{k}: x_m, y_m must be finite and sigma_m > 0, got {row}")
            out.append(b)
    return out


def load_marker_map(path: Path) -> MarkerMap:
    """A map with the balls of a ``markers.csv`` (or of ``path/markers.csv`` for a run folder),
    confirmed, for a resumed flight to go on mapping and steering on."""
    p = Path(path)
    if p.is_dir():
        p = p / MARKERS_CSV
    return map_from_balls(read_marker_balls(p))


def marker_positions(path: Path) -> NDArray[np.float64]:
    """(J, 2) positions of a ``markers.csv``; (0, 2) when there is none (for the plots)."""
    p = Path(path)
    if not p.is_file():
        return np.empty((0, 2))
    balls = read_marker_balls(p)
    return np.array([[b.x_m, b.y_m] for b in balls], float).reshape(-1, 2)

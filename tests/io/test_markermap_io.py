"""markers.csv: the marker map saved in the run folder and loaded back (resume)."""

from __future__ import annotations

import numpy as np
import pytest

from orbitscan.core.markermap import Ball, map_from_balls
from orbitscan.io.markermap_io import (
    MARKERS_CSV,
    load_marker_map,
    marker_positions,
    read_marker_balls,
    save_marker_map,
)


def test_markers_csv_round_trip(tmp_path):
    balls = [
        Ball(x_m=1.5, y_m=-2.25, sigma_m=0.012, sightings=40),
        Ball(x_m=-0.5, y_m=3.0, sigma_m=0.03, sightings=9),
    ]
    path = save_marker_map(map_from_balls(balls, sightings=5), tmp_path)
    assert path == tmp_path / MARKERS_CSV
    assert path.read_text().splitlines()[0] == "x_m,y_m,sigma_m,sightings"
    back = load_marker_map(tmp_path)
    got = back.balls()
    assert [(b.x_m, b.y_m) for b in got] == [(1.5, -2.25), (-0.5, 3.0)]
    assert [b.sigma_m for b in got] == pytest.approx([0.012, 0.03], abs=1e-4)
    assert np.allclose(marker_positions(path), [[1.5, -2.25], [-0.5, 3.0]])
    assert marker_positions(tmp_path / "none.csv").shape == (0, 2)


def test_markers_csv_refuses_bad_rows(tmp_path):
    p = tmp_path / MARKERS_CSV
    p.write_text("x_m,y_m,sigma_m,sightings\n1,2,0,3\n")
    with pytest.raises(ValueError, match=r"markers.csv:2: .*sigma_m > 0"):
        read_marker_balls(p)
    p.write_text("x_m,y_m,sigma_m,sightings\n1,two,0.1,3\n")
    with pytest.raises(ValueError, match=r"markers.csv:2: not a ball row"):
        read_marker_balls(p)
    p.write_text("x,y\n1,2\n")
    with pytest.raises(ValueError, match="missing column"):
        read_marker_balls(p)

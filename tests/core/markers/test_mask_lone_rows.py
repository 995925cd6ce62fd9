"""The coarse mask's lone-run skip (``view_mask(..., skip_lone=True)``): the mask read whole but
for the runs of odd rows that touch no set pixel above or below, and the detector takes it only
where a region one sample thick can give no candidate, so its markers are those of the full
mask."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import orbitscan.core.markers.default as default
from orbitscan.core.markers import DetectionParams, DetectorTuning, detect_markers
from orbitscan.core.markers.colour import MarkerCalibration, view_mask
from orbitscan.core.markers.view import as_view

CAL = MarkerCalibration(mean_rgb=(220.0, 40.0, 40.0), std_rgb=(4.0, 4.0, 4.0), hue_full=0.0)
RED, GREY = (220, 40, 40), (120, 120, 120)


def _lone_runs_removed(full: np.ndarray) -> np.ndarray:
    """The full mask without the 1-row regions of its odd rows whose rows above and below are
    set nowhere next to them (the reference of the skip)."""
    out = full.copy()
    n, lab, stats, _ = cv2.connectedComponentsWithStats(full, connectivity=8)
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_HEIGHT] == 1 and stats[k, cv2.CC_STAT_TOP] % 2 == 1:
            out[lab == k] = 0
    return out


@settings(max_examples=120, deadline=None)
@given(
    st.integers(min_value=3, max_value=40),  # (a view is at least 3 x 3 pixels)
    st.integers(min_value=3, max_value=40),
    st.floats(min_value=0.0, max_value=0.7),
    st.integers(min_value=1, max_value=3),
    st.integers(min_value=0, max_value=2**31 - 1),
)
def test_skip_lone_leaves_out_only_lone_odd_runs(
    h: int, w: int, density: float, step: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    img = np.empty((h * step, w * step, 3), np.uint8)
    img[:] = GREY
    img[rng.random((h * step, w * step)) < density] = RED
    view = as_view(img, "rgb")
    full = view_mask(view, CAL, step=step)
    lone = view_mask(view, CAL, step=step, skip_lone=True)
    assert np.array_equal(lone, _lone_runs_removed(full))


def test_skip_lone_keeps_runs_that_touch_a_row_diagonally() -> None:
    img = np.empty((5, 12, 3), np.uint8)
    img[:] = GREY
    img[0, 0] = RED  # even row 0, column 0
    img[1, 1:10] = RED  # odd row 1: a run touching it only at its corner, going on far
    img[3, 4:7] = RED  # odd row 3: a lone run (rows 2 and 4 empty)
    lone = view_mask(as_view(img, "rgb"), CAL, skip_lone=True)
    assert lone[1, 1:10].all() and not lone[1, 10:].any()
    assert not lone[3].any()
    assert lone[0, 0] == 255


def test_guard_holds_for_default_tuning_but_a_few_strides() -> None:
    t = DetectorTuning()
    # 4000x3000 benchmark limits (r_lo 9.3 px, stride 5) and 1920x1080 (4.5 px, stride 2)
    assert default._one_row_idle(t, 5, max(1.0, 0.25 * np.pi * (9.3 / 5) ** 2 - 1.0), 0.6 * 9.3)
    assert default._one_row_idle(t, 2, max(1.0, 0.25 * np.pi * (4.5 / 2) ** 2 - 1.0), 0.6 * 4.5)
    # r_lo 8.0 px: stride 5 is wider than the least peak distance (4.8 px): full mask
    assert not default._one_row_idle(t, 5, max(1.0, 0.25 * np.pi * (8.0 / 5) ** 2 - 1.0), 0.6 * 8.0)
    # an area gate of one sample lets a single sample be a disc-like region: full mask
    assert not default._one_row_idle(t, 2, 1.0, 3.0)


@pytest.mark.parametrize("min_r", [4.5, 8.0, 9.3, 12.0])
def test_markers_equal_with_and_without_skip(min_r: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """Balls, thin bands and single-row streaks of the marker colour: the same markers with the
    skip as with the full mask (forced off), whichever way the guard decides."""
    rng = np.random.default_rng(int(min_r * 10))
    img = np.empty((600, 800, 3), np.uint8)
    img[:] = rng.normal(120, 12, (600, 800, 3)).clip(0, 255).astype(np.uint8)
    yy, xx = np.mgrid[0:600, 0:800]
    for cx, cy, r in ((120, 100, 14), (400, 300, 20), (650, 450, 11), (300, 520, 9)):
        img[(xx - cx) ** 2 + (yy - cy) ** 2 <= r * r] = RED
    for y in range(30, 580, 37):  # streaks one to three pixels tall, some near balls
        x0 = int(rng.integers(0, 700))
        img[y : y + int(rng.integers(1, 4)), x0 : x0 + int(rng.integers(5, 90))] = RED
    params = DetectionParams(min_radius_px=min_r, max_radius_px=40.0)
    got = detect_markers(img, CAL, params=params)
    monkeypatch.setattr(default, "_one_row_idle", lambda *a: False)
    want = detect_markers(img, CAL, params=params)
    assert [(m.u, m.v, m.radius_px, m.score) for m in got] == [
        (m.u, m.v, m.radius_px, m.score) for m in want
    ]
    assert len(want) >= 2  # (the r = 9 px ball is under some least radii)

"""The compiled window split (kernels/split.py) against the OpenCV/numpy code it replaced: the
same closed and filled masks, the same distance-transform peaks in the same order, the same
pieces, bit for bit, on random and drawn masks (all set, all clear, thin lines, 1 x N, N x 1)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
import pytest

from orbitscan.core.markers import default
from orbitscan.core.markers.kernels.split import close_fill, dt_peaks, peak_mask
from orbitscan.core.markers.params import DetectionParams, DetectorTuning


def _ref_close_fill(m: np.ndarray, k: int) -> np.ndarray:
    """The detector's former closing and hole filling (cv2.morphologyEx, cv2.floodFill)."""
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    h, w = m.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    flood[1:-1, 1:-1] = m
    cv2.floodFill(flood, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 255)
    out = m.copy()
    out[flood[1:-1, 1:-1] == 0] = 255
    return out


def _ref_peaks(dt: np.ndarray, floor: Any, k: int) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """The detector's former peak components: centroids and dt at them, in OpenCV's order."""
    if float(dt.max(initial=0.0)) < floor:
        return np.empty((0, 2)), np.empty(0), []
    peaks = (dt >= floor) & (dt >= cv2.dilate(dt, np.ones((k, k), np.uint8)) - 1e-3)
    _n, _lab, _st, pc = cv2.connectedComponentsWithStats(peaks.astype(np.uint8), connectivity=8)
    at = [dt[round(c[1]), round(c[0])] for c in pc[1:]]
    return pc[1:], np.asarray(at, np.float32), [-v for v in at]


def _ref_window_pieces(m: np.ndarray, p: DetectionParams, r_lo: float) -> list[Any]:
    """The detector's former ``_window_pieces`` (OpenCV calls per window)."""
    t = p.tuning
    dt = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    floor = max(t.split_peak_min_px, t.split_peak_r * r_lo)
    if float(dt.max(initial=0.0)) < floor:
        return []
    k = max(3, round(t.split_window_r * r_lo) * 2 + 1)
    peaks = (dt >= floor) & (dt >= cv2.dilate(dt, np.ones((k, k), np.uint8)) - 1e-3)
    _n, _lab, _st, pc = cv2.connectedComponentsWithStats(peaks.astype(np.uint8), connectivity=8)
    found: list[tuple[float, float, float]] = []
    for j in np.argsort([-dt[round(c[1]), round(c[0])] for c in pc[1:]]):
        cx, cy = pc[1 + j]
        rr = min(float(dt[round(cy), round(cx)]), p.max_radius_px)
        if all(
            math.hypot(cx - fx, cy - fy) > t.split_separation * max(rr, fr) for fx, fy, fr in found
        ):
            found.append((float(cx), float(cy), rr))
    return default._separate_pieces(found, t.split_overlap, t.split_dominant)


def _masks(seed: int, n: int) -> Iterator[np.ndarray]:
    """0/255 masks of many kinds and sizes (1 x N and N x 1 among them)."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        h, w = (int(v) for v in rng.integers(1, 90, 2))
        if i % 11 == 0:
            h = 1
        elif i % 11 == 1:
            w = 1
        kind = i % 7
        m = np.zeros((h, w), np.uint8)
        if kind == 0:
            m[rng.random((h, w)) < rng.uniform(0.3, 0.99)] = 255
        elif kind == 1:
            m[:] = 255
        elif kind == 2:
            pass
        elif kind == 3:  # blobs, some touching, some cut by the border
            for _ in range(int(rng.integers(1, 6))):
                centre = (int(rng.integers(-5, w + 5)), int(rng.integers(-5, h + 5)))
                cv2.circle(m, centre, int(rng.integers(1, 40)), 255, -1)
        elif kind == 4:  # a full field crossed by thin lines of background
            m[:] = 255
            for _ in range(int(rng.integers(1, 4))):
                p0 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
                p1 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
                cv2.line(m, p0, p1, 0, 1)
        elif kind == 5:  # thin lines and rings of foreground
            for _ in range(int(rng.integers(1, 5))):
                p0 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
                p1 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
                cv2.line(m, p0, p1, 255, int(rng.integers(1, 4)))
            cv2.circle(m, (w // 2, h // 2), max(1, min(h, w) // 3), 255, 1)
        else:  # speckle grown into lumps with holes
            seed_px = (rng.random((h, w)) < 0.05).astype(np.uint8)
            size = int(rng.integers(1, 9))
            m = cv2.dilate(seed_px, np.ones((size, size), np.uint8)) * 255
            m[rng.random((h, w)) < 0.03] = 0
        yield m


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_close_fill_equals_opencv_closing_and_flood_fill(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for m in _masks(seed, 700):
        k = int(rng.integers(1, 32))  # the tuning's range, odd and even
        np.testing.assert_array_equal(close_fill(m, k), _ref_close_fill(m, k), err_msg=f"k={k}")


@pytest.mark.parametrize("w", [1, 2, 31, 63, 64, 65, 127, 128, 129, 200])
def test_close_fill_across_64_bit_words(w: int) -> None:
    # the kernel packs rows into 64-bit words: masks as wide as a word, or a pixel more or less
    rng = np.random.default_rng(w)
    for i in range(40):
        h = int(rng.integers(1, 40))
        m = np.where(rng.random((h, w)) < rng.uniform(0.2, 0.95), 255, 0).astype(np.uint8)
        if i % 4 == 0:  # outlines: holes that reach across words
            m[:] = 0
            cv2.rectangle(m, (1, 1), (w - 2, h - 2), 255, int(rng.integers(1, 3)))
            cv2.circle(m, (w // 2, h // 2), max(1, min(w, h) // 3), 255, 1)
        k = int(rng.integers(1, 32))
        np.testing.assert_array_equal(close_fill(m, k), _ref_close_fill(m, k), err_msg=f"k={k}")


def test_close_fill_sets_enclosed_holes_only() -> None:
    m = np.full((9, 12), 255, np.uint8)
    m[3:6, 3:6] = 0  # enclosed
    m[4, 9:] = 0  # open to the border
    out = close_fill(m, 1)
    assert (out[3:6, 3:6] == 255).all()
    assert (out[4, 9:] == 0).all()


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_dt_peaks_equal_opencv_peaks_in_opencv_order(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    n_peaks = 0
    for m in _masks(seed, 700):
        m = _ref_close_fill(m, int(rng.integers(1, 8)))
        dt = cv2.distanceTransform(m, cv2.DIST_L2, 5)
        floor = float(rng.choice([0.0, 1.0, 1.4, 1.5, 2.2, rng.uniform(0, 12)]))
        k = int(rng.integers(1, 12)) * 2 + 1
        for fl in (floor, np.float64(floor)):  # compared in float32 / in float64 by numpy
            thr = float(np.asarray(fl, np.result_type(np.float32, fl)))
            centre, at = dt_peaks(dt, fl, thr, np.float32(1e-3), k)
            pc, ref_at, ref_key = _ref_peaks(dt, fl, k)
            np.testing.assert_array_equal(centre, pc)
            assert at.dtype == np.float32
            np.testing.assert_array_equal(at, ref_at)
            np.testing.assert_array_equal(np.argsort(-at), np.argsort(ref_key))
            n_peaks += len(at)
    assert n_peaks > 1000  # the masks do have peaks


@pytest.mark.parametrize("seed", [7, 8])
def test_both_peak_tests_equal_the_dilation(seed: int) -> None:
    # each candidate's own square, or the dilation of the whole window (for plateaus)
    rng = np.random.default_rng(300 + seed)
    for m in _masks(seed, 300):
        dt = cv2.distanceTransform(_ref_close_fill(m, 3), cv2.DIST_L2, 5)
        k = int(rng.integers(1, 12)) * 2 + 1
        thr = float(np.float32(rng.uniform(0, 6)))
        ref = (dt >= thr) & (dt >= cv2.dilate(dt, np.ones((k, k), np.uint8)) - 1e-3)
        if float(dt.max(initial=0.0)) < thr:
            ref[:] = False
        for how in (0, 1, 2):
            peak, idx = peak_mask(dt, thr, thr, np.float32(1e-3), k, how)
            np.testing.assert_array_equal(peak, ref)
            np.testing.assert_array_equal(idx, np.flatnonzero(ref))


def test_peak_order_is_opencv_block_order_not_raster_order() -> None:
    # OpenCV labels by 2 x 2 blocks: a component starting at (x 0, y 1) comes before one at
    # (x 5, y 0); the order decides which of two equal pieces is kept
    dt = np.zeros((4, 8), np.float32)
    dt[0, 5] = dt[1, 0] = 3.0
    centre, _at = dt_peaks(dt, 1.0, 1.0, np.float32(1e-3), 3)
    np.testing.assert_array_equal(centre, [[0.0, 1.0], [5.0, 0.0]])
    pc, _at, _key = _ref_peaks(dt, 1.0, 3)
    np.testing.assert_array_equal(pc, [[0.0, 1.0], [5.0, 0.0]])


def test_a_window_without_background_gives_one_peak_of_flt_max() -> None:
    m = np.full((7, 40), 255, np.uint8)
    dt = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    centre, at = dt_peaks(dt, 1.5, 1.5, np.float32(1e-3), 5)
    assert len(at) == 1 and at[0] == np.finfo(np.float32).max
    assert tuple(centre[0]) == (19.5, 3.0)


@pytest.mark.parametrize("r_lo", [4.0, 7.0, 12.0, np.float64(9.3)])
def test_window_pieces_equal_the_opencv_path(r_lo: float) -> None:
    p = DetectionParams(min_radius_px=float(r_lo), max_radius_px=40.0)
    rng = np.random.default_rng(int(r_lo * 10))
    n = 0
    for m in _masks(int(r_lo * 7), 400):
        m = _ref_close_fill(m, DetectorTuning().split_close_px)
        if rng.random() < 0.5:  # also a coarser local-maximum window
            p = DetectionParams(
                min_radius_px=float(r_lo),
                max_radius_px=40.0,
                tuning=DetectorTuning(split_window_r=float(rng.uniform(0.2, 2.0))),
            )
        got = default._window_pieces(m, p, default._peak_settings(p, r_lo))
        ref = _ref_window_pieces(m, p, r_lo)
        assert got == ref
        n += len(got)
    assert n > 100

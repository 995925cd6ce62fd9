"""The compiled coverage (kernels/cover.py) against its numpy formulation: the same coverage,
noise, shape figures and harmonics (to rounding) on drawn shapes, inside the frame and cut by
its border, in RGB, BGR and 16-bit frames."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.coverage import (
    coverage,
    coverage_harmonics,
    coverage_shape,
    relative_chroma,
    sector_floor,
)
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.view import as_view

CAL = MarkerCalibration(mean_rgb=(205.0, 32.0, 28.0), std_rgb=(4.0, 4.0, 4.0), hue_full=1.0)
# the last two read every 2nd pixel (r >= 2 coverage_grid_px): a disc and a square
U = np.array([320.0, 180.4, 70.2, 150.0, 13.5, 460.3, 560.2, 560.0])
V = np.array([240.0, 240.7, 60.0, 60.1, 240.0, 300.2, 110.6, 380.0])
R = np.array([10.0, 11.0, 11.3, 11.0, 10.0, 14.2, 25.0, 26.0])


def _scene() -> np.ndarray:
    rng = np.random.default_rng(5)
    img = rng.integers(60, 140, (480, 640, 3), dtype=np.uint8)
    red = (205, 32, 28)
    cv2.circle(img, (320, 240), 10, red, -1, cv2.LINE_AA)
    cv2.rectangle(img, (170, 230), (190, 250), red, -1, cv2.LINE_AA)
    cv2.ellipse(img, (70, 60), (11, 10), 30, 0, 360, red, -1, cv2.LINE_AA)
    cv2.ellipse(img, (150, 60), (11, 7), 120, 0, 360, red, -1, cv2.LINE_AA)
    cv2.circle(img, (13, 240), 10, red, -1, cv2.LINE_AA)  # its window cut by the border
    cv2.circle(img, (460, 300), 14, red, -1, cv2.LINE_AA)
    cv2.circle(img, (466, 300), 6, (90, 110, 70), -1, cv2.LINE_AA)  # a notch
    cv2.circle(img, (560, 111), 25, red, -1, cv2.LINE_AA)
    cv2.rectangle(img, (538, 358), (582, 402), red, -1, cv2.LINE_AA)
    return cv2.GaussianBlur(img, (0, 0), 0.8)


def _reference(rgb: np.ndarray, t: DetectorTuning, u: float, v: float, r: float):  # type: ignore[no-untyped-def]
    """The coverage, offsets and noise in numpy, the window as coverage() cuts it."""
    got = coverage(as_view(rgb, "rgb"), CAL, t, u, v, r)
    assert got is not None
    _, xx, yy = got
    x0, y0 = round(u + xx[0, 0]), round(v + yy[0, 0])
    step = max(1, int(r // t.coverage_grid_px))
    assert xx.shape[1] == 1 or xx[0, 1] - xx[0, 0] == step
    h, w = xx.shape
    window = rgb[y0 : y0 + h * step : step, x0 : x0 + w * step : step]
    chroma = relative_chroma(window, CAL, t.corner_dark)
    rho = np.hypot(xx, yy)
    outer = t.corner_reach * (1.0 + t.corner_ground_rel)
    own = float(np.median(chroma[rho <= 0.6 * r]))
    beyond = rho >= t.corner_reach * r
    ground = float(np.median(chroma[beyond & (rho <= outer * r)]))
    cover = np.clip((chroma - ground) / max(own - ground, 1e-3), 0.0, 1.0)
    cover[rho > t.corner_reach * r] = 0.0
    far = chroma[beyond]
    mad = float(np.median(np.abs(far - np.median(far))))
    noise = 1.4826 * mad / max(own - float(np.median(far)), 1e-3)
    return cover, xx, yy, noise


@pytest.mark.parametrize("layout", ["rgb", "bgr", "rgb16"])
def test_compiled_coverage_is_the_numpy_one(layout: str) -> None:
    t = DetectorTuning()
    rgb = _scene()
    if layout == "rgb":
        view = as_view(rgb, "rgb")
    elif layout == "bgr":
        view = as_view(np.ascontiguousarray(rgb[..., ::-1]), "bgr")
    else:
        view = as_view(rgb.astype(np.uint16) * 257, "rgb")
    shape = coverage_shape(view, CAL, t, U, V, R)
    harm = coverage_harmonics(view, CAL, t, U, V, R, (2, 3, 4))
    assert shape.notch[5] < t.min_notch < shape.notch[0]  # the notched disc and the disc
    for i in range(U.size):
        cover, xx, yy, noise = _reference(rgb, t, U[i], V[i], R[i])
        got = coverage(view, CAL, t, U[i], V[i], R[i])
        assert got is not None
        np.testing.assert_allclose(got[0], cover, rtol=0, atol=1e-12)
        assert shape.noise[i] == pytest.approx(noise, rel=1e-10, abs=1e-12)
        step = xx[0, 1] - xx[0, 0]
        mass = cover.sum() * step**2
        assert shape.fill[i] == pytest.approx(mass / (math.pi * R[i] ** 2), rel=1e-12)
        ring = (t.notch_inner * R[i], t.notch_outer * R[i], t.notch_sectors)
        assert shape.notch[i] == pytest.approx(sector_floor(cover, xx, yy, *ring), rel=1e-12)
        z = (xx - (cover * xx).sum() / cover.sum()) + 1j * (yy - (cover * yy).sum() / cover.sum())
        az2 = np.abs(z * z)
        a4 = abs((cover * z**4).sum()) / (cover * az2 * az2).sum()
        a4_near = abs((cover * z**4 / np.maximum(az2, 1e-12)).sum()) / (cover * az2).sum()
        assert shape.a4[i] == pytest.approx(a4, rel=1e-10, abs=1e-13)
        assert shape.a4_near[i] == pytest.approx(a4_near, rel=1e-10, abs=1e-13)
        for j, m in enumerate((2, 3, 4)):
            zm = z**m
            want = abs((cover * zm).sum()) / (cover * np.abs(zm)).sum()
            assert harm[i, j] == pytest.approx(want, rel=1e-10, abs=1e-13)


def test_a_large_candidate_reads_the_same_shape_on_every_second_pixel() -> None:
    t = DetectorTuning()
    full = dataclasses.replace(t, coverage_grid_px=1000.0)  # every pixel
    view = as_view(_scene(), "rgb")
    big = slice(6, 8)  # the r 25 disc and the 44 px square
    a = coverage_shape(view, CAL, t, U[big], V[big], R[big])
    b = coverage_shape(view, CAL, full, U[big], V[big], R[big])
    assert a.a4[1] > t.max_corner_a4 > a.a4[0]  # the square still reads as one
    for name in ("a4", "a4_near", "a2_extra", "fill", "notch"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=0.03, err_msg=name)
    np.testing.assert_allclose(a.noise, b.noise, rtol=0.25, atol=0.01)

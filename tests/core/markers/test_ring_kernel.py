"""The compiled ring samples give what the numpy and OpenCV path gave: the nearest pixels'
in-image flags, OpenCV's HSV_FULL + inRange marker test, and their chroma."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.markers.colour import (
    MarkerCalibration,
    hsv_of_rgb,
    hsv_test_tables,
    marker_mask,
)
from orbitscan.core.markers.coverage import relative_chroma
from orbitscan.core.markers.kernels.cover import darker_than_ground
from orbitscan.core.markers.kernels.rings import ring_samples
from orbitscan.core.markers.view import as_view

_COLOURS = {"red": (200, 30, 30), "yellow": (220, 200, 40), "blue": (40, 70, 210)}


def _calibration(rgb: tuple[int, int, int]) -> MarkerCalibration:
    h, _, _ = hsv_of_rgb(rgb)
    return MarkerCalibration(
        hue_full=h,
        hue_tol=14.0,
        saturation_min=70.0,
        value_min=40.0,
        mean_rgb=tuple(float(c) for c in rgb),
        std_rgb=(10.0, 10.0, 10.0),
    )


def _numpy_samples(view, cal, fu, fv, rho, cos_t, sin_t, dark):  # type: ignore[no-untyped-def]
    """The reference: the gather and tests as shape_tests did them in numpy and OpenCV."""
    n = fu.size
    x = np.rint(fu[:, None, None] + rho[:, :, None] * cos_t[None]).astype(np.intp)
    y = np.rint(fv[:, None, None] + rho[:, :, None] * sin_t[None]).astype(np.intp)
    inside = (x >= 0) & (y >= 0) & (x < view.width) & (y < view.height)
    px = view.rgb8(view.array[np.clip(y, 0, view.height - 1), np.clip(x, 0, view.width - 1)])
    chroma = px.astype(np.float64) @ cal.chroma_direction
    rel = relative_chroma(px, cal, dark)
    marker = inside & (marker_mask(px.reshape(n, -1, 3), cal).reshape(inside.shape) > 0)
    return inside, marker, chroma, rel


@pytest.mark.parametrize("colour", sorted(_COLOURS))
@pytest.mark.parametrize("layout", ["rgb8", "bgr8", "rgb16"])
def test_ring_samples_match_the_numpy_path(colour: str, layout: str) -> None:
    rng = np.random.default_rng([sorted(_COLOURS).index(colour), len(layout), ord(layout[0])])
    base = np.array(_COLOURS[colour], float)
    img = np.clip(base + rng.normal(0, 60, (90, 120, 3)), 0, 255)
    img[rng.random((90, 120)) < 0.3] = rng.integers(0, 256, 3)  # other colours too
    img8 = img.astype(np.uint8)
    if layout == "rgb16":
        noise = rng.integers(0, 200, img8.shape)
        view = as_view((img8.astype(np.uint16) * 257 + noise).astype(np.uint16), "rgb")
    elif layout == "bgr8":
        view = as_view(np.ascontiguousarray(img8[..., ::-1]), "bgr")
    else:
        view = as_view(img8, "rgb")
    cal = _calibration(_COLOURS[colour])
    n = 12
    fu = rng.uniform(-10, 130, n)  # some centres and rings leave the frame
    fv = rng.uniform(-10, 100, n)
    rho = rng.uniform(0, 40, (n, 3))
    theta = rng.uniform(0, 2 * math.pi, (3, 20))
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    want = _numpy_samples(view, cal, fu, fv, rho, cos_t, sin_t, 30.0)
    swap, min_diff, hdiv, hue_ok = hsv_test_tables(cal)
    got = ring_samples(
        view.array, np.asarray(view.rgb_index, np.intp), float(view.scale), fu, fv, rho,
        cos_t, sin_t, cal.chroma_direction, 30.0, swap, min_diff, hdiv, hue_ok,
    )  # fmt: skip
    assert not want[0].all() and want[1].any()  # the case holds what it tests
    for w, g in zip(want[:2], got[:2], strict=True):
        np.testing.assert_array_equal(g, w)
    for w, g in zip(want[2:], got[2:], strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)


def test_ring_samples_of_a_non_finite_centre_are_outside() -> None:
    view = as_view(np.full((20, 20, 3), 128, np.uint8), "rgb")
    cal = _calibration((200, 30, 30))
    swap, min_diff, hdiv, hue_ok = hsv_test_tables(cal)
    one = np.ones((1, 4))
    inside, marker, _, _ = ring_samples(
        view.array, np.arange(3), 1.0, np.array([np.nan]), np.array([5.0]), np.ones((1, 1)),
        one, one, cal.chroma_direction, 30.0, swap, min_diff, hdiv, hue_ok,
    )  # fmt: skip
    assert not inside.any() and not marker.any()


@pytest.mark.parametrize("layout", ["rgb8", "bgr8", "rgb16"])
def test_darker_than_ground_is_its_numpy_formulation(layout: str) -> None:
    rng = np.random.default_rng(["rgb8", "bgr8", "rgb16"].index(layout))
    img8 = rng.integers(0, 256, (60, 80, 3)).astype(np.uint8)
    img8[20:40, 30:50] //= 3  # a dark patch: some candidates are darker than their ground
    if layout == "rgb16":
        view = as_view(
            (img8.astype(np.uint16) * 257 + rng.integers(0, 250, img8.shape)).astype(np.uint16),
            "rgb",
        )
    elif layout == "bgr8":
        view = as_view(np.ascontiguousarray(img8[..., ::-1]), "bgr")
    else:
        view = as_view(img8, "rgb")
    u, v, r = rng.uniform(-5, 85, 40), rng.uniform(-5, 65, 40), rng.uniform(2, 12, 40)
    t = np.arange(16) * (2 * math.pi / 16)
    rho = np.repeat([0.3, 0.6, 1.5, 2.0], 16)
    ring_x, ring_y = rho * np.tile(np.cos(t), 4), rho * np.tile(np.sin(t), 4)
    got = darker_than_ground(
        view.array, np.asarray(view.rgb_index, np.intp), float(view.scale), u, v, r,
        ring_x, ring_y, 0.7,
    )  # fmt: skip
    x = np.clip(np.rint(u[:, None] + r[:, None] * ring_x).astype(int), 0, view.width - 1)
    y = np.clip(np.rint(v[:, None] + r[:, None] * ring_y).astype(int), 0, view.height - 1)
    bright = view.rgb8(view.array[y, x]).astype(np.int64).sum(axis=-1)
    inner, outer = np.sort(bright[:, :32], axis=1), np.sort(bright[:, 32:], axis=1)
    want = inner[:, 16] <= 0.7 * outer[:, 16]
    assert want.any() and not want.all()  # the case holds both answers
    np.testing.assert_array_equal(got, want)

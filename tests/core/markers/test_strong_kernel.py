"""The compiled strong-chroma part of a split window gives what the numpy path gave: the masked
pixels near the 99th percentile of their chroma per unit brightness, or nothing when they are
most of the window."""

from __future__ import annotations

import numpy as np
import pytest

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.coverage import relative_chroma
from orbitscan.core.markers.kernels.strong import strong_part
from orbitscan.core.markers.view import ImageView, as_view

CAL = MarkerCalibration(mean_rgb=(220.0, 200.0, 40.0), std_rgb=(4.0, 4.0, 4.0), hue_full=38.0)
DARK, REL, SHARE = 30.0, 0.5, 0.8


def _numpy_part(view: ImageView, m: np.ndarray, x0: int, y0: int) -> np.ndarray | None:
    """The reference: the strong part as default.py computed it in numpy."""
    inside = m > 0
    n_in = int(np.count_nonzero(inside))
    if n_in == 0:
        return None
    h, w = m.shape
    rgb = view.rgb8(view.array[y0 : y0 + h, x0 : x0 + w][inside][None]).reshape(-1, 3)
    chroma = relative_chroma(rgb, CAL, DARK)
    k = min(n_in - 1, int(0.99 * n_in))
    high = float(np.partition(chroma, k)[k])
    strong_in = chroma >= REL * high
    if np.count_nonzero(strong_in) > SHARE * n_in:
        return None
    out = np.zeros(m.shape, np.uint8)
    out[inside] = np.where(strong_in, 255, 0)
    return out


def _frame(rng: np.random.Generator, layout: str) -> ImageView:
    ground = rng.normal((150, 140, 70), 25, (120, 160, 3))  # dry grass near the marker's hue
    ground[40:70, 50:80] = rng.normal((225, 205, 35), 12, (30, 30, 3))  # a ball's strong chroma
    img8 = np.clip(ground, 0, 255).astype(np.uint8)
    if layout == "bgr8":
        return as_view(np.ascontiguousarray(img8[..., ::-1]), "bgr")
    if layout == "rgb16":
        return as_view(img8.astype(np.uint16) * 257, "rgb")
    return as_view(img8, "rgb")


@pytest.mark.parametrize("layout", ["rgb8", "bgr8", "rgb16"])
@pytest.mark.parametrize("seed", range(6))
def test_strong_part_matches_the_numpy_path(layout: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    view = _frame(rng, layout)
    x0, y0 = int(rng.integers(0, 30)), int(rng.integers(0, 20))
    h, w = 90, 120
    m = np.where(rng.random((h, w)) < [0.2, 0.6, 0.95][seed % 3], 255, 0).astype(np.uint8)
    want = _numpy_part(view, m, x0, y0)
    found, got = strong_part(
        view.array, np.asarray(view.rgb_index, np.intp), float(view.scale), x0, y0, m,
        CAL.chroma_direction, DARK, REL, SHARE,
    )  # fmt: skip
    assert found == (want is not None)
    if want is not None:
        assert 0 < np.count_nonzero(got) < np.count_nonzero(m)  # the case holds a strong part
        np.testing.assert_array_equal(got, want)


def test_an_empty_or_uniform_window_has_no_strong_part() -> None:
    view = as_view(np.full((20, 20, 3), (200, 180, 40), np.uint8), "rgb")
    empty = np.zeros((10, 10), np.uint8)
    full = np.full((10, 10), 255, np.uint8)
    for m in (empty, full):  # nothing set; everything as strong as the high percentile
        found, got = strong_part(
            view.array, np.arange(3), 1.0, 2, 3, m, CAL.chroma_direction, DARK, REL, SHARE
        )
        assert not found and not got.any()

"""Calibrate the marker colour from one reference photo (seed paper section 3.2.1).

A seed colour is taken at a given point, from the most chromatic pixels of a given box, or from
the most saturated round region of the photo; the marker region is grown from it by hue and
saturation, eroded to drop edge pixels, and its pixels give the mean colour, spread and
thresholds of a :class:`MarkerCalibration`. The photo's other pixels, its ground, then narrow
the thresholds where that ground passes them (:mod:`.ground`: yellow balls on grass in low sun).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.markers.colour import (
    MarkerCalibration,
    hsv_of_rgb,
    hue_swap,
    marker_mask,
    mask_hue,
)
from orbitscan.core.markers.ground import Gate, GroundTuning, filled, ground_gate, roundness
from orbitscan.core.markers.params import check_range
from orbitscan.core.markers.view import ChannelOrder, ImageView, as_view

# (x, y, w, h) pixel box of the photo searched for the marker region
Region = tuple[int, int, int, int]


@dataclass(frozen=True, kw_only=True, slots=True)
class CalibrationTuning:
    """Design constants of :func:`calibrate_markers` (chosen on the synthetic and simulated
    reference photos of the tests and benchmarks)."""

    max_search_px: int = 1200  # the automatic search subsamples to ~1200 px on the long side
    seed_patch_px: int = 2  # a point's seed: median of the +-2 px patch around it
    box_chroma_quantile: float = 0.7  # a box's seed: median of its most chromatic 30 %
    # automatic search: markers are far more saturated than grass or soil; strictest first
    auto_saturation_levels: tuple[int, ...] = (170, 140, 110)
    auto_value_min: int = 40
    auto_min_area_px: int = 12  # also the least score (area x roundness^2) accepted
    auto_min_side_px: int = 3
    auto_fill_tolerance: float = 0.3  # box fill deviating this far from pi / 4 scores 0
    pad_strides: int = 2  # the found region's box is grown by 2 strides
    # growing the region from the seed colour
    min_saturation: float = 40.0  # greyer seeds and means have no reliable hue
    min_seed_value: float = 20.0  # darker seeds neither
    grow_hue_tol: float = 14.0  # HSV_FULL units (~20 deg)
    grow_saturation_rel: float = 0.5  # of the seed's saturation, at least grow_saturation_min
    grow_saturation_min: float = 30.0
    grow_value_rel: float = 0.25  # of the seed's value, at least grow_value_min
    grow_value_min: float = 10.0
    # A region that is not round has leaked into a ground of the marker's hue (yellow balls on
    # dry grass in 10 deg sun: the dark olive ground passed the value floor of 0.25 x a clipped
    # highlight, the region grew to 436 px for a 131 px ball): grown again with these higher
    # value floors until its area fills min_roundness of its enclosing circle.
    grow_value_retry: tuple[float, ...] = (0.4, 0.55)
    # ... and then with these higher saturation floors (of the seed's): a ball lit from behind
    # in 10-18 deg sun reads as dark as the tan ground beside it, whose saturation (90-130) is
    # below the ball's (~220) but above 0.5 x it (the region grew to 92 px for a 67 px ball)
    grow_saturation_retry: tuple[float, ...] = (0.7,)
    # a ball's image (perspective ellipse, shaded side) fills 0.80-0.96 in the simulator's
    # reference photos; a ball with dry grass grown onto it 0.48-0.61 (ellipse12-yellow: 0.61)
    min_roundness: float = 0.7
    erode_rel: float = 0.12  # rim erosion, times the region's equivalent radius
    min_pixels: int = 9
    # thresholds from the region's pixels
    hue_quantile: float = 0.95  # hue spread: this quantile of the hue deviations
    hue_tol_spread: float = 1.5  # hue_tol = 1.5 spread + 8, within 10..24
    hue_tol_px: float = 8.0
    hue_tol_range: tuple[float, float] = (10.0, 24.0)
    saturation_quantile: float = 0.05  # saturation_min = 0.55 x this quantile, within 50..160
    saturation_rel: float = 0.55
    saturation_range: tuple[float, float] = (50.0, 160.0)
    # the reference photo's other pixels (its ground) narrow that test where they pass it
    ground: GroundTuning = field(default_factory=GroundTuning)

    def __post_init__(self) -> None:
        for name, lo, hi in _CALIBRATION_TUNING_RANGES:
            check_range(name, getattr(self, name), lo, hi)
        if not self.auto_saturation_levels or not all(
            isinstance(s, int) and 0 <= s <= 255 for s in self.auto_saturation_levels
        ):
            raise ValueError(
                "auto_saturation_levels must be integers in [0, 255], "
                f"got {self.auto_saturation_levels!r}"
            )
        for name in ("grow_value_retry", "grow_saturation_retry"):
            if not all(0.0 <= r <= 1.0 for r in getattr(self, name)):
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if not isinstance(self.ground, GroundTuning):
            raise ValueError(f"ground must be a GroundTuning, got {self.ground!r}")
        for name, hi in (("hue_tol_range", 64.0), ("saturation_range", 255.0)):
            a, b = getattr(self, name)
            check_range(f"{name}[0]", a, 1.0, hi)
            check_range(f"{name}[1]", b, a, hi)


# (name, lowest, highest) of the scalar CalibrationTuning fields
_CALIBRATION_TUNING_RANGES: tuple[tuple[str, float, float], ...] = (
    ("max_search_px", 1, 100000),
    ("seed_patch_px", 0, 1000),
    ("box_chroma_quantile", 0.0, 1.0),
    ("auto_value_min", 0, 255),
    ("auto_min_area_px", 1, 1e9),
    ("auto_min_side_px", 1, 100000),
    ("auto_fill_tolerance", 0.01, 1.0),
    ("pad_strides", 0, 1000),
    ("min_saturation", 0.0, 255.0),
    ("min_seed_value", 0.0, 255.0),
    ("grow_hue_tol", 1.0, 64.0),
    ("grow_saturation_rel", 0.0, 1.0),
    ("grow_saturation_min", 1.0, 255.0),
    ("grow_value_rel", 0.0, 1.0),
    ("grow_value_min", 0.0, 254.0),
    ("erode_rel", 0.0, 1.0),
    ("min_roundness", 0.0, 1.0),
    ("min_pixels", 1, 1e9),
    ("hue_quantile", 0.0, 1.0),
    ("hue_tol_spread", 0.0, 10.0),
    ("hue_tol_px", 0.0, 64.0),
    ("saturation_quantile", 0.0, 1.0),
    ("saturation_rel", 0.0, 1.0),
)


def calibrate_markers(
    image: ArrayLike,
    *,
    point: tuple[float, float] | None = None,
    box: tuple[int, int, int, int] | None = None,
    channel_order: ChannelOrder = "rgb",
    tuning: CalibrationTuning | None = None,
) -> MarkerCalibration:
    """Mean colour and spread of the marker in a reference photo (seed paper section 3.2.1).

    Parameters
    ----------
    image : (H, W, 3) RGB array (see :mod:`orbitscan.core.markers.view` for other layouts).
    point : (u, v) pixel on the marker, or
    box : (x, y, w, h) pixel box around the marker. Without either, the most saturated round
        region of the photo is taken.
    tuning : the design constants (default :class:`CalibrationTuning`).

    The marker region is grown from its seed colour by hue and saturation, eroded to drop edge
    pixels, and averaged. Raises ``ValueError`` when no marker can be found.
    """
    if point is not None and box is not None:
        raise ValueError("give either point or box, not both")
    t = tuning if tuning is not None else CalibrationTuning()
    view = as_view(image, channel_order)
    seed_uv: tuple[int, int] | None
    if point is not None:
        seed, region, seed_uv = _seed_at_point(view, point, t)
    elif box is not None:
        seed, region, seed_uv = _seed_in_box(view, box, t)
    else:
        seed, region, seed_uv = _seed_found(view, t)
    pixels, radius_px, ball_mask = _grow_marker_pixels(view, seed, region, seed_uv, t)
    if len(pixels) < t.min_pixels:
        raise ValueError(
            f"the marker region in the reference photo is too small (< {t.min_pixels} pixels)"
        )
    cal = dataclasses.replace(
        _calibration_of(pixels, t),
        ball_radius_px=round(radius_px, 3),
        image_width_px=view.width,
        image_height_px=view.height,
    )
    return _fitted_to_ground(cal, view, ball_mask, pixels, t.ground)


def _fitted_to_ground(
    cal: MarkerCalibration,
    view: ImageView,
    ball_mask: NDArray[np.uint8],
    pixels: NDArray[np.float64],
    t: GroundTuning,
) -> MarkerCalibration:
    """The calibration with its colour test narrowed against the photo's ground where that
    ground passes it (:func:`.ground.ground_gate`), and the ground's figures recorded."""
    stride = max(1, math.ceil(max(view.height, view.width) / t.max_side_px))
    swap = hue_swap(cal)
    fit = ground_gate(
        view.rgb8(view.array[::stride, ::stride]),
        ball_mask[::stride, ::stride],
        pixels,
        centre_hue=mask_hue(cal.hue_full, swap),
        swap=swap,
        default=Gate(lo=-cal.hue_tol, hi=cal.hue_tol, saturation_min=cal.saturation_min),
        value_min=cal.value_min,
        mean_rgb=cal.mean_rgb,
        tuning=t,
    )
    g = fit.gate
    offset = 0.5 * (g.lo + g.hi)  # in the mask's hue space, which swapping mirrors
    return dataclasses.replace(
        cal,
        hue_tol=0.5 * (g.hi - g.lo),
        hue_offset=(-offset if swap else offset) + 0.0,  # + 0.0: no -0.0 in the file
        saturation_min=g.saturation_min,
        n_ground_px=fit.n_ground_px,
        ground_leak=round(fit.leak, 6),
        ground_margin_deg=round(fit.margin_deg, 2),
        best_colour=fit.best_colour,
        best_colour_margin_deg=round(fit.best_margin_deg, 2),
    )


def _seed_at_point(
    view: ImageView, point: tuple[float, float], t: CalibrationTuning
) -> tuple[NDArray[np.float64], Region, tuple[int, int]]:
    """The median colour of the patch at ``point``; the whole photo is searched."""
    h_img, w_img = view.height, view.width
    u, v = (float(point[0]), float(point[1]))
    if not (0 <= u <= w_img - 1 and 0 <= v <= h_img - 1):
        raise ValueError(f"point ({u}, {v}) is outside the {w_img}x{h_img} image")
    seed_uv = (round(u), round(v))
    k = t.seed_patch_px
    x0, y0 = max(0, seed_uv[0] - k), max(0, seed_uv[1] - k)
    patch = view.rgb8(view.array[y0 : seed_uv[1] + k + 1, x0 : seed_uv[0] + k + 1]).reshape(-1, 3)
    seed = np.median(patch.astype(float), axis=0)
    return seed, (0, 0, w_img, h_img), seed_uv


def _seed_in_box(
    view: ImageView, box: tuple[int, int, int, int], t: CalibrationTuning
) -> tuple[NDArray[np.float64], Region, None]:
    """The median colour of the box's most chromatic pixels; the box is searched."""
    h_img, w_img = view.height, view.width
    if len(box) != 4:
        raise ValueError(f"box must be (x, y, w, h), got {box!r}")
    bx, by, bw, bh = (int(b) for b in box)
    if bw < 3 or bh < 3 or bx < 0 or by < 0 or bx + bw > w_img or by + bh > h_img:
        raise ValueError(f"box {box!r} must lie inside the {w_img}x{h_img} image, >= 3 px wide")
    crop = view.rgb8(view.array[by : by + bh, bx : bx + bw]).reshape(-1, 3).astype(float)
    chroma = np.linalg.norm(crop - crop.mean(axis=1, keepdims=True), axis=1)
    strong = crop[chroma >= np.quantile(chroma, t.box_chroma_quantile)]
    return np.median(strong, axis=0), (bx, by, bw, bh), None


def _seed_found(
    view: ImageView, t: CalibrationTuning
) -> tuple[NDArray[np.float64], Region, tuple[int, int]]:
    """The median colour of the most saturated round region, and its box, on a subsampled copy."""
    h_img, w_img = view.height, view.width
    stride = max(1, math.ceil(max(h_img, w_img) / t.max_search_px))
    sub = view.rgb8(view.array[::stride, ::stride])
    hsv = cv2.cvtColor(sub, cv2.COLOR_RGB2HSV_FULL)
    best, best_score = -1, 0.0
    for s_level in t.auto_saturation_levels:
        cand = cv2.inRange(hsv, (0, s_level, t.auto_value_min), (255, 255, 255))
        n, labels, stats, cents = cv2.connectedComponentsWithStats(cand, connectivity=8)
        for i in range(1, n):
            x, y, w, h, a = (int(s) for s in stats[i])
            if a < t.auto_min_area_px or min(w, h) < t.auto_min_side_px:
                continue
            fill = a / (w * h)
            aspect = min(w, h) / max(w, h)
            roundness = max(0.0, 1.0 - abs(fill - math.pi / 4) / t.auto_fill_tolerance) * aspect
            score = a * roundness**2
            if score > best_score:
                best, best_score = i, score
        if best >= 0 and best_score >= t.auto_min_area_px:
            break
        best, best_score = -1, 0.0
    if best < 0:
        raise ValueError(
            "no saturated round marker found in the reference photo; give a point or a box"
        )
    ys, xs = np.nonzero(labels == best)
    pix = sub[ys, xs].astype(float)
    seed = np.median(pix, axis=0)
    seed_uv = (round(cents[best][0] * stride), round(cents[best][1] * stride))
    x, y, w, h = (int(s) for s in stats[best][:4])
    pad = t.pad_strides * stride
    x0, y0 = max(0, x * stride - pad), max(0, y * stride - pad)
    x1 = min(w_img, (x + w) * stride + pad)
    y1 = min(h_img, (y + h) * stride + pad)
    return seed, (x0, y0, x1 - x0, y1 - y0), seed_uv


def _grow_marker_pixels(
    view: ImageView,
    seed: NDArray[np.float64],
    region: Region,
    seed_uv: tuple[int, int] | None,
    t: CalibrationTuning,
) -> tuple[NDArray[np.float64], float, NDArray[np.uint8]]:
    """Pixels (N, 3) of the marker region connected to the seed, with the rim eroded away,
    the region's radius (px, of the disc of its area, holes filled) and the region as a mask of
    the whole view (1: the ball, holes filled); grown again with a higher value floor while the
    region is not round (``grow_value_retry``, then ``grow_saturation_retry``)."""
    hue, sat, val = hsv_of_rgb(seed)
    if sat < t.min_saturation or val < t.min_seed_value:
        raise ValueError(
            f"the seed colour {tuple(int(c) for c in seed)} is too grey or dark for a marker"
        )
    x0, y0, w, h = region
    crop = view.rgb8(view.array[y0 : y0 + h, x0 : x0 + w])
    best: tuple[float, NDArray[np.uint8]] | None = None
    floors = [(v, t.grow_saturation_rel) for v in (t.grow_value_rel, *t.grow_value_retry)]
    floors += [(t.grow_value_rel, s) for s in t.grow_saturation_retry]
    for value_rel, saturation_rel in floors:
        tmp = MarkerCalibration(
            mean_rgb=(float(seed[0]), float(seed[1]), float(seed[2])),
            std_rgb=(0.0, 0.0, 0.0),
            hue_full=hue,
            hue_tol=t.grow_hue_tol,
            saturation_min=max(t.grow_saturation_min, saturation_rel * sat),
            value_min=max(t.grow_value_min, value_rel * val),
        )
        found = _seed_region(marker_mask(crop, tmp), seed_uv, x0, y0)
        if found is None:
            break
        share = roundness(found)
        if best is None or share > best[0]:
            best = (share, found)
        if share >= t.min_roundness:
            break
    whole = np.zeros((view.height, view.width), np.uint8)
    if best is None:
        return np.empty((0, 3)), 0.0, whole
    region_mask = best[1]
    area = int(region_mask.sum())
    # a highlight inside the ball is a hole of the region, not outside the ball
    radius_px = math.sqrt(float(filled(region_mask).sum()) / math.pi)
    erode = max(1, round(t.erode_rel * math.sqrt(area / math.pi)))
    inner = cv2.erode(
        region_mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode + 1,) * 2)
    )
    if inner.sum() < t.min_pixels:
        inner = region_mask
    whole[y0 : y0 + h, x0 : x0 + w] = filled(region_mask)
    return crop[inner.astype(bool)].astype(float), radius_px, whole


def _seed_region(
    mask: NDArray[Any], seed_uv: tuple[int, int] | None, x0: int, y0: int
) -> NDArray[np.uint8] | None:
    """The connected region of ``mask`` (after a 3x3 closing) at the seed (the nearest
    labelled pixel when the seed is on a highlight or edge), or the largest one; None: none."""
    closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    if n <= 1:
        return None
    h, w = closed.shape[:2]
    if seed_uv is not None:
        su, sv = seed_uv[0] - x0, seed_uv[1] - y0
        lab = int(labels[min(max(sv, 0), h - 1), min(max(su, 0), w - 1)])
        if lab == 0:
            ys, xs = np.nonzero(labels)
            k = int(np.argmin((xs - su) ** 2 + (ys - sv) ** 2))
            lab = int(labels[ys[k], xs[k]])
    else:
        lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return (labels == lab).astype(np.uint8)


def _calibration_of(pixels: NDArray[np.float64], t: CalibrationTuning) -> MarkerCalibration:
    """Mean, spread and thresholds of the marker's pixels (N, 3)."""
    mean = pixels.mean(axis=0)
    std = pixels.std(axis=0)
    hue, sat, _ = hsv_of_rgb(mean)
    if sat < t.min_saturation:
        raise ValueError(
            f"the marker colour {tuple(round(c) for c in mean)} is too grey to segment; "
            "use a saturated ball colour"
        )
    hsv_px = (
        cv2.cvtColor(
            np.clip(np.rint(pixels), 0, 255).astype(np.uint8).reshape(-1, 1, 3),
            cv2.COLOR_RGB2HSV_FULL,
        )
        .reshape(-1, 3)
        .astype(float)
    )
    dh = (hsv_px[:, 0] - hue + 128.0) % 256.0 - 128.0
    hue_spread = float(np.quantile(np.abs(dh), t.hue_quantile))
    sat_low = float(np.quantile(hsv_px[:, 1], t.saturation_quantile))
    return MarkerCalibration(
        mean_rgb=(float(mean[0]), float(mean[1]), float(mean[2])),
        std_rgb=(float(std[0]), float(std[1]), float(std[2])),
        n_pixels=len(pixels),
        hue_full=float(hue),
        hue_tol=float(np.clip(t.hue_tol_spread * hue_spread + t.hue_tol_px, *t.hue_tol_range)),
        saturation_min=float(np.clip(t.saturation_rel * sat_low, *t.saturation_range)),
    )

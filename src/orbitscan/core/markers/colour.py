"""The marker colour model: its calibration, and the hue/saturation test of a pixel as a mask.

The test is brightness-free (shadows pass): OpenCV's HSV_FULL arithmetic and ``cv2.inRange``,
with R and B swapped for reds so that their hue range does not straddle the 0/360 wrap. The
coarse pass reads it through a compiled kernel that equals it on every colour.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.markers.kernels.mask import marker_mask as marker_mask_kernel
from orbitscan.core.markers.params import check_range
from orbitscan.core.markers.view import ImageView


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerCalibration:
    """Mean marker colour and spread from a reference photo, and the thresholds derived from it.

    Colours are 8-bit RGB values (0..255). ``hue_full`` is OpenCV's HSV_FULL hue (0..256 per
    turn) of the mean colour; the accepted hues are ``hue_centre`` +- ``hue_tol`` in the same
    units, where ``hue_centre`` is ``hue_full + hue_offset`` (the calibration moves the window
    away from a ground of the ball's hue); ``saturation_min`` is the minimum HSV saturation
    (0..255), ``value_min`` the minimum HSV value.
    ``delta_min``/``delta_max`` are the paper's ratio-box factors (the paper gives no numbers; ours
    cover sunlit shading of a ball). ``ball_radius_px`` is the reference ball's radius in the
    reference photo of ``image_width_px`` x ``image_height_px`` (0: not recorded, an older file);
    the detector's default size limits follow from it (:func:`size_limits_px`).

    The reference photo's ground as the colour test sees it (:mod:`.ground`; all 0 or empty when
    not measured, an older file): ``n_ground_px`` pixels measured, the share ``ground_leak`` of
    them the test passes, ``ground_margin_deg`` the hue distance of the nearest saturated ground
    to the ball's (``orbitscan plan markers --ground``'s margin), and the buyable colour farthest
    from that ground, ``best_colour``, with its margin ``best_colour_margin_deg``.
    """

    mean_rgb: tuple[float, float, float]
    std_rgb: tuple[float, float, float]
    n_pixels: int = 0
    hue_full: float = 0.0
    hue_tol: float = 14.0  # HSV_FULL units (~20 deg); widened by the calibration spread
    saturation_min: float = 90.0
    value_min: float = 24.0  # darker pixels have no reliable hue (8-bit noise)
    delta_min: float = 0.5  # paper eq. (1); not given in the paper
    delta_max: float = 1.5  # paper eq. (1); not given in the paper
    ball_radius_px: float = 0.0
    image_width_px: int = 0
    image_height_px: int = 0
    hue_offset: float = 0.0
    n_ground_px: int = 0
    ground_leak: float = 0.0
    ground_margin_deg: float = 0.0
    best_colour: str = ""
    best_colour_margin_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mean_rgb", "std_rgb"):
            value = getattr(self, name)
            if (
                not isinstance(value, tuple)
                or len(value) != 3
                or not all(isinstance(x, int | float) and math.isfinite(x) for x in value)
            ):
                raise ValueError(f"{name} must be three finite numbers (0..255), got {value!r}")
            if not all(0.0 <= x <= 255.0 for x in value):
                raise ValueError(f"{name} must lie in 0..255, got {value!r}")
        if max(self.mean_rgb) <= 0:
            raise ValueError(f"mean_rgb must not be black, got {self.mean_rgb!r}")
        check_range("n_pixels", self.n_pixels, 0, 1e12)
        check_range("hue_full", self.hue_full, 0.0, 256.0)
        check_range("hue_tol", self.hue_tol, 1.0, 64.0)
        check_range("saturation_min", self.saturation_min, 1.0, 255.0)
        check_range("value_min", self.value_min, 0.0, 254.0)
        check_range("delta_min", self.delta_min, 0.0, 1.0)
        check_range("delta_max", self.delta_max, 1.0, 10.0)
        check_range("ball_radius_px", self.ball_radius_px, 0.0, 1e5)
        for name in ("image_width_px", "image_height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 10**6:
                raise ValueError(f"{name} must be an integer in [0, 1000000], got {value!r}")
        if self.ball_radius_px > 0 and min(self.image_width_px, self.image_height_px) <= 0:
            raise ValueError("ball_radius_px needs the reference image size (image_width_px, ...)")
        check_range("hue_offset", self.hue_offset, -64.0, 64.0)
        check_range("n_ground_px", self.n_ground_px, 0, 1e12)
        check_range("ground_leak", self.ground_leak, 0.0, 1.0)
        check_range("ground_margin_deg", self.ground_margin_deg, 0.0, 180.0)
        check_range("best_colour_margin_deg", self.best_colour_margin_deg, 0.0, 180.0)
        if not isinstance(self.best_colour, str) or len(self.best_colour) > 40:
            raise ValueError(
                f"best_colour must be a colour name (<= 40 characters), got {self.best_colour!r}"
            )

    @property
    def hue_centre(self) -> float:
        """The centre of the accepted hue window (HSV_FULL units, 0..256)."""
        return (self.hue_full + self.hue_offset) % 256.0

    @property
    def chroma_direction(self) -> NDArray[np.float64]:
        """Unit RGB vector along the marker's chroma (its colour minus its grey part)."""
        r, g, b = self.mean_rgb
        grey = (r + g + b) / 3.0
        c = (r - grey, g - grey, b - grey)
        n = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        if n < 1e-9:
            raise ValueError("mean_rgb is grey; a marker colour needs chroma")
        return np.array([c[0] / n, c[1] / n, c[2] / n])


def hsv_full(rgb8: NDArray[Any], swap: bool) -> NDArray[Any]:
    """HSV_FULL of an RGB uint8 image, of its R/B-swapped version with ``swap``."""
    # Swapping R and B maps hue h -> 240deg - h, which moves reds away from the 0/360 wrap.
    return cv2.cvtColor(rgb8, cv2.COLOR_BGR2HSV_FULL if swap else cv2.COLOR_RGB2HSV_FULL)


def mask_hue(hue: float, swap: bool) -> float:
    """A plain HSV_FULL hue in the mask's hue space (R/B swapped with ``swap``: h -> 240 deg - h)."""
    return (256.0 * 240.0 / 360.0 - hue) % 256.0 if swap else hue


def hue_swap(calibration: MarkerCalibration) -> bool:
    """Whether the marker hue lies nearer the wrap in plain than in R/B-swapped HSV."""
    h = calibration.hue_full
    return min(h, 256.0 - h) < 64.0


def marker_mask(rgb8: NDArray[Any], calibration: MarkerCalibration) -> NDArray[Any]:
    """255 where the hue and saturation match the marker (brightness-free, so shadows pass)."""
    return _marker_mask_hsv(hsv_full(rgb8, hue_swap(calibration)), calibration)


def _hsv_tables() -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """OpenCV's 8-bit HSV_FULL division tables (saturation 255/v, hue 256/(6 diff), 12-bit)."""
    i = np.arange(1, 256, dtype=np.float64)
    sdiv = np.zeros(256, np.int64)
    hdiv = np.zeros(256, np.int64)
    sdiv[1:] = np.rint((255 << 12) / i)
    hdiv[1:] = np.rint((256 << 12) / (6.0 * i))
    return sdiv, hdiv


_SDIV, _HDIV = _hsv_tables()


@functools.lru_cache(maxsize=16)
def _mask_tables(calibration: MarkerCalibration) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Tables of marker_mask's cv2.inRange test for the compiled mask, from inRange itself.

    ``min_diff[v]`` (256,): smallest max - min channel difference whose HSV_FULL saturation
    passes at value v (256 where v fails); ``hue_ok`` (256,): accepted hues. Cached per
    calibration (read-only arrays): building them costs more than a small mask.
    """
    ramp = np.repeat(np.arange(256, dtype=np.uint8)[:, None, None], 3, axis=2)
    full = np.zeros((256, 1, 3), np.uint8)
    full[:] = 255
    hue_ok = _marker_mask_hsv(np.where(np.arange(3) == 0, ramp, full), calibration).ravel() > 0
    sat = _marker_mask_hsv(np.where(np.arange(3) == 1, ramp, full), calibration, any_hue=True)
    val = _marker_mask_hsv(np.where(np.arange(3) == 2, ramp, full), calibration, any_hue=True)
    sat_ok, val_ok = sat.ravel() > 0, val.ravel() > 0
    # Saturation (diff * sdiv[v] + 2^11) >> 12 grows with diff and passes from a floor on.
    diff = np.arange(256)
    s = (diff[None, :] * _SDIV[:, None] + 2048) >> 12  # (v, diff)
    ok = sat_ok[np.minimum(s, 255)] & (diff[None, :] <= np.arange(256)[:, None])
    min_diff = np.where(ok.any(axis=1) & val_ok, np.argmax(ok, axis=1), 256).astype(np.int64)
    for t in (min_diff, hue_ok):
        t.flags.writeable = False
    return min_diff, hue_ok


def _marker_mask_hsv(
    hsv: NDArray[Any], calibration: MarkerCalibration, *, any_hue: bool = False
) -> NDArray[Any]:
    """marker_mask's inRange test on an HSV_FULL (swapped for reds) image."""
    h = mask_hue(calibration.hue_centre, hue_swap(calibration))
    lo = h - calibration.hue_tol
    hi = h + calibration.hue_tol
    if any_hue:
        lo, hi = 0.0, 255.0
    s_min = calibration.saturation_min
    v_min = calibration.value_min
    if lo < 0 or hi > 255:  # only for hues near 64 deg * k; split the range
        m1 = cv2.inRange(hsv, (max(lo, 0.0), s_min, v_min), (min(hi, 255.0), 255, 255))
        lo2, hi2 = (lo + 256.0, 255.0) if lo < 0 else (0.0, hi - 256.0)
        m2 = cv2.inRange(hsv, (lo2, s_min, v_min), (hi2, 255, 255))
        return cv2.bitwise_or(m1, m2)
    return cv2.inRange(hsv, (lo, s_min, v_min), (hi, 255, 255))


def hsv_test_tables(
    calibration: MarkerCalibration,
) -> tuple[bool, NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """The tables of the compiled colour test (``kernels.mask.hsv_passes``): whether R and B
    are swapped, the least channel difference per value, OpenCV's hue division table and
    the accepted hues (cached per calibration)."""
    min_diff, hue_ok = _mask_tables(calibration)
    return hue_swap(calibration), min_diff, _HDIV, hue_ok


def view_mask(
    view: ImageView,
    calibration: MarkerCalibration,
    box: tuple[int, int, int, int] | None = None,
    step: int = 1,
    skip_lone: bool = False,
) -> NDArray[np.uint8]:
    """marker_mask of every step-th pixel of the view inside box (x0, y0, x1, y1), in place;
    with ``skip_lone`` without the runs of odd rows that touch no set pixel of the rows above
    and below (:func:`~orbitscan.core.markers.kernels.mask.marker_mask`)."""
    x0, y0, x1, y1 = box if box is not None else (0, 0, view.width, view.height)
    # within the frame (the kernel reads at unsigned offsets) and at least empty
    x0, y0 = min(max(int(x0), 0), view.width), min(max(int(y0), 0), view.height)
    x1, y1 = min(max(int(x1), x0), view.width), min(max(int(y1), y0), view.height)
    step = max(int(step), 1)
    min_diff, hue_ok = _mask_tables(calibration)
    arr = view.array
    ch = np.asarray(view.rgb_index, np.intp)
    if arr.dtype != np.uint8:  # the kernel reads 8-bit pixels: convert just the samples
        arr = view.rgb8(arr[y0:y1:step, x0:x1:step])
        ch = np.arange(3, dtype=np.intp)
        x0, y0, x1, y1, step = 0, 0, arr.shape[1], arr.shape[0], 1
    return marker_mask_kernel(  # type: ignore[no-any-return]
        arr,
        ch,
        int(y0),
        int(y1),
        int(x0),
        int(x1),
        int(step),
        hue_swap(calibration),
        min_diff,
        _HDIV,
        hue_ok,
        bool(skip_lone),
    )


def hsv_of_rgb(rgb: ArrayLike) -> tuple[float, float, float]:
    """OpenCV's HSV_FULL (hue 0..256 per turn, saturation, value) of one RGB colour."""
    px = np.clip(np.rint(np.asarray(rgb, dtype=float)), 0, 255).astype(np.uint8).reshape(1, 1, 3)
    h, s, v = cv2.cvtColor(px, cv2.COLOR_RGB2HSV_FULL)[0, 0]
    return float(h), float(s), float(v)

"""Coloured ball markers: calibrate their colour from one photo, detect and localise them.

Two detectors share one calibration (seed paper, Mentasti & Pedersini 2019, section 3.2):

- ``method="paper"`` reproduces the paper: a per-channel ratio box around the mean marker colour
  (``delta_min * Cm <= Ci <= delta_max * Cm``), connected regions, an area interval, the
  circularity index ``CI = S / phi_max**2 >= pi / 8`` (``phi_max`` the maximal Feret diameter) and
  the region barycentre as centre.
- ``method="default"`` works coarse to fine: a hue/saturation test (invariant to the brightness
  loss of shadows; OpenCV's HSV_FULL arithmetic) on every s-th pixel of the frame, read in
  place, connected regions (non-disc-like ones split into balls by distance-transform peaks),
  then sub-pixel edge points along rays at full resolution around every candidate, a robust
  circle fit and strict roundness/residual tests (including the 4th radius harmonic of squares).
  Roundness is judged after removing the stretch perspective gives a sphere's image (an ellipse
  elongated away from the image centre, bounded for lenses up to ~96 deg diagonal), with a
  noise allowance for balls under ~6 px; the centre is moved from the ellipse centre to the
  projected ball centre by the same model. The final centre of a whole ball is the first moment
  of its coverage, each edge pixel unmixed between the local ball and ground colours of its
  sector, invariant to a shadow dimming the pixel and corrected for the rim shading of a sphere
  (edge fits are biased towards the lit side by that shading and the ball's cast shadow); the
  edge fit remains for touching and border-cut balls. The per-candidate loops are compiled with
  numba (``orbitscan.core._marker_kernels``, cached on disk after the first call).

Images are RGB ``uint8`` arrays of shape (H, W, 3), pixel centres at integer coordinates (OpenCV:
u right, v down). RGBA, 16-bit and ``channel_order="bgr"`` are accepted as well.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core import _marker_kernels as _kernels
from orbitscan.core.camera import CameraIntrinsics

__all__ = [
    "CircleFit",
    "DetectionParams",
    "Marker",
    "MarkerCalibration",
    "RadiusLimits",
    "calibrate_markers",
    "detect_markers",
    "fit_circle",
    "load_calibration",
    "radius_limits_from_geometry",
    "save_calibration",
]

ChannelOrder = Literal["rgb", "bgr"]

# Internal design constants of the default detector, chosen on the synthetic benchmark
# (benchmarks/markers.py); not user-facing parameters (those live in DetectionParams).
_CHROMA_WEIGHT = 0.3
_CENTROID_HALF_PX = 1.5
_CENTROID_FLOOR = 0.2


# ------------------------------------------------------------------------------------------------
# Results and parameters
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class Marker:
    """One detected ball marker.

    ``u, v``: centre in pixels (u right, v down, origin at the top-left pixel centre).
    ``radius_px``: image radius. ``area_px``: pixels covered (the fitted disc for the default
    method, the region's pixel count for the paper method). ``circularity``: 1 for a circle; the
    default method reports the ratio of the 10th to the 90th percentile edge radius, the paper
    method ``CI / (pi / 4)``. ``score``: confidence in [0, 1]. ``partial``: the ball is cut by the
    image border (its centre is still from a fit to the visible arc).
    """

    u: float
    v: float
    radius_px: float
    area_px: float
    circularity: float
    score: float
    partial: bool = False


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerCalibration:
    """Mean marker colour and spread from a reference photo, and the thresholds derived from it.

    Colours are 8-bit RGB values (0..255). ``hue_full`` is OpenCV's HSV_FULL hue (0..256 per
    turn) of the mean colour, ``hue_tol`` the accepted hue deviation in the same units,
    ``saturation_min`` the minimum HSV saturation (0..255), ``value_min`` the minimum HSV value.
    ``delta_min``/``delta_max`` are the paper's ratio-box factors (the paper gives no numbers; ours
    cover sunlit shading of a ball).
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
        _check_range("n_pixels", self.n_pixels, 0, 1e12)
        _check_range("hue_full", self.hue_full, 0.0, 256.0)
        _check_range("hue_tol", self.hue_tol, 1.0, 64.0)
        _check_range("saturation_min", self.saturation_min, 1.0, 255.0)
        _check_range("value_min", self.value_min, 0.0, 254.0)
        _check_range("delta_min", self.delta_min, 0.0, 1.0)
        _check_range("delta_max", self.delta_max, 1.0, 10.0)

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


def _f64(a: ArrayLike) -> NDArray[np.float64]:
    """``a`` as the C-contiguous float64 array the compiled kernels take."""
    return np.ascontiguousarray(a, dtype=np.float64)


def _check_range(name: str, value: Any, lo: float, hi: float) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or not lo <= value <= hi
    ):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class RadiusLimits:
    """Expected marker radius bounds (px) as a function of the image row ``v``.

    ``v_px`` increasing rows; ``min_radius_px``/``max_radius_px`` the bounds there (0, 0 where no
    ground is visible). Between rows the bounds are linearly interpolated. ``expected_px``, when
    given, is the (smallest, largest) radius the geometry predicts per row before the bounds'
    tolerance: a candidate that size is judged round with its edge noise allowed for.
    """

    v_px: tuple[float, ...]
    min_radius_px: tuple[float, ...]
    max_radius_px: tuple[float, ...]
    expected_px: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    def __post_init__(self) -> None:
        n = len(self.v_px)
        if n < 2 or len(self.min_radius_px) != n or len(self.max_radius_px) != n:
            raise ValueError("v_px, min_radius_px and max_radius_px need the same length >= 2")
        if any(b <= a for a, b in zip(self.v_px, self.v_px[1:], strict=False)):
            raise ValueError("v_px must be strictly increasing")
        if any(
            lo > hi or lo < 0 for lo, hi in zip(self.min_radius_px, self.max_radius_px, strict=True)
        ):
            raise ValueError("radius bounds must satisfy 0 <= min_radius_px <= max_radius_px")
        if self.expected_px is not None and (
            len(self.expected_px) != 2
            or any(len(e) != n for e in self.expected_px)
            or any(lo > hi or lo < 0 for lo, hi in zip(*self.expected_px, strict=True))
        ):
            raise ValueError(
                "expected_px must be (smallest, largest) radii per row, 0 <= smallest <= largest"
            )

    def bounds(self, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(min, max) radius in pixels at rows ``v`` (array-like)."""
        vv = np.asarray(v, dtype=float)
        return (
            np.interp(vv, self.v_px, self.min_radius_px),
            np.interp(vv, self.v_px, self.max_radius_px),
        )

    def sized_as_ball(self, v: ArrayLike, r: ArrayLike, slack: float = 0.15) -> NDArray[np.bool_]:
        """Whether radius ``r`` at row ``v`` is within ``slack`` of the predicted range."""
        vv = np.asarray(v, dtype=float)
        rr = np.asarray(r, dtype=float)
        if self.expected_px is None:
            return np.zeros(np.broadcast(vv, rr).shape, dtype=bool)
        lo = np.interp(vv, self.v_px, self.expected_px[0])
        hi = np.interp(vv, self.v_px, self.expected_px[1])
        return (lo > 0) & (rr >= (1.0 - slack) * lo) & (rr <= (1.0 + slack) * hi)


@dataclass(frozen=True, kw_only=True, slots=True)
class DetectionParams:
    """Parameters of :func:`detect_markers`.

    ``min_radius_px``/``max_radius_px`` bound the image radius of a marker (and, for the paper
    method, the area interval ``S_min = pi r_min^2``, ``S_max = pi r_max^2``). ``radius_limits``
    (from :func:`radius_limits_from_geometry`) narrows them per image row. ``stride`` is the
    subsampling step of the coarse pass (``None``: chosen from the smallest radius so that the
    smallest marker still spans ~4 subsampled pixels). ``n_rays`` edge rays per candidate.
    """

    min_radius_px: float = 4.0
    max_radius_px: float = 400.0
    radius_limits: RadiusLimits | None = None
    stride: int | None = None
    n_rays: int = 48  # fewer lose accuracy on the benchmark frames, more gain nothing (measured)
    min_circularity: float = 0.86  # p10/p90 edge radius: a square gives 0.71
    max_fit_rms_px: float = 0.45  # plus 2 % of the radius; a square of radius 12 gives ~1.4 px
    min_inlier_fraction: float = 0.7  # of the valid rays; shading biases push some off the fit
    min_visible_fraction: float = 0.55  # fewer in-image edge rays: a cut ball is dropped
    min_edge_contrast: float = 6.0  # chroma step (8-bit units) at a real ball edge
    include_partial: bool = True
    paper_min_ci: float = math.pi / 8.0  # paper section 3.2.2

    def __post_init__(self) -> None:
        _check_range("min_radius_px", self.min_radius_px, 1.0, 5000.0)
        _check_range("max_radius_px", self.max_radius_px, self.min_radius_px, 10000.0)
        if self.stride is not None and (
            isinstance(self.stride, bool)
            or not isinstance(self.stride, int)
            or not 1 <= self.stride <= 16
        ):
            raise ValueError(f"stride must be None or an integer in [1, 16], got {self.stride!r}")
        if (
            isinstance(self.n_rays, bool)
            or not isinstance(self.n_rays, int)
            or not 12 <= self.n_rays <= 1024
        ):
            raise ValueError(f"n_rays must be an integer in [12, 1024], got {self.n_rays!r}")
        _check_range("min_circularity", self.min_circularity, 0.0, 1.0)
        _check_range("max_fit_rms_px", self.max_fit_rms_px, 0.0, 100.0)
        _check_range("min_inlier_fraction", self.min_inlier_fraction, 0.0, 1.0)
        _check_range("min_visible_fraction", self.min_visible_fraction, 0.0, 1.0)
        _check_range("min_edge_contrast", self.min_edge_contrast, 0.0, 255.0)
        _check_range("paper_min_ci", self.paper_min_ci, 0.0, math.pi / 4.0)
        if self.radius_limits is not None and not isinstance(self.radius_limits, RadiusLimits):
            raise ValueError("radius_limits must be a RadiusLimits or None")

    def coarse_stride(self) -> int:
        if self.stride is not None:
            return self.stride
        r_min = self.min_radius_px
        if self.radius_limits is not None:
            lim = np.asarray(self.radius_limits.min_radius_px)
            lim = lim[lim > 0]
            if lim.size:
                r_min = max(r_min, float(lim.min()))
        return int(max(1, min(8, math.floor(r_min / 1.6))))


# ------------------------------------------------------------------------------------------------
# Image handling
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _View:
    """The caller's array, read in place: which channels are R, G, B and how to scale to 8 bit."""

    array: NDArray[Any]
    rgb_index: tuple[int, int, int]
    scale: float  # multiply to get 8-bit values

    @property
    def height(self) -> int:
        return int(self.array.shape[0])

    @property
    def width(self) -> int:
        return int(self.array.shape[1])

    def rgb8(self, array: NDArray[Any]) -> NDArray[Any]:
        """A contiguous RGB uint8 copy of (a crop or subsample of) the array."""
        if array.shape[2] == 3 and self.rgb_index == (0, 1, 2):
            out = array
        elif array.shape[2] == 3 and self.rgb_index == (2, 1, 0):
            out = array[..., ::-1]
        else:
            out = array[..., list(self.rgb_index)]
        if out.dtype != np.uint8:
            out = np.clip(np.rint(out.astype(np.float32) * self.scale), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(out)


def _as_view(image: ArrayLike, channel_order: ChannelOrder) -> _View:
    arr = np.asarray(image)
    if arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 1):
        raise ValueError(
            "colour image needed (H, W, 3) RGB, (H, W, 4) RGBA or BGR; got a greyscale image of "
            f"shape {arr.shape}"
        )
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"image must have shape (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[0] < 3 or arr.shape[1] < 3:
        raise ValueError(f"image is too small: {arr.shape}")
    if arr.dtype == np.uint8:
        scale = 1.0
    elif arr.dtype == np.uint16:
        scale = 255.0 / 65535.0
    else:
        raise ValueError(f"image dtype must be uint8 or uint16, got {arr.dtype}")
    if channel_order == "rgb":
        idx = (0, 1, 2)
    elif channel_order == "bgr":
        idx = (2, 1, 0)
    else:
        raise ValueError(f"channel_order must be 'rgb' or 'bgr', got {channel_order!r}")
    # The compiled kernels take one array type per dtype: C-contiguous, aligned and writeable
    # (numba types a read-only or strided array differently and would compile it anew, ~10 s).
    # Such frames (np.asarray of a PIL image, a crop, a channel-reversed view) are copied.
    arr = np.require(arr, requirements=("C", "A", "W"))
    return _View(arr, idx, scale)


def _hsv_full(rgb8: NDArray[Any], swap: bool) -> NDArray[Any]:
    # Swapping R and B maps hue h -> 240deg - h, which moves reds away from the 0/360 wrap.
    return cv2.cvtColor(rgb8, cv2.COLOR_BGR2HSV_FULL if swap else cv2.COLOR_RGB2HSV_FULL)


def _hue_swap(calibration: MarkerCalibration) -> bool:
    """Whether the marker hue lies nearer the wrap in plain than in R/B-swapped HSV."""
    h = calibration.hue_full
    return min(h, 256.0 - h) < 64.0


def _marker_mask(rgb8: NDArray[Any], calibration: MarkerCalibration) -> NDArray[Any]:
    """255 where the hue and saturation match the marker (brightness-free, so shadows pass)."""
    return _marker_mask_hsv(_hsv_full(rgb8, _hue_swap(calibration)), calibration)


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
    """Tables of _marker_mask's cv2.inRange test for the compiled mask, from inRange itself.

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
    """_marker_mask's inRange test on an HSV_FULL (swapped for reds) image."""
    h = calibration.hue_full
    if _hue_swap(calibration):
        h = (256.0 * 240.0 / 360.0 - h) % 256.0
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


def _view_mask(
    view: _View,
    calibration: MarkerCalibration,
    box: tuple[int, int, int, int] | None = None,
    step: int = 1,
) -> NDArray[np.uint8]:
    """_marker_mask of every step-th pixel of the view inside box (x0, y0, x1, y1), in place."""
    x0, y0, x1, y1 = box if box is not None else (0, 0, view.width, view.height)
    min_diff, hue_ok = _mask_tables(calibration)
    arr = view.array
    ch = np.asarray(view.rgb_index, np.intp)
    if arr.dtype != np.uint8:  # the kernel reads 8-bit pixels: convert just the samples
        arr = view.rgb8(arr[y0:y1:step, x0:x1:step])
        ch = np.arange(3, dtype=np.intp)
        x0, y0, x1, y1, step = 0, 0, arr.shape[1], arr.shape[0], 1
    return _kernels.marker_mask(  # type: ignore[no-any-return]
        arr,
        ch,
        int(y0),
        int(y1),
        int(x0),
        int(x1),
        int(step),
        _hue_swap(calibration),
        min_diff,
        _HDIV,
        hue_ok,
    )


def _hsv_of_rgb(rgb: ArrayLike) -> tuple[float, float, float]:
    px = np.clip(np.rint(np.asarray(rgb, dtype=float)), 0, 255).astype(np.uint8).reshape(1, 1, 3)
    h, s, v = cv2.cvtColor(px, cv2.COLOR_RGB2HSV_FULL)[0, 0]
    return float(h), float(s), float(v)


# ------------------------------------------------------------------------------------------------
# Circle fit
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class CircleFit:
    """Result of :func:`fit_circle`; falsy when the fit failed (``reason`` says why)."""

    u: float
    v: float
    radius: float
    rms: float
    n_inliers: int
    reason: str = ""

    def __bool__(self) -> bool:
        return not self.reason

    @classmethod
    def failed(cls, reason: str) -> CircleFit:
        """A failed fit carrying ``reason``."""
        return cls(
            u=math.nan, v=math.nan, radius=math.nan, rms=math.nan, n_inliers=0, reason=reason
        )


def _robust_fit_batch(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    valid: NDArray[np.bool_],
    iterations: int = 3,
    gn_steps: int = 2,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.float64],
]:
    """Kasa fits with residual-based outlier rejection, then Gauss-Newton geometric refinement.

    One fit per row of the (n, m) point sets (compiled loop). The first Kasa fit keeps its best
    75 % of the points, later ones a 3-MAD band; Gauss-Newton on the geometric distance removes
    the algebraic fit's bias on arcs. Returns centre x, y, radius, inlier mask (n, m) and rms
    geometric residual of the inliers.
    """
    return _kernels.robust_fit(  # type: ignore[no-any-return]
        _f64(x),
        _f64(y),
        np.ascontiguousarray(valid, dtype=np.bool_),
        int(iterations),
        int(gn_steps),
    )


def fit_circle(points: ArrayLike, *, iterations: int = 6) -> CircleFit:
    """Robust least-squares circle through 2D points (N, 2), in pixels.

    An algebraic (Kasa) fit with residual-based outlier rejection, refined by Gauss-Newton on the
    geometric distance. Returns a falsy :class:`CircleFit` for fewer than 3 points or collinear
    points.

    >>> t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    >>> f = fit_circle(np.c_[3 + 5 * np.cos(t), -2 + 5 * np.sin(t)])
    >>> bool(f), round(f.u, 6), round(f.v, 6), round(f.radius, 6)
    (True, 3.0, -2.0, 5.0)
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 3 or not np.all(np.isfinite(p)):
        return CircleFit.failed("need at least 3 finite points")
    spread = float(np.ptp(p, axis=0).max())
    centred = p - p.mean(axis=0)
    if spread <= 0 or np.linalg.svd(centred, compute_uv=False)[-1] < 1e-9 * max(
        spread, 1.0
    ) * math.sqrt(len(p)):
        return CircleFit.failed("points are collinear")
    cx, cy, r, inl, rms = _robust_fit_batch(
        p[None, :, 0], p[None, :, 1], np.ones((1, len(p)), bool), iterations
    )
    if not (np.isfinite(cx[0]) and np.isfinite(r[0]) and r[0] > 0):
        return CircleFit.failed("fit did not converge")
    return CircleFit(
        u=float(cx[0]),
        v=float(cy[0]),
        radius=float(r[0]),
        rms=float(rms[0]),
        n_inliers=int(inl.sum()),
    )


# ------------------------------------------------------------------------------------------------
# Calibration
# ------------------------------------------------------------------------------------------------
def calibrate_markers(
    image: ArrayLike,
    *,
    point: tuple[float, float] | None = None,
    box: tuple[int, int, int, int] | None = None,
    channel_order: ChannelOrder = "rgb",
) -> MarkerCalibration:
    """Mean colour and spread of the marker in a reference photo (seed paper section 3.2.1).

    Parameters
    ----------
    image : (H, W, 3) RGB array (see module docstring for other layouts).
    point : (u, v) pixel on the marker, or
    box : (x, y, w, h) pixel box around the marker. Without either, the most saturated round
        region of the photo is taken.

    The marker region is grown from its seed colour by hue and saturation, eroded to drop edge
    pixels, and averaged. Raises ``ValueError`` when no marker can be found.
    """
    if point is not None and box is not None:
        raise ValueError("give either point or box, not both")
    view = _as_view(image, channel_order)
    h_img, w_img = view.height, view.width
    stride = max(1, math.ceil(max(h_img, w_img) / 1200))
    if point is not None:
        u, v = (float(point[0]), float(point[1]))
        if not (0 <= u <= w_img - 1 and 0 <= v <= h_img - 1):
            raise ValueError(f"point ({u}, {v}) is outside the {w_img}x{h_img} image")
        seed_uv = (round(u), round(v))
        x0, y0 = max(0, seed_uv[0] - 2), max(0, seed_uv[1] - 2)
        patch = view.rgb8(view.array[y0 : seed_uv[1] + 3, x0 : seed_uv[0] + 3]).reshape(-1, 3)
        seed = np.median(patch.astype(float), axis=0)
        region: tuple[int, int, int, int] = (0, 0, w_img, h_img)
    elif box is not None:
        if len(box) != 4:
            raise ValueError(f"box must be (x, y, w, h), got {box!r}")
        bx, by, bw, bh = (int(b) for b in box)
        if bw < 3 or bh < 3 or bx < 0 or by < 0 or bx + bw > w_img or by + bh > h_img:
            raise ValueError(f"box {box!r} must lie inside the {w_img}x{h_img} image, >= 3 px wide")
        crop = view.rgb8(view.array[by : by + bh, bx : bx + bw]).reshape(-1, 3).astype(float)
        chroma = np.linalg.norm(crop - crop.mean(axis=1, keepdims=True), axis=1)
        strong = crop[chroma >= np.quantile(chroma, 0.7)]
        seed = np.median(strong, axis=0)
        region = (bx, by, bw, bh)
        seed_uv = None  # type: ignore[assignment]
    else:
        sub = view.rgb8(view.array[::stride, ::stride])
        hsv = cv2.cvtColor(sub, cv2.COLOR_RGB2HSV_FULL)
        best, best_score = -1, 0.0
        # Markers are far more saturated than grass or soil; try the strictest level first.
        for s_level in (170, 140, 110):
            cand = cv2.inRange(hsv, (0, s_level, 40), (255, 255, 255))
            n, labels, stats, cents = cv2.connectedComponentsWithStats(cand, connectivity=8)
            for i in range(1, n):
                x, y, w, h, a = (int(s) for s in stats[i])
                if a < 12 or min(w, h) < 3:
                    continue
                fill = a / (w * h)
                aspect = min(w, h) / max(w, h)
                roundness = max(0.0, 1.0 - abs(fill - math.pi / 4) / 0.3) * aspect
                score = a * roundness**2
                if score > best_score:
                    best, best_score = i, score
            if best >= 0 and best_score >= 12:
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
        pad = 2 * stride
        x0, y0 = max(0, x * stride - pad), max(0, y * stride - pad)
        x1 = min(w_img, (x + w) * stride + pad)
        y1 = min(h_img, (y + h) * stride + pad)
        region = (x0, y0, x1 - x0, y1 - y0)
    pixels = _grow_marker_pixels(view, seed, region, seed_uv)
    if len(pixels) < 9:
        raise ValueError("the marker region in the reference photo is too small (< 9 pixels)")
    mean = pixels.mean(axis=0)
    std = pixels.std(axis=0)
    hue, sat, _ = _hsv_of_rgb(mean)
    if sat < 40:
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
    hue_spread = float(np.quantile(np.abs(dh), 0.95))
    sat_low = float(np.quantile(hsv_px[:, 1], 0.05))
    return MarkerCalibration(
        mean_rgb=(float(mean[0]), float(mean[1]), float(mean[2])),
        std_rgb=(float(std[0]), float(std[1]), float(std[2])),
        n_pixels=len(pixels),
        hue_full=float(hue),
        hue_tol=float(np.clip(1.5 * hue_spread + 8.0, 10.0, 24.0)),
        saturation_min=float(np.clip(0.55 * sat_low, 50.0, 160.0)),
    )


def _grow_marker_pixels(
    view: _View,
    seed: NDArray[np.float64],
    region: tuple[int, int, int, int],
    seed_uv: tuple[int, int] | None,
) -> NDArray[np.float64]:
    """Pixels (N, 3) of the marker region connected to the seed, with the rim eroded away."""
    hue, sat, val = _hsv_of_rgb(seed)
    if sat < 40 or val < 20:
        raise ValueError(
            f"the seed colour {tuple(int(c) for c in seed)} is too grey or dark for a marker"
        )
    tmp = MarkerCalibration(
        mean_rgb=(float(seed[0]), float(seed[1]), float(seed[2])),
        std_rgb=(0.0, 0.0, 0.0),
        hue_full=hue,
        hue_tol=14.0,
        saturation_min=max(30.0, 0.5 * sat),
        value_min=max(10.0, 0.25 * val),
    )
    x0, y0, w, h = region
    crop = view.rgb8(view.array[y0 : y0 + h, x0 : x0 + w])
    mask = _marker_mask(crop, tmp)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.empty((0, 3))
    if seed_uv is not None:
        su, sv = seed_uv[0] - x0, seed_uv[1] - y0
        lab = int(labels[min(max(sv, 0), h - 1), min(max(su, 0), w - 1)])
        if lab == 0:  # seed on a highlight or edge: nearest labelled pixel
            ys, xs = np.nonzero(labels)
            k = int(np.argmin((xs - su) ** 2 + (ys - sv) ** 2))
            lab = int(labels[ys[k], xs[k]])
    else:
        lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    region_mask = (labels == lab).astype(np.uint8)
    area = int(region_mask.sum())
    erode = max(1, round(0.12 * math.sqrt(area / math.pi)))
    inner = cv2.erode(
        region_mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode + 1,) * 2)
    )
    if inner.sum() < 9:
        inner = region_mask
    return crop[inner.astype(bool)].astype(float)


_CALIBRATION_FIELDS = (
    "mean_rgb",
    "std_rgb",
    "n_pixels",
    "hue_full",
    "hue_tol",
    "saturation_min",
    "value_min",
    "delta_min",
    "delta_max",
)


def save_calibration(calibration: MarkerCalibration, path: str | Path) -> None:
    """Write the calibration as a small TOML file (``[marker]`` table)."""
    import tomli_w

    table: dict[str, Any] = {}
    for name in _CALIBRATION_FIELDS:
        value = getattr(calibration, name)
        table[name] = [round(float(x), 4) for x in value] if isinstance(value, tuple) else value
    text = "# orbitscan marker colour calibration (8-bit RGB; HSV_FULL hue units)\n"
    text += tomli_w.dumps({"marker": table})
    Path(path).write_text(text, encoding="utf-8")


def load_calibration(path: str | Path) -> MarkerCalibration:
    """Read a calibration written by :func:`save_calibration`.

    A missing or malformed file raises ``ValueError`` naming the file and the bad field.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"calibration file {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"calibration file {str(p)!r} cannot be read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"calibration file {str(p)!r} is not valid TOML: {exc}") from None
    table = data.get("marker")
    if not isinstance(table, dict):
        raise ValueError(f"calibration file {str(p)!r} has no [marker] table")
    unknown = sorted(set(table) - set(_CALIBRATION_FIELDS))
    if unknown:
        raise ValueError(
            f"calibration file {str(p)!r}: unknown field(s) {unknown}; "
            f"accepted: {list(_CALIBRATION_FIELDS)}"
        )
    kwargs: dict[str, Any] = {}
    for name in _CALIBRATION_FIELDS:
        if name not in table:
            if name in ("mean_rgb", "std_rgb"):
                raise ValueError(f"calibration file {str(p)!r}: missing field {name}")
            continue
        value = table[name]
        if name in ("mean_rgb", "std_rgb"):
            if not isinstance(value, list) or len(value) != 3:
                raise ValueError(
                    f"calibration file {str(p)!r}: field {name} must be 3 numbers, got {value!r}"
                )
            value = tuple(value)
        kwargs[name] = value
    if "hue_full" not in kwargs:
        kwargs["hue_full"] = (
            _hsv_of_rgb(kwargs["mean_rgb"])[0] if _valid_rgb(kwargs["mean_rgb"]) else 0.0
        )
    try:
        return MarkerCalibration(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"calibration file {str(p)!r}: {exc}") from None


def _valid_rgb(value: Any) -> bool:
    return isinstance(value, tuple) and all(isinstance(x, int | float) for x in value)


# ------------------------------------------------------------------------------------------------
# Geometry
# ------------------------------------------------------------------------------------------------
def radius_limits_from_geometry(
    intrinsics: CameraIntrinsics,
    *,
    height_m: float,
    gimbal_pitch: float,
    ball_radius_m: float,
    tolerance: float = 0.35,
    height_tolerance_m: float = 0.0,
    n_rows: int = 33,
) -> RadiusLimits:
    """Expected image radius of a ball on flat ground, per image row, widened to bounds.

    The camera is ``height_m`` above the ground, its gimbal pitched by ``gimbal_pitch`` (rad,
    negative looks down) and level in roll. For each row the ray through the row (at the left
    edge, centre and right edge) is intersected with the plane of ball centres; the ball's
    apparent radius there is ``f * R / sqrt(d^2 - R^2)`` stretched by the off-axis angle. Bounds are
    the smallest/largest of these times ``1 -/+ tolerance`` (and the height uncertainty). Rows
    that see no ground get (0, 0), so nothing is detected there.

    >>> cam = CameraIntrinsics.from_sensor(sensor_width_mm=6.17, sensor_height_mm=4.55,
    ...     focal_mm=3.61, width_px=4000, height_px=3000)
    >>> lim = radius_limits_from_geometry(cam, height_m=10.0, gimbal_pitch=-math.pi / 2,
    ...     ball_radius_m=0.1)
    >>> lo, hi = lim.bounds(1500.0)
    >>> bool(lo < 23.5 < hi)
    True
    """
    _check_range("height_m", height_m, 1e-3, 1e5)
    _check_range("ball_radius_m", ball_radius_m, 1e-4, 100.0)
    _check_range("gimbal_pitch", gimbal_pitch, -math.pi / 2 - 1e-9, math.pi / 2)
    _check_range("tolerance", tolerance, 0.0, 0.95)
    _check_range("height_tolerance_m", height_tolerance_m, 0.0, 1e5)
    if height_m - height_tolerance_m <= ball_radius_m:
        raise ValueError("height_m - height_tolerance_m must exceed ball_radius_m")
    rows = np.linspace(0.0, intrinsics.height_px - 1.0, n_rows)
    cols = np.array([0.0, intrinsics.cx, intrinsics.width_px - 1.0])
    uu, vv = np.meshgrid(cols, rows)
    rays = intrinsics.ray(np.c_[uu.ravel(), vv.ravel()])  # optical frame unit rays
    f = 0.5 * (intrinsics.fx + intrinsics.fy)
    sp, cp = math.sin(gimbal_pitch), math.cos(gimbal_pitch)
    up = -cp * rays[:, 1] + sp * rays[:, 2]  # up component of each ray
    lo_all = np.zeros(len(rays))
    hi_all = np.zeros(len(rays))
    for dh, sink in ((-height_tolerance_m, hi_all), (height_tolerance_m, lo_all)):
        h = height_m + dh - ball_radius_m
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(up < -1e-6, h / -up, np.nan)
        d = t  # rays are unit vectors
        cos_off = rays[:, 2]
        ang = np.arcsin(np.clip(ball_radius_m / np.maximum(d, ball_radius_m * 1.0001), 0, 1))
        r_minor = f * np.tan(ang) / np.maximum(cos_off, 1e-6)
        r_major = r_minor / np.maximum(cos_off, 1e-6)
        sink[:] = r_major if sink is hi_all else r_minor
    e_lo = np.nan_to_num(lo_all.reshape(n_rows, 3), nan=np.inf).min(axis=1)
    e_hi = np.nan_to_num(hi_all.reshape(n_rows, 3), nan=-np.inf).max(axis=1)
    none = ~np.isfinite(e_lo) | ~np.isfinite(e_hi)
    e_lo[none] = 0.0
    e_hi[none] = 0.0
    return RadiusLimits(
        v_px=tuple(float(r) for r in rows),
        min_radius_px=tuple(float(x) for x in e_lo * (1.0 - tolerance)),
        max_radius_px=tuple(float(x) for x in e_hi * (1.0 + tolerance)),
        expected_px=(tuple(float(x) for x in e_lo), tuple(float(x) for x in e_hi)),
    )


# ------------------------------------------------------------------------------------------------
# Detection
# ------------------------------------------------------------------------------------------------
def detect_markers(
    image: ArrayLike,
    calibration: MarkerCalibration,
    *,
    method: Literal["default", "paper"] = "default",
    params: DetectionParams | None = None,
    channel_order: ChannelOrder = "rgb",
) -> tuple[Marker, ...]:
    """Find the ball markers in an image.

    Parameters
    ----------
    image : (H, W, 3) RGB uint8 array (also RGBA, uint16, or BGR with ``channel_order="bgr"``).
    calibration : colour calibration from :func:`calibrate_markers` / :func:`load_calibration`.
    method : ``"default"`` (coarse-to-fine, sub-pixel) or ``"paper"`` (seed paper section 3.2).
    params : size limits and thresholds.

    Returns
    -------
    tuple of :class:`Marker`, sorted by ``v`` then ``u``; empty when there are none.

    Examples
    --------
    >>> img = np.full((120, 160, 3), 90, np.uint8)
    >>> _ = cv2.circle(img, (80, 60), 12, (210, 30, 25), -1)
    >>> cal = calibrate_markers(img)
    >>> [(round(m.u), round(m.v), round(m.radius_px)) for m in detect_markers(img, cal)]
    [(80, 60, 12)]
    """
    if not isinstance(calibration, MarkerCalibration):
        raise ValueError("calibration must be a MarkerCalibration")
    p = params if params is not None else DetectionParams()
    view = _as_view(image, channel_order)
    if method == "paper":
        markers = _detect_paper(view, calibration, p)
    elif method == "default":
        markers = _detect_default(view, calibration, p)
    else:
        raise ValueError(f"method must be 'default' or 'paper', got {method!r}")
    return tuple(sorted(markers, key=lambda m: (m.v, m.u)))


def _radius_ok(
    p: DetectionParams, v: NDArray[np.float64], r: NDArray[np.float64]
) -> NDArray[np.bool_]:
    ok = (r >= p.min_radius_px) & (r <= p.max_radius_px)
    if p.radius_limits is not None:
        lo, hi = p.radius_limits.bounds(v)
        ok &= (r >= lo) & (r <= hi)
    return ok


# --- paper method -------------------------------------------------------------------------------
def _detect_paper(view: _View, cal: MarkerCalibration, p: DetectionParams) -> list[Marker]:
    rgb = view.rgb8(view.array)
    cm = np.asarray(cal.mean_rgb)
    lo = tuple(float(x) for x in cal.delta_min * cm)
    hi = tuple(float(min(255.0, x)) for x in cal.delta_max * cm)
    mask = cv2.inRange(rgb, lo, hi)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    s_min = math.pi * p.min_radius_px**2
    s_max = math.pi * p.max_radius_px**2
    out: list[Marker] = []
    h_img, w_img = mask.shape
    for i in range(1, n):
        x, y, w, h, area = (int(s) for s in stats[i])
        if not s_min <= area <= s_max:
            continue
        roi = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        contours, _ = cv2.findContours(roi, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(float)
        hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(float)
        diff = hull[:, None, :] - hull[None, :, :]
        phi_max = float(np.sqrt((diff**2).sum(axis=2).max())) if len(hull) > 1 else 0.0
        if phi_max <= 0:
            continue
        ci = area / phi_max**2
        if ci < p.paper_min_ci:
            continue
        u, v = float(cents[i][0]), float(cents[i][1])
        radius = phi_max / 2.0
        if p.radius_limits is not None:
            rlo, rhi = p.radius_limits.bounds(v)
            if not float(rlo) <= math.sqrt(area / math.pi) <= float(rhi):
                continue
        partial = x == 0 or y == 0 or x + w == w_img or y + h == h_img
        if partial and not p.include_partial:
            continue
        out.append(
            Marker(
                u=u,
                v=v,
                radius_px=radius,
                area_px=float(area),
                circularity=float(ci / (math.pi / 4.0)),
                score=float(min(1.0, ci / (math.pi / 4.0))),
                partial=bool(partial),
            )
        )
    return out


# --- default method -----------------------------------------------------------------------------
@dataclass(slots=True)
class _Candidates:
    u: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    v: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    r: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))


def _detect_default(view: _View, cal: MarkerCalibration, p: DetectionParams) -> list[Marker]:
    s = p.coarse_stride()
    mask = _view_mask(view, cal, step=s)
    st, ce = _region_stats(mask, 0.25 * math.pi * (p.min_radius_px / s) ** 2 - 1.0)
    if st.shape[0] == 0:
        return []
    area = st[:, cv2.CC_STAT_AREA]
    bw, bh = st[:, cv2.CC_STAT_WIDTH], st[:, cv2.CC_STAT_HEIGHT]
    r_lo = p.min_radius_px
    r_hi = p.max_radius_px
    if p.radius_limits is not None:
        lo_rows, hi_rows = p.radius_limits.bounds(
            np.arange(0, view.height, max(1, view.height // 64))
        )
        pos = hi_rows > 0
        if pos.any():
            r_lo = max(r_lo, float(lo_rows[pos].min()))
            r_hi = min(r_hi, float(hi_rows[pos].max()))
        else:
            return []
    # Loose gates in subsampled pixels: a shaded ball may lose up to half of its disc to the
    # brightness floor, and clusters of touching balls can be several discs wide.
    a_min = max(1.0, 0.25 * math.pi * (r_lo / s) ** 2 - 1.0)
    a_max = 6.0 * math.pi * (r_hi / s + 1.0) ** 2
    keep = (area >= a_min) & (area <= a_max) & (np.maximum(bw, bh) * s >= r_lo)
    idx = np.nonzero(keep)[0]
    if idx.size == 0:
        return []
    aspect = np.minimum(bw, bh) / np.maximum(bw, bh)
    fill = area / (bw * bh)
    # Disc-like regions start from their centroid; the others (touching balls, shaded balls that
    # lost their dark side, distractors) from distance-transform peaks in a full-resolution
    # window, which also splits touching balls. Then one vectorised refinement for all.
    # Two touching discs fill at most ~0.68 of their bounding box (0.54 side by side diagonally).
    simple = (
        (aspect[idx] >= _SPLIT_ASPECT)
        & (fill[idx] >= _SPLIT_FILL)
        & (np.maximum(bw[idx], bh[idx]) * s <= 2.2 * r_hi + 2 * s)
    )
    cand_u = ce[idx, 0] * s
    cand_v = ce[idx, 1] * s
    cand_r = np.maximum(np.sqrt(area[idx] / math.pi), 0.5 * np.maximum(bw[idx], bh[idx])) * s
    u_all, v_all, r_all = [cand_u[simple]], [cand_v[simple]], [cand_r[simple]]
    if (~simple).any():
        pieces = _split_regions(view, cal, p, st[idx[~simple]], s, r_lo)
        u_all.append(pieces.u)
        v_all.append(pieces.v)
        r_all.append(pieces.r)
    cands = _Candidates(u=np.concatenate(u_all), v=np.concatenate(v_all), r=np.concatenate(r_all))
    markers, _ = _refine(view, cal, p, cands)
    return markers


def _region_stats(
    mask: NDArray[Any], min_area: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stats (x, y, w, h, area) and centroids of the 8-connected regions of a sparse mask.

    The same rows as ``cv2.connectedComponentsWithStats`` gives (ordered by each region's first
    pixel in raster order) for the regions whose bounding box holds at least ``min_area`` pixels (the others cannot
    pass the area gate): outer borders from ``cv2.findContours`` (several times cheaper on a
    mostly empty mask than labelling it) give each region's box, and labelling only that box
    gives its exact area and centroid.
    """
    contours, hier = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    rows: list[tuple[int, int, list[float], list[float]]] = []
    if hier is None:
        return np.empty((0, 5)), np.empty((0, 2))
    for c, hrow in zip(contours, hier[0], strict=True):
        if hrow[3] != -1:  # a hole's border
            continue
        x, y, w, h = cv2.boundingRect(c)
        if w * h < min_area:
            continue
        x0, y0 = int(c[0, 0, 0]), int(c[0, 0, 1])  # topmost, then leftmost pixel of the region
        crop = mask[y : y + h, x : x + w]
        _n, lab, st, ce = cv2.connectedComponentsWithStats(crop, connectivity=8)
        k = int(lab[y0 - y, x0 - x])
        a = float(st[k, cv2.CC_STAT_AREA])
        rows.append((y0, x0, [x, y, w, h, a], [float(ce[k, 0]) + x, float(ce[k, 1]) + y]))
    rows.sort(key=lambda r: (r[0], r[1]))
    if not rows:
        return np.empty((0, 5)), np.empty((0, 2))
    return np.array([r[2] for r in rows], float), np.array([r[3] for r in rows], float)


def _dedupe(markers: list[Marker]) -> list[Marker]:
    markers = sorted(markers, key=lambda m: -m.score)
    out: list[Marker] = []
    for m in markers:
        if all(math.hypot(m.u - o.u, m.v - o.v) > 0.5 * max(m.radius_px, o.radius_px) for o in out):
            out.append(m)
    return out


def _split_regions(
    view: _View,
    cal: MarkerCalibration,
    p: DetectionParams,
    stats: NDArray[np.float64],
    s: int,
    r_lo: float,
) -> _Candidates:
    us: list[float] = []
    vs: list[float] = []
    rs: list[float] = []
    pad = 2 * s + 2
    for x, y, w, h, _a in stats:
        x0 = max(0, int(x * s) - pad)
        y0 = max(0, int(y * s) - pad)
        x1 = min(view.width, int((x + w) * s) + pad)
        y1 = min(view.height, int((y + h) * s) + pad)
        m: NDArray[Any] = _view_mask(view, cal, (x0, y0, x1, y1))
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        m = _fill_holes(m)
        dt = cv2.distanceTransform(m, cv2.DIST_L2, 5)
        k = max(3, round(0.8 * r_lo) * 2 + 1)
        peaks = (dt >= max(1.5, 0.6 * r_lo)) & (
            dt >= cv2.dilate(dt, np.ones((k, k), np.uint8)) - 1e-3
        )
        _n, _lab, _st, pc = cv2.connectedComponentsWithStats(peaks.astype(np.uint8), connectivity=8)
        found: list[tuple[float, float, float]] = []
        for j in np.argsort([-dt[round(c[1]), round(c[0])] for c in pc[1:]]):
            cx, cy = pc[1 + j]
            # A window without a background pixel (a frame-filling patch of marker colour) has
            # a distance transform of ~1e38 everywhere; no marker is larger than the largest.
            rr = min(float(dt[round(cy), round(cx)]), p.max_radius_px)
            if all(math.hypot(cx - fx, cy - fy) > 0.8 * max(rr, fr) for fx, fy, fr in found):
                found.append((float(cx), float(cy), rr))
        for cx, cy, rr in found:
            us.append(cx + x0)
            vs.append(cy + y0)
            rs.append(rr)
    return _Candidates(u=np.asarray(us, float), v=np.asarray(vs, float), r=np.asarray(rs, float))


def _fill_holes(mask: NDArray[Any]) -> NDArray[Any]:
    h, w = mask.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    flood[1:-1, 1:-1] = mask
    ff_mask = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(flood, ff_mask, (0, 0), 255)
    holes = flood[1:-1, 1:-1] == 0
    out = mask.copy()
    out[holes] = 255
    return out


def _edge_points(
    view: _View,
    cal: MarkerCalibration,
    p: DetectionParams,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    s_lo: NDArray[np.float64],
    s_hi: NDArray[np.float64],
    n_samples: int,
    adaptive: bool = False,
    n_rays: int | None = None,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
    NDArray[np.bool_],
    NDArray[np.float64],
]:
    """Sub-pixel edge radius along n_rays rays of every candidate (all candidates at once).

    The ball edge is found on the marker-chroma profile (the outermost strong falling step, so
    a specular highlight inside the ball is skipped); with ``adaptive`` it is then located on a
    per-ray projection that favours luma. The position is the centroid of the falling gradient
    around the step. Returns edge x, y (n, R), valid (n, R), in-image (n, R), contrast (n, R).
    """
    n_rays = p.n_rays if n_rays is None else n_rays
    theta = np.arange(n_rays) * (2.0 * math.pi / n_rays)
    return _kernels.edge_points(  # type: ignore[no-any-return]
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        _f64(cu),
        _f64(cv),
        _f64(s_lo),
        _f64(s_hi),
        np.linspace(0.0, 1.0, n_samples),
        np.cos(theta),
        np.sin(theta),
        cal.chroma_direction.astype(np.float32),
        bool(adaptive),
        float(p.min_edge_contrast),
        float(_CHROMA_WEIGHT**2),
        float(_CENTROID_HALF_PX),
        float(_CENTROID_FLOOR),
    )


_FIT2_ITER = 2  # trimmed start + one MAD pass; more changed nothing on the benchmark
_FIT2_GN = 1
_SPLIT_ASPECT = 0.75
_SPLIT_FILL = 0.68
_PASS1_RAYS = 32  # coarse edge search; fewer rays place the fine band worse (measured)
_PASS1_SAMPLES = 28
_PASS2_SAMPLES = 32  # fine band of +-max(2.5 px, r/4)
_MOMENT_MAX_SHIFT = 0.8  # px from the edge fit: farther moments need a confirming second pass
_MOMENT_FAR = 1.5  # times max(1 px, r / 10): farther still is not this ball's moment
_MOMENT_AGREE = 0.3  # px between the two passes
_RIM_EXTRAPOLATION = 0.75  # B-band brightness step (inner to outer half) carried to the rim
_RIM_SHADE_MIN = 0.7
_CORE_IN = 2.0  # pixels farther inside than r - 2 count 1
_RING_OUT = 3.5  # pixels farther out than r + 3.5 count 0 (chroma blur + JPEG spread)
_B_BAND = 2.0
_G_BAND = 2.5
_N_SECTORS = 8
# the coverage-moment kernel's ring settings, in its argument order
_MOMENT_RING = (
    _CORE_IN,
    _RING_OUT,
    _B_BAND,
    _G_BAND,
    _N_SECTORS,
    _RIM_EXTRAPOLATION,
    _RIM_SHADE_MIN,
)


def _moment_refine(
    view: _View,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    r: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Centre and radius from the first moment of the ball's coverage, all balls at once.

    In each of 8 sectors around the ball the local ground colour G (just outside the edge) and
    ball colour B (just inside) are measured; a pixel p of the edge ring is written as
    ``a * s * B + c * G`` and counts ``alpha = a / (a + c)``, which a shadow or penumbra dimming the
    pixel as a whole leaves unchanged. Pixels well inside count 1. Coverage mass survives blur
    and JPEG chroma subsampling, which move edges but conserve mass, so the first moment is a
    better centre than an edge fit (which shading and the ball's own cast shadow bias towards
    the lit side). A sphere darkens towards its rim, most on the side away from the light, so B
    is dimmed for the edge pixels by the band's own radial brightness trend carried on (at most
    to 70 %). A moment far from the edge fit (a biased edge) is recomputed in the window it
    places and the second one taken when both agree. Balls with a marker-coloured neighbour in the
    ground ring (touching balls) or cut by the border are left to the edge fit (``ok`` False).
    """
    mu, mv, mr, ok = _moment_once(view, cu, cv, r)
    tol = _MOMENT_FAR * np.maximum(1.0, 0.1 * r)
    shift = np.hypot(mu - cu, mv - cv)
    near = ok & (shift < _MOMENT_MAX_SHIFT) & (np.abs(mr - r) < _MOMENT_MAX_SHIFT + 0.2)
    usable = ok & (shift < tol) & (np.abs(mr - r) < tol)
    far = np.nonzero(usable & ~near)[0]
    if far.size:
        # Recentred on the first moment; where both agree the second (better-placed) one.
        u2, v2, r2, ok2 = _moment_once(view, mu[far], mv[far], mr[far])
        agree = (
            ok2
            & (np.hypot(u2 - mu[far], v2 - mv[far]) < _MOMENT_AGREE)
            & (np.abs(r2 - mr[far]) < _MOMENT_AGREE)
        )
        mu[far] = np.where(agree, u2, mu[far])
        mv[far] = np.where(agree, v2, mv[far])
        mr[far] = np.where(agree, r2, mr[far])
    return mu, mv, mr, usable


def _moment_once(
    view: _View,
    cu: NDArray[np.float64],
    cv: NDArray[np.float64],
    r: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    return _kernels.moment_refine(  # type: ignore[no-any-return]
        view.array,
        np.asarray(view.rgb_index, np.intp),
        float(view.scale),
        _f64(cu),
        _f64(cv),
        _f64(r),
        *_MOMENT_RING,
    )


def _edge_circularity(
    ex: NDArray[np.float64],
    ey: NDArray[np.float64],
    valid: NDArray[np.bool_],
    fu: NDArray[np.float64],
    fv: NDArray[np.float64],
) -> NDArray[np.float64]:
    """10th / 90th percentile of the valid edge radii about (fu, fv): 1 circle, 0.71 square."""
    return _kernels.edge_circularity(  # type: ignore[no-any-return]
        _f64(ex),
        _f64(ey),
        np.ascontiguousarray(valid, dtype=np.bool_),
        _f64(fu),
        _f64(fv),
    )


# Edge noise of small balls (JPEG 4:2:0 chroma, ground texture: ~0.4 px rms at r = 5 in the
# simulator's video frames) widens the p10..p90 radius spread by ~1 px whatever the radius:
# the roundness floor is lowered by up to _CIRC_SLACK and the rms ceiling raised by up to
# _RMS_SLACK_PX below _CIRC_SLACK_R px, fading as r^-6 above (squares of r ~ 10 must still fail).
_CIRC_SLACK = 0.22
_RMS_SLACK_PX = 0.3
_CIRC_SLACK_R = 6.0
# Small squares (r ~ 8 px) pass the p10/p90 test once blur rounds their corners, but keep a
# 4th radius harmonic of ~0.09 r (0.72-0.76 px); balls on the benchmark frames reach 0.06 r
# (0.49 px at r = 8) from JPEG and texture, and balls of r < 6 in simulator frames more: the
# ceiling is 0.07 r plus up to _SQUARE_A4_PX with the same small-ball fade as the slacks below.
_SQUARE_A4_PX = 0.6
_SQUARE_A4_REL = 0.07
_F_MIN_DIAG = 0.45  # shortest focal length / image diagonal considered (~96 deg diagonal FOV)
_ELONG_SLACK = 0.01


def _roundness(
    ex: NDArray[np.float64],
    ey: NDArray[np.float64],
    valid: NDArray[np.bool_],
    fu: NDArray[np.float64],
    fv: NDArray[np.float64],
    fr: NDArray[np.float64],
    width: int,
    height: int,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.int64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]:
    """Roundness of each edge with the stretch perspective gives a sphere's image removed.

    The edge radius about (fu, fv) is fitted robustly (two 3-MAD passes) by
    ``r0 + a cos 2(t - psi)``: ``psi`` is the direction from the image centre (perspective
    stretches a sphere's image along it) and ``0 <= a <= r0 * e_max`` with ``e_max`` the stretch
    a lens of up to ~96 deg diagonal field of view gives there. Returns per candidate the rms
    of the inlier residuals, the inlier count, the circularity (max of the p10/p90 radius ratio
    of the raw edge and of ``fr + residual``), the fitted ``a / r0`` and the amplitude (px) of
    the edge radius' 4th harmonic (a square's corners; fitted with the 2nd and 3rd).
    """
    return _kernels.roundness(  # type: ignore[no-any-return]
        _f64(ex),
        _f64(ey),
        np.ascontiguousarray(valid, dtype=np.bool_),
        _f64(fu),
        _f64(fv),
        _f64(fr),
        int(width),
        int(height),
        _F_MIN_DIAG,
        _ELONG_SLACK,
    )


def _refine(
    view: _View, cal: MarkerCalibration, p: DetectionParams, c: _Candidates
) -> tuple[list[Marker], list[int]]:
    """Two passes of ray edges + robust circle fit for all candidates; strict acceptance tests.

    Returns the accepted markers and the indices of candidates that failed.
    """
    n = c.u.size
    if n == 0:
        return [], []
    cu, cv, r0 = c.u.copy(), c.v.copy(), np.maximum(c.r, 1.0)
    # Pass 1: wide search from the coarse estimate.
    s_lo = np.maximum(0.3 * r0, 0.5)
    s_hi = 1.8 * r0 + 3.0
    ex, ey, valid, inside, _ = _edge_points(
        view, cal, p, cu, cv, s_lo, s_hi, _PASS1_SAMPLES, n_rays=_PASS1_RAYS
    )
    fu, fv, fr, _inl, rms1 = _robust_fit_batch(ex, ey, valid, iterations=2, gn_steps=1)
    ok1 = (valid.sum(axis=1) >= 8) & np.isfinite(fu) & np.isfinite(fr) & (fr > 0.5)
    # Cheap loose rejection before the fine pass: squares, blobs and far-off sizes.
    circ1 = _edge_circularity(ex, ey, valid, fu, fv)
    alive = ok1 & (circ1 >= 0.62) & (rms1 <= 0.15 * fr + 0.6)
    alive &= (fr >= 0.6 * p.min_radius_px) & (fr <= 1.4 * p.max_radius_px + 2.0)
    keep_idx = np.nonzero(alive)[0]
    if keep_idx.size == 0:
        return [], list(range(n))
    cu, cv, r0, fu, fv, fr = (
        cu[keep_idx],
        cv[keep_idx],
        r0[keep_idx],
        fu[keep_idx],
        fv[keep_idx],
        fr[keep_idx],
    )
    ok1 = ok1[keep_idx]
    n = keep_idx.size
    # Pass 2: rays from the fitted centre, narrow band around the fitted radius.
    cu = np.where(ok1, fu, cu)
    cv = np.where(ok1, fv, cv)
    rr = np.where(ok1, fr, r0)
    band = np.maximum(2.5, 0.25 * rr)
    s_lo = np.maximum(rr - band, 0.3 * rr)
    s_hi = rr + band
    ex, ey, valid, inside, _contrast = _edge_points(
        view, cal, p, cu, cv, s_lo, s_hi, _PASS2_SAMPLES, adaptive=True
    )
    fu, fv, fr, inl, rms = _robust_fit_batch(
        ex, ey, valid, iterations=_FIT2_ITER, gn_steps=_FIT2_GN
    )
    n_rays = p.n_rays
    n_inside = inside.sum(axis=1)
    n_valid = valid.sum(axis=1)
    n_inl = inl.sum(axis=1)
    h_img, w_img = view.height, view.width
    partial = (fu - fr < 0.5) | (fv - fr < 0.5) | (fu + fr > w_img - 1.5) | (fv + fr > h_img - 1.5)
    # A sphere off the optical axis images as an ellipse elongated towards the image centre
    # (axis ratio 1/cos of the off-axis angle: ~1.1 at the edge of a 640x480 Phantom 4 frame,
    # ~1.25 in its corners). Judge roundness and fit quality after removing that second harmonic
    # of the edge radius; squares (4th harmonic) and elongated blobs (large 2nd) still fail.
    rms_h, n_inl_h, circ, elong, a4 = _roundness(ex, ey, valid, fu, fv, fr, w_img, h_img)
    rms = np.minimum(rms, rms_h)
    n_inl = np.maximum(n_inl, n_inl_h)
    small = np.minimum(1.0, (_CIRC_SLACK_R / np.maximum(fr, 1.0)) ** 6)  # 1 below 6 px, then r^-6
    rms_ceiling = p.max_fit_rms_px + 0.02 * fr + _RMS_SLACK_PX * small
    circ_floor = p.min_circularity - _CIRC_SLACK * small
    if p.radius_limits is not None:
        # The p10/p90 edge-radius ratio of a true circle whose edge points scatter by the fit's
        # rms is ~(r - 1.28 rms) / (r + 1.28 rms): a noisy video frame's 8 px ball (rms ~0.7 px)
        # reads ~0.8 however round it is, and was dropped (orange balls on dry grass, 640x480:
        # recall 0.88). A candidate the size the geometry predicts for its row is allowed that
        # scatter (same-coloured blobs of any size are not: they read 0.78-0.83 too); squares
        # still fail the rms ceiling and the 4th harmonic.
        noise = 1.28 * np.minimum(rms, rms_ceiling)
        noisy = p.min_circularity * (fr - noise) / np.maximum(fr + noise, 1e-9)
        # never below the floor of the smallest balls (far blobs of 3-4 px read ~0.62)
        noisy = np.maximum(noisy, p.min_circularity - _CIRC_SLACK)
        sized = p.radius_limits.sized_as_ball(fv, fr)
        circ_floor = np.where(sized, np.minimum(circ_floor, noisy), circ_floor)
    visible = n_inside / n_rays
    inlier_frac = n_inl / np.maximum(n_valid, 1)
    valid_frac = n_valid / np.maximum(n_inside, 1)
    accept = (
        ok1
        & np.isfinite(fu)
        & (n_inl >= 8)
        & (visible >= p.min_visible_fraction)
        & (valid_frac >= 0.7)
        & (inlier_frac >= p.min_inlier_fraction)
        & (rms <= rms_ceiling)
        & (circ >= circ_floor)
        & (a4 <= _SQUARE_A4_REL * fr + _SQUARE_A4_PX * small)
        & _radius_ok(p, fv, fr)
        & (np.hypot(fu - cu, fv - cv) <= 0.5 * rr + 1.0)
    )
    if not p.include_partial:
        accept &= ~partial
    # Final centre and radius of whole balls from the first moment of an unmixed coverage map.
    fu, fv, fr = fu.copy(), fv.copy(), fr.copy()
    todo = np.nonzero(accept & ~partial)[0]
    if todo.size:
        mu, mv, mr, ok = _moment_refine(view, fu[todo], fv[todo], fr[todo])
        fu[todo] = np.where(ok, mu, fu[todo])
        fv[todo] = np.where(ok, mv, fv[todo])
        fr[todo] = np.where(ok, mr, fr[todo])
    # The image of a sphere is an ellipse whose centre lies farther from the principal point
    # (taken as the image centre) than the projected ball centre, by ~(a^2 - b^2) / rho for
    # semi-axes a, b at distance rho: 4 r a2 / rho with the radial 2nd harmonic a2 = elong * r.
    cx0, cy0 = 0.5 * (w_img - 1), 0.5 * (h_img - 1)
    rho = np.hypot(fu - cx0, fv - cy0)
    shift = np.where(rho > 1.0, 4.0 * fr * fr * elong / np.maximum(rho, 1.0), 0.0)
    shift = np.minimum(shift, 0.1 * fr)
    fu = fu - shift * (fu - cx0) / np.maximum(rho, 1.0)
    fv = fv - shift * (fv - cy0) / np.maximum(rho, 1.0)
    score = (
        np.clip(inlier_frac, 0, 1)
        * np.clip((circ - 0.7) / 0.3, 0, 1)
        * np.clip(1.0 - rms / (1.0 + 0.05 * fr), 0, 1)
        * np.where(partial, 0.7, 1.0)
    )
    markers = [
        Marker(
            u=float(fu[i]),
            v=float(fv[i]),
            radius_px=float(fr[i]),
            area_px=float(math.pi * fr[i] ** 2),
            circularity=float(circ[i]),
            score=float(score[i]),
            partial=bool(partial[i]),
        )
        for i in np.nonzero(accept)[0]
    ]
    return _dedupe(markers), [int(i) for i in np.nonzero(~accept)[0]]

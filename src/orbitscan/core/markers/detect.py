"""Find the ball markers in an image: :func:`detect_markers`, with a choice of detector."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from numpy.typing import ArrayLike

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.default import detect_default
from orbitscan.core.markers.paper import detect_paper
from orbitscan.core.markers.params import DetectionParams, ReferenceSizing
from orbitscan.core.markers.results import Marker
from orbitscan.core.markers.view import ChannelOrder, ImageView, as_view

Method = Literal["default", "paper"]
# Every detector takes the image view, the calibration and the parameters, and returns its
# markers in any order.
_DETECTORS: dict[str, Callable[[ImageView, MarkerCalibration, DetectionParams], list[Marker]]] = {
    "default": detect_default,
    "paper": detect_paper,
}


def detect_markers(
    image: ArrayLike,
    calibration: MarkerCalibration,
    *,
    method: Method = "default",
    params: DetectionParams | None = None,
    channel_order: ChannelOrder = "rgb",
) -> tuple[Marker, ...]:
    """Find the ball markers in an image.

    Parameters
    ----------
    image : (H, W, 3) RGB uint8 array (also RGBA, uint16, or BGR with ``channel_order="bgr"``).
    calibration : colour calibration from :func:`calibrate_markers` (or a file, read by
        :func:`orbitscan.io.calibration.load_calibration`).
    method : ``"default"`` (coarse-to-fine, sub-pixel) or ``"paper"`` (seed paper section 3.2).
    params : size limits and thresholds.

    Returns
    -------
    tuple of :class:`Marker`, sorted by ``v`` then ``u``; empty when there are none.

    Examples
    --------
    >>> import cv2, numpy as np
    >>> from orbitscan.core.markers import calibrate_markers
    >>> img = np.full((120, 160, 3), 90, np.uint8)
    >>> _ = cv2.circle(img, (80, 60), 12, (210, 30, 25), -1)
    >>> cal = calibrate_markers(img)
    >>> [(round(m.u), round(m.v), round(m.radius_px)) for m in detect_markers(img, cal)]
    [(80, 60, 12)]
    """
    if not isinstance(calibration, MarkerCalibration):
        raise ValueError("calibration must be a MarkerCalibration")
    p = params if params is not None else DetectionParams()
    view = as_view(image, channel_order)
    if not isinstance(method, str) or method not in _DETECTORS:
        names = " or ".join(repr(name) for name in _DETECTORS)
        raise ValueError(f"method must be {names}, got {method!r}")
    markers = _DETECTORS[method](view, calibration, p)
    return tuple(sorted(markers, key=lambda m: (m.v, m.u)))


def params_for_image(
    calibration: MarkerCalibration,
    width_px: int,
    *,
    sizing: ReferenceSizing | None = None,
    min_radius_px: float | None = None,
    max_radius_px: float | None = None,
) -> DetectionParams:
    """Detection parameters for a frame ``width_px`` wide, sized from the calibration.

    The size limits follow from the reference ball's radius the calibration recorded
    (:class:`ReferenceSizing`); a calibration without it (an older file) keeps the fixed
    defaults of :class:`DetectionParams`. ``min_radius_px``/``max_radius_px`` override either.

    >>> cal = MarkerCalibration(mean_rgb=(200.0, 30.0, 30.0), std_rgb=(1.0, 1.0, 1.0),
    ...     ball_radius_px=20.0, image_width_px=4000, image_height_px=3000)
    >>> p = params_for_image(cal, 1920)
    >>> round(p.min_radius_px, 2), round(p.max_radius_px, 2)
    (4.8, 19.2)
    """
    base = DetectionParams()
    lo, hi = base.min_radius_px, base.max_radius_px
    if calibration.ball_radius_px > 0:
        s = sizing if sizing is not None else ReferenceSizing()
        lo, hi = s.limits_px(calibration.ball_radius_px, calibration.image_width_px, width_px)
    lo = lo if min_radius_px is None else min_radius_px
    hi = hi if max_radius_px is None else max_radius_px
    return DetectionParams(
        min_radius_px=lo, max_radius_px=hi if max_radius_px is not None else max(hi, lo)
    )

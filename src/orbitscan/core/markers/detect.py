"""Find the ball markers in an image: :func:`detect_markers`, with a choice of detector."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from numpy.typing import ArrayLike

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.default import detect_default
from orbitscan.core.markers.paper import detect_paper
from orbitscan.core.markers.params import DetectionParams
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

"""The seed paper's image-plane measures (Mentasti & Pedersini 2019, §3.3-3.4) on the near
segment: the two markers either side of the vertical mid-line whose segment crosses it lowest.

- :func:`estimate_alpha`: the slope of that segment (the paper's attitude measure); ``alpha > 0``
  means the line rises from left to right and the drone must rotate counter-clockwise.
- :func:`estimate_yt`: the image row where that segment crosses the mid-line.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.guidance.geometry import as_marker_uv
from orbitscan.core.guidance.results import AlphaEstimate, EstimationFailure, YtEstimate

__all__ = ["estimate_alpha", "estimate_yt", "yaw_correction"]

_EPS: Final = 1e-9


def _near_pair(uv: NDArray[np.float64], cx: float) -> tuple[int, int] | EstimationFailure:
    """The left/right pair whose segment crosses u = cx lowest in the image (the near edge)."""
    left = np.flatnonzero(uv[:, 0] < cx)
    right = np.flatnonzero(uv[:, 0] >= cx)
    if len(uv) < 2:
        return EstimationFailure(reason=f"{len(uv)} marker(s) visible, need at least 2")
    if len(left) == 0 or len(right) == 0:
        side = "left" if len(left) == 0 else "right"
        return EstimationFailure(reason=f"no marker on the {side} of the mid-line")
    best: tuple[int, int] | None = None
    best_v = -math.inf
    for i in left:
        for j in right:
            du = uv[j, 0] - uv[i, 0]
            if du < _EPS:
                continue
            v = uv[i, 1] + (cx - uv[i, 0]) * (uv[j, 1] - uv[i, 1]) / du
            if v > best_v:
                best_v, best = v, (int(i), int(j))
    if best is None:
        return EstimationFailure(reason="markers on both sides coincide with the mid-line")
    return best


def estimate_alpha(
    markers_uv: ArrayLike, intrinsics: CameraIntrinsics
) -> AlphaEstimate | EstimationFailure:
    """The paper's alpha (§3.3): slope of the near segment crossing the vertical mid-line.

    Parameters
    ----------
    markers_uv : (N, 2) array, pixels
        Marker centres (u right, v down).
    intrinsics : CameraIntrinsics
        Gives the mid-line ``u = cx``.

    Returns
    -------
    AlphaEstimate or EstimationFailure
        ``alpha`` in radians, positive when the segment rises from left to right (rotate
        counter-clockwise), negative when it falls.

    Examples
    --------
    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(fx=500, fy=500, cx=319.5, cy=239.5, width_px=640, height_px=480)
    >>> est = estimate_alpha([[100, 400], [500, 360]], k)  # rises to the right
    >>> round(math.degrees(est.alpha), 2)
    5.71
    >>> bool(estimate_alpha([[100, 400]], k))
    False
    """
    uv = as_marker_uv(markers_uv)
    pair = _near_pair(uv, intrinsics.cx)
    if isinstance(pair, EstimationFailure):
        return pair
    i, j = pair
    alpha = math.atan2(uv[i, 1] - uv[j, 1], uv[j, 0] - uv[i, 0])
    return AlphaEstimate(
        alpha=alpha,
        left_uv=(float(uv[i, 0]), float(uv[i, 1])),
        right_uv=(float(uv[j, 0]), float(uv[j, 1])),
    )


def estimate_yt(
    markers_uv: ArrayLike, intrinsics: CameraIntrinsics
) -> YtEstimate | EstimationFailure:
    """The paper's y_T (§3.4): row where the near segment crosses the vertical mid-line.

    Rows grow downwards (OpenCV), so a larger ``y_t`` means the trajectory is nearer.

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(fx=500, fy=500, cx=319.5, cy=239.5, width_px=640, height_px=480)
    >>> estimate_yt([[119.5, 400], [519.5, 360]], k).y_t
    380.0
    """
    uv = as_marker_uv(markers_uv)
    pair = _near_pair(uv, intrinsics.cx)
    if isinstance(pair, EstimationFailure):
        return pair
    i, j = pair
    t = (intrinsics.cx - uv[i, 0]) / (uv[j, 0] - uv[i, 0])
    y_t = float(uv[i, 1] + t * (uv[j, 1] - uv[i, 1]))
    return YtEstimate(
        y_t=y_t,
        left_uv=(float(uv[i, 0]), float(uv[i, 1])),
        right_uv=(float(uv[j, 0]), float(uv[j, 1])),
    )


def yaw_correction(alpha: float, *, alpha_min: float, k_p: float) -> float:
    """The paper's law (2): psi = k_P * alpha when |alpha| > alpha_min, else 0 (rad, CCW > 0).

    >>> round(yaw_correction(math.radians(5), alpha_min=math.radians(2), k_p=0.8), 4)
    0.0698
    >>> yaw_correction(math.radians(1), alpha_min=math.radians(2), k_p=0.8)
    0.0
    """
    return k_p * alpha if abs(alpha) > alpha_min else 0.0

"""Where the drone stands relative to the marker trajectory: alpha, y_T and metric estimates.

Three estimators of the seed paper's navigation quantities (Mentasti & Pedersini 2019, §3.3-3.4),
each returning a falsy :class:`EstimationFailure` with the reason when it cannot answer:

- ``segment``: the paper's alpha and y_T on the near segment of the image
  (:func:`estimate_alpha`, :func:`estimate_yt`, the law :func:`yaw_correction`);
- ``trajectory``: the metric estimate, a local circle through the markers cast onto the ground
  (:func:`estimate_trajectory`, tuned by :class:`GuidanceParams`);
- ``tangent``: alpha and y_T read on that smooth trajectory, and the view's gains.

``geometry`` holds the view (:class:`ViewGeometry`) and the ground projection, ``circle`` the
circle fit, ``results`` the estimate types. The modules import each other directly; this package
re-exports their public names for outside importers.
"""

from orbitscan.core.guidance.circle import fit_circle
from orbitscan.core.guidance.geometry import ViewGeometry, ground_points
from orbitscan.core.guidance.results import (
    AlphaEstimate,
    EstimationFailure,
    TrajectoryEstimate,
    YtEstimate,
)
from orbitscan.core.guidance.segment import estimate_alpha, estimate_yt, yaw_correction
from orbitscan.core.guidance.tangent import (
    alpha_gain,
    distance_gain_m_per_px,
    tangent_alpha,
    tangent_yt,
)
from orbitscan.core.guidance.trajectory import GuidanceParams, estimate_trajectory

__all__ = [
    "AlphaEstimate",
    "EstimationFailure",
    "GuidanceParams",
    "TrajectoryEstimate",
    "ViewGeometry",
    "YtEstimate",
    "alpha_gain",
    "distance_gain_m_per_px",
    "estimate_alpha",
    "estimate_trajectory",
    "estimate_yt",
    "fit_circle",
    "ground_points",
    "tangent_alpha",
    "tangent_yt",
    "yaw_correction",
]

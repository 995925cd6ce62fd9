"""What the guidance estimators return: the estimates and the falsy failure with its reason."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["AlphaEstimate", "EstimationFailure", "TrajectoryEstimate", "YtEstimate"]


@dataclass(frozen=True, kw_only=True, slots=True)
class EstimationFailure:
    """An estimate that could not be made; falsy, carries the reason."""

    reason: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True, kw_only=True, slots=True)
class AlphaEstimate:
    """The paper's attitude measure from the near segment (rad; > 0: rotate counter-clockwise)."""

    alpha: float
    left_uv: tuple[float, float]
    right_uv: tuple[float, float]

    def __bool__(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True, slots=True)
class YtEstimate:
    """Row (px, v down) where the near segment crosses the vertical mid-line."""

    y_t: float
    left_uv: tuple[float, float]
    right_uv: tuple[float, float]

    def __bool__(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True, slots=True)
class TrajectoryEstimate:
    """Metric pose of the camera relative to the marker trajectory.

    ``heading_error`` (rad) is the rotation, counter-clockwise positive, that turns the camera
    axis onto the inward normal of the trajectory where the axis crosses it (same sign as the
    paper's alpha). ``distance_m`` is the horizontal distance along the axis to that crossing;
    ``distance_error_m = distance_m - target`` when a target was given (NaN otherwise).
    ``curvature_per_m`` is 1/R of the trajectory there (> 0 when it bends away from the camera
    around the object; 0 for the two-marker chord model).
    """

    heading_error: float
    distance_m: float
    distance_error_m: float
    heading_sigma: float
    distance_sigma_m: float
    curvature_per_m: float
    n_used: int
    model: str  # "circle" or "chord"
    rejected: tuple[int, ...] = ()
    residual_m: float = 0.0
    points_in_heading: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 2)))

    def __bool__(self) -> bool:
        return True

    @property
    def path_radius_m(self) -> float:
        """Radius of the camera's path around the trajectory's local centre (m): 1 / curvature
        plus the distance, the centre's distance ahead along the axis; inf for the chord."""
        curvature = self.curvature_per_m
        return (1.0 / curvature if curvature > 0 else math.inf) + self.distance_m

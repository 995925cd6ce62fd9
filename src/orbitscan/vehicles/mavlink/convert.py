"""NED/FRD (MAVLink) <-> ENU/FLU (orbitscan), and the finite-field check of telemetry samples."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["body_frd_from_flu", "enu_from_ned", "finite_fields"]

_NED = ("north_m", "east_m", "down_m")
_NEEDS_FINITE = {  # per stream, the fields telemetry() reads
    "pv": tuple(f"position.{f}" for f in _NED) + tuple(f"velocity.{f}_s" for f in _NED),
    "attitude": ("roll_deg", "pitch_deg", "yaw_deg"),
    "battery": ("remaining_percent",),
}


def finite_fields(name: str, value: Any) -> bool:
    """False when a field that telemetry() reads from stream ``name`` is NaN, inf or missing."""
    for path in _NEEDS_FINITE.get(name, ()):
        x: Any = value
        for part in path.split("."):
            x = getattr(x, part, None)
        if not isinstance(x, (int, float)) or not math.isfinite(x):
            return False
    return True


def enu_from_ned(north: float, east: float, down: float) -> np.ndarray:
    """A NED vector as ENU.

    >>> enu_from_ned(1.0, 2.0, 3.0).tolist()
    [2.0, 1.0, -3.0]
    """
    return np.array([east, north, -down], dtype=float)


def body_frd_from_flu(
    forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
) -> tuple[float, float, float, float]:
    """FLU velocities and CCW yaw rate -> (forward, right, down m/s, clockwise yaw rate deg/s).

    >>> body_frd_from_flu(1.0, 0.5, 0.2, math.radians(10.0))
    (1.0, -0.5, -0.2, -10.0)
    """
    return (
        float(forward_m_s),
        -float(left_m_s),
        -float(up_m_s),
        round(-math.degrees(yaw_rate_rad_s), 9),
    )

"""The camera's height above the ground, from the vehicle's reported height."""

from __future__ import annotations

from typing import Any

from orbitscan.core.telemetry import Telemetry

__all__ = ["camera_height_landed_m", "camera_height_m"]


def camera_height_landed_m(vehicle: Any) -> float:
    """The camera centre's height above the ground with the drone standing on it (m), as the
    vehicle reports it (the simulator's airframe); 0 when it does not (over MAVLink the
    reported height is the autopilot's above home, and the camera's offset is not known)."""
    h = getattr(vehicle, "camera_height_landed_m", 0.0)
    return float(h) if isinstance(h, int | float) else 0.0


def camera_height_m(tel: Telemetry, landed_m: float) -> float:
    """The camera's height above the ground (m): the reported height (the airframe's above its
    take-off datum) plus ``landed_m``, the camera's when landed. The cast of the balls to the
    ground is made from it: 3 cm short in the simulator made every distance 0.8 % short."""
    return float(tel.height_agl_m) + landed_m

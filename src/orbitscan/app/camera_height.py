"""The camera's height above the ground, from the vehicle's reported height."""

from __future__ import annotations

from typing import Any

from orbitscan.core.telemetry import Telemetry

__all__ = [
    "camera_height_known",
    "camera_height_landed_m",
    "camera_height_m",
    "flight_camera_height_m",
]


def camera_height_landed_m(vehicle: Any, configured: float | None = None) -> float:
    """The camera centre's height above the ground with the drone standing on it (m): the
    configured figure (fly config ``camera_height_landed``), else the vehicle's own (the
    simulator's airframe), else 0 (over MAVLink the reported height is the autopilot's above
    home, and the camera's offset is the airframe's: measure it and configure it)."""
    if configured is not None:
        return float(configured)
    h = getattr(vehicle, "camera_height_landed_m", 0.0)
    return float(h) if isinstance(h, int | float) else 0.0


def camera_height_known(vehicle: Any, configured: float | None = None) -> bool:
    """Whether the camera's height when landed is configured or reported by the vehicle."""
    return configured is not None or isinstance(
        getattr(vehicle, "camera_height_landed_m", None), int | float
    )


def camera_height_m(tel: Telemetry, landed_m: float) -> float:
    """The camera's height above the ground (m): the reported height (the airframe's above its
    take-off datum) plus ``landed_m``, the camera's when landed. The cast of the balls to the
    ground is made from it: 3 cm short in the simulator made every distance 0.8 % short."""
    return float(tel.height_agl_m) + landed_m


def flight_camera_height_m(rec: Any, tel: Telemetry) -> float:
    """:func:`camera_height_m` for flight ``rec`` (an app FlightRecord): its vehicle's figure
    when landed, or its config's."""
    return camera_height_m(tel, camera_height_landed_m(rec.vehicle, rec.cfg.camera_height_landed_m))

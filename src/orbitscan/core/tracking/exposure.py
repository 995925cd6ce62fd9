"""Shutter priority for a moving subject: the exposure time from the target's image speed.

A photographer who pans with a moving car still picks the shutter for the car's speed: the pan
takes out most of the image motion, never all of it. The speed the shutter is chosen for is the
residual the camera's own motion leaves (body yaw rate, gimbal rates, translation, from the
filter and telemetry) plus a fraction of the speed a still camera would see (what the pan does
not take out: the gimbal's jitter, the body's shake, the estimate's error). The time is the
blur budget over that speed, never longer than the camera's usual shutter, never shorter than
the camera's fastest one or than daylight allows.

Daylight: f/2.8 (the Phantom 4's fixed aperture) in bright overcast or hazy sun (EV 13 at ISO
100) gives a correct exposure at N^2 / 2^EV = 1/1045 s at ISO 100, 1/4180 s at ISO 400: the
default limit is 1/4180 s, no more than ISO 400 (the Phantom 4's 1/1.3-inch sensor stays clean
there). In full sun (EV 15) the limit could be four times shorter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ShutterParams", "daylight_shortest_s", "shutter_for_motion"]


def daylight_shortest_s(ev100: float, f_number: float, max_iso: float) -> float:
    """The shortest exposure (s) that exposes a scene of brightness ``ev100`` (exposure value
    at ISO 100) correctly at ``f_number`` with gain up to ``max_iso``.

    >>> round(1 / daylight_shortest_s(13.0, 2.8, 400.0))
    4180
    """
    return f_number**2 / (2.0**ev100 * max_iso / 100.0)


@dataclass(frozen=True, kw_only=True, slots=True)
class ShutterParams:
    """How the tracking run picks the stills' shutter."""

    blur_budget_px: float = 0.5  # the target's blur (px at full still resolution) aimed for
    # of the speed a camera held still would see, the part a pan leaves (jitter, shake)
    pan_residual_frac: float = 0.1
    daylight_ev100: float = 13.0  # bright overcast / hazy sun
    f_number: float = 2.8  # Phantom 4
    max_iso: float = 400.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.blur_budget_px) and 0 < self.blur_budget_px <= 10):
            raise ValueError(f"blur_budget_px must be in (0, 10] px, got {self.blur_budget_px}")
        if not 0 <= self.pan_residual_frac <= 1:
            raise ValueError(f"pan_residual_frac must be in [0, 1], got {self.pan_residual_frac}")
        if not 5 <= self.daylight_ev100 <= 17:
            raise ValueError(f"daylight_ev100 must be in [5, 17], got {self.daylight_ev100}")
        if not 0.95 <= self.f_number <= 32:
            raise ValueError(f"f_number must be in [0.95, 32], got {self.f_number}")
        if not 50 <= self.max_iso <= 12800:
            raise ValueError(f"max_iso must be in [50, 12800], got {self.max_iso}")

    @property
    def daylight_limit_s(self) -> float:
        return daylight_shortest_s(self.daylight_ev100, self.f_number, self.max_iso)


def shutter_for_motion(
    residual_px_s: float,
    unpanned_px_s: float,
    *,
    longest_s: float,
    fastest_s: float,
    params: ShutterParams | None = None,
) -> float:
    """The exposure time (s) for a target moving in the image.

    Parameters
    ----------
    residual_px_s
        The target's image speed the camera's own motion leaves (px/s, full still resolution).
    unpanned_px_s
        Its image speed seen from a camera that does not turn (px/s, full still resolution).
    longest_s, fastest_s
        The camera's usual shutter and its fastest (s).

    >>> shutter_for_motion(0.0, 1000.0, longest_s=1 / 500, fastest_s=1 / 8000)
    0.002
    >>> round(1 / shutter_for_motion(100.0, 3000.0, longest_s=1 / 500, fastest_s=1 / 8000))
    800
    >>> round(1 / shutter_for_motion(9e9, 0.0, longest_s=1 / 500, fastest_s=1 / 8000))
    4180
    """
    p = params or ShutterParams()
    speed = abs(residual_px_s) + p.pan_residual_frac * abs(unpanned_px_s)
    shortest = max(fastest_s, p.daylight_limit_s)
    if not math.isfinite(speed):
        return shortest
    if speed <= 0:
        return longest_s
    return min(longest_s, max(shortest, p.blur_budget_px / speed))

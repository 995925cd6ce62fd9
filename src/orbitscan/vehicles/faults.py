"""Faults the simulator can inject into a flight (for tests and benchmarks): what and when.

The kinds (``orbitscan fly --fault KIND@WHEN``, parsed by app/faults.py):

- ``blur-photo``: photo number ``photo`` (1-based, every capture of the vehicle counted) comes
  back motion-blurred;
- ``dark-photo``: that photo comes back under-exposed;
- ``battery``: the charge drops to ``battery_frac`` at vehicle time ``t_s``;
- ``markers-hidden``: the markers are not visible from ``t_s`` to ``until_s``;
- ``gust``: a gust over the wind limit blows from ``t_s``;
- ``kill``: the process exits at ``t_s`` as if killed (no clean-up);
- ``compass-bias``: the drone's compass reads ``bias_deg`` clockwise of its true heading, from
  take-off on, constant (the estimator's wandering bias stays on top of it);
- ``compass-drift``: the compass's bias runs clockwise by ``drift_deg_min`` degrees a minute from
  take-off on (a compass drifting near steel or as its sensor warms); the autopilot flies on it
  as a real one would.

Times are the vehicle's clock (s; 0 when the simulator is created, take-off follows at once).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

__all__ = ["FAULT_KINDS", "MAX_DRIFT_DEG_MIN", "Fault", "FaultKind", "FaultParams"]

FaultKind = Literal[
    "blur-photo",
    "dark-photo",
    "battery",
    "markers-hidden",
    "gust",
    "kill",
    "compass-bias",
    "compass-drift",
]
FAULT_KINDS: tuple[FaultKind, ...] = get_args(FaultKind)  # the kinds, in the Literal's order
MAX_DRIFT_DEG_MIN = 60.0  # compass-drift's bound (deg a minute)
_PHOTO_KINDS = ("blur-photo", "dark-photo")


@dataclass(frozen=True, kw_only=True, slots=True)
class Fault:
    """One fault: its kind and when it strikes (the fields its kind uses; see the module)."""

    kind: FaultKind
    photo: int | None = None  # blur-photo, dark-photo: the photo's number (1-based)
    t_s: float = 0.0  # battery, markers-hidden, gust, kill: vehicle time (s)
    until_s: float | None = None  # markers-hidden: end of the window (s)
    battery_frac: float | None = None  # battery: the charge it drops to (0-1)
    bias_deg: float | None = None  # compass-bias: the heading estimate's offset (deg)
    drift_deg_min: float | None = None  # compass-drift: its rate (deg a minute, clockwise)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(
                f"fault kind must be one of {', '.join(FAULT_KINDS)}, got {self.kind!r}"
            )
        if self.kind in _PHOTO_KINDS:
            if self.photo is None or not 1 <= self.photo <= 100_000:
                raise ValueError(f"{self.kind}: photo must be a number from 1 to 100000")
        elif not (math.isfinite(self.t_s) and 0 <= self.t_s <= 86_400):
            raise ValueError(f"{self.kind}: t_s must be in [0, 86400] s, got {self.t_s}")
        if self.kind == "battery" and not (
            self.battery_frac is not None and 0 <= self.battery_frac <= 1
        ):
            raise ValueError(f"battery: battery_frac must be in [0, 1], got {self.battery_frac}")
        if self.kind == "markers-hidden" and not (
            self.until_s is not None and math.isfinite(self.until_s) and self.until_s > self.t_s
        ):
            raise ValueError(f"markers-hidden: until_s must be after t_s = {self.t_s} s")
        if self.kind == "compass-bias" and not (
            self.bias_deg is not None and math.isfinite(self.bias_deg) and abs(self.bias_deg) <= 180
        ):
            raise ValueError(f"compass-bias: bias_deg must be in [-180, 180], got {self.bias_deg}")
        if self.kind == "compass-drift" and not (
            self.drift_deg_min is not None
            and math.isfinite(self.drift_deg_min)
            and abs(self.drift_deg_min) <= MAX_DRIFT_DEG_MIN
        ):
            raise ValueError(
                f"compass-drift: drift_deg_min must be in [-{MAX_DRIFT_DEG_MIN:g}, "
                f"{MAX_DRIFT_DEG_MIN:g}] deg a minute, got {self.drift_deg_min}"
            )

    @property
    def spec(self) -> str:
        """The fault as ``KIND@WHEN`` (what ``--fault`` takes)."""
        if self.kind in _PHOTO_KINDS:
            return f"{self.kind}@{self.photo}"
        if self.kind == "battery":
            pct = f"{100.0 * (self.battery_frac or 0.0):g}"
            return f"battery@{pct}" + (f":{self.t_s:g}" if self.t_s > 0 else "")
        if self.kind == "markers-hidden":
            return f"markers-hidden@{self.t_s:g}-{self.until_s:g}"
        if self.kind == "compass-bias":
            return f"compass-bias@{self.bias_deg:g}"
        if self.kind == "compass-drift":
            return f"compass-drift@{self.drift_deg_min:g}"
        return f"{self.kind}@{self.t_s:g}"


@dataclass(frozen=True, kw_only=True, slots=True)
class FaultParams:
    """How strong the simulator's faults are."""

    blur_frac: float = 0.015  # motion blur length, share of the image width (24 px at 1600)
    dark_gain: float = 0.12  # pixel values scaled by this (about 3 EV under)
    gust_m_s: float = 14.0  # horizontal wind speed during a gust (the mission's limit: 10 m/s)
    gust_s: float = 8.0  # how long the gust blows (the mission judges a 5 s mean)
    hidden_depth_m: float = 50.0  # hidden markers are moved this far under the ground
    kill_exit_code: int = 137  # what a shell reports for a process killed by SIGKILL

    def __post_init__(self) -> None:
        if not 0 < self.blur_frac <= 0.2:
            raise ValueError(f"blur_frac must be in (0, 0.2], got {self.blur_frac}")
        if not 0 < self.dark_gain < 1:
            raise ValueError(f"dark_gain must be in (0, 1), got {self.dark_gain}")
        if not (0 < self.gust_m_s <= 40 and 0 < self.gust_s <= 600):
            raise ValueError("gust_m_s must be in (0, 40] m/s and gust_s in (0, 600] s")
        if not self.hidden_depth_m > 0:
            raise ValueError(f"hidden_depth_m must be > 0 m, got {self.hidden_depth_m}")
        if not 1 <= self.kill_exit_code <= 255:
            raise ValueError(f"kill_exit_code must be in 1..255, got {self.kill_exit_code}")

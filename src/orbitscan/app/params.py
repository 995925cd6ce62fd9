"""The flight runner's own tuning: detector tolerances, odometry gate, pre-flight moves and probes.

The mission's tuning is :class:`orbitscan.core.mission.MissionParams`; these are the few numbers
the runner itself uses around it. The defaults are the values the runner has always flown with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["GoToParams", "RunnerParams", "ShiftProbeParams"]


def _positive(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        if not value > 0:
            raise ValueError(f"{type(owner).__name__}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class GoToParams:
    """The return above the take-off spot after the climb (a position hold on telemetry)."""

    tol_m: float = 0.05  # arrived within 5 cm: the telemetry's noise is a few centimetres
    tol_yaw: float = math.radians(1.0)  # and within 1 deg of the start heading
    timeout_s: float = 30.0  # vehicle seconds before giving up (wind stronger than the hold)
    gain_per_s: float = 1.0  # 1/s, within the vehicle's velocity response
    max_speed_m_s: float = 0.5  # a gentle approach (the climb drifts a metre at most)
    max_yaw_rate: float = 0.3  # rad/s
    period_s: float = 0.2  # between velocity commands
    settle_s: float = 1.0  # hover after arriving

    def __post_init__(self) -> None:
        _positive(
            self, "tol_m", "tol_yaw", "timeout_s", "gain_per_s", "max_speed_m_s", "max_yaw_rate",
            "period_s",
        )  # fmt: skip
        if not self.settle_s >= 0:
            raise ValueError(f"GoToParams.settle_s must be >= 0, got {self.settle_s!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class ShiftProbeParams:
    """The paper loop's stick-lag probe before the orbit (app/execute.py measure_shift_lag)."""

    shifts: int = 2  # cycles per direction; the first of each starts from rest and is not counted
    settle_s: float = 2.0  # hover after each stick (the loop's analysis time)
    samples: int = 10  # telemetry positions averaged per reading (a few cm of white noise) ...
    sample_period_s: float = 0.05  # ... over half a second
    yaw_tolerance: float = math.radians(0.2)  # turn back to the start heading beyond this

    def __post_init__(self) -> None:
        if self.shifts < 2:
            raise ValueError(f"ShiftProbeParams.shifts must be >= 2, got {self.shifts!r}")
        if self.samples < 1:
            raise ValueError(f"ShiftProbeParams.samples must be >= 1, got {self.samples!r}")
        _positive(self, "sample_period_s", "yaw_tolerance")
        if not self.settle_s >= 0:
            raise ValueError(f"ShiftProbeParams.settle_s must be >= 0, got {self.settle_s!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class RunnerParams:
    """Everything :func:`orbitscan.app.runner.run_flight` tunes besides the mission."""

    # the ball's expected image radius from height and gimbal pitch rejects red blobs of the
    # wrong size (notes/markers.md: false discs): this relative slack and height uncertainty
    detector_size_tolerance: float = 0.5
    detector_height_tolerance_m: float = 0.2
    # odometry faster than this times the mission's top speed is an estimator reset (commit
    # 2b07345), plus this much slack for the telemetry's noise
    odometry_speed_factor: float = 2.0
    odometry_slack_m: float = 0.1
    travel_step_s: float = 0.1  # trapezoid step of the velocity integrated over the analysis
    gimbal_settle_s: float = 1.0  # after take-off and the start gimbal pitch
    # without a planned standoff: start views taken to find the pitch that keeps the ring ahead
    # in the frame (app/preflight.py; 0: the start's pitch is flown as given)
    ring_looks: int = 3
    abort_poll_s: float = 0.1  # wall seconds between abort polls (a call may wait long)
    abort_grace_s: float = 3.0  # in the loop: the mission's own landing gets this long to start
    # --side-overlap: the photos per round are clamped to this range; the depth of the view
    # is D / cos(pitch) with the cosine not below this (a steep gimbal)
    min_shots: int = 4
    max_shots: int = 2000
    min_cos_pitch: float = 0.2
    go_to: GoToParams = field(default_factory=GoToParams)
    shift_probe: ShiftProbeParams = field(default_factory=ShiftProbeParams)

    def __post_init__(self) -> None:
        _positive(
            self, "detector_size_tolerance", "odometry_speed_factor", "travel_step_s",
            "min_cos_pitch", "abort_poll_s", "abort_grace_s",
        )  # fmt: skip
        for name in ("detector_height_tolerance_m", "odometry_slack_m", "gimbal_settle_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"RunnerParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 <= self.ring_looks <= 10:
            raise ValueError(f"RunnerParams.ring_looks must be in [0, 10], got {self.ring_looks!r}")
        if not 1 <= self.min_shots <= self.max_shots:
            raise ValueError(
                f"RunnerParams.min_shots..max_shots must be 1 <= min <= max, "
                f"got {self.min_shots}..{self.max_shots}"
            )
        if self.min_cos_pitch > 1:
            raise ValueError(f"RunnerParams.min_cos_pitch must be <= 1, got {self.min_cos_pitch!r}")

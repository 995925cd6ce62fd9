"""The drift a gust gives the drone towards or away from the trajectory, from the distance
estimate and the forward speed the servo commanded: fed back, it rejects gusts.

The servo commands a forward speed ``u`` (m/s, towards the trajectory) from the distance error
``e`` (m, the estimated distance minus the held one). The vehicle reaches ``u`` with a lag; a
model of that lag gives the speed it should have now, ``v``. The distance error then should
change by ``-v`` per second; what it does beyond that is the drift ``w`` (m/s, towards the
trajectory), low-passed over ``time_constant_s``. The servo commands ``u - gain * w``, so a gust
that pushes the drone inwards is met at once instead of after the distance error has grown
(in 6 m/s gusts the error had swings of 15-20 cm over 1-2 s while the commanded speed was
0.1 m/s the other way: benchmarks/marker_scenes.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from orbitscan.core.markers.params import check_range

__all__ = ["DRIFT_PARAMS", "DriftMemory", "DriftParams", "update_drift"]


@dataclass(frozen=True, kw_only=True, slots=True)
class DriftParams:
    """How the drift is estimated and fed back."""

    gain: float = 1.0  # fraction of the estimated drift cancelled (0: off)
    time_constant_s: float = 0.5  # low-pass of the drift: frame noise (~2 cm) differentiated
    vehicle_lag_s: float = 0.5  # first-order lag of the vehicle's speed to the command
    max_gap_s: float = 1.0  # frames farther apart start the estimate again
    max_drift_m_s: float = 0.5  # the largest drift believed (a jump of the estimate is not one)

    def __post_init__(self) -> None:
        check_range("gain", self.gain, 0.0, 1.0)
        check_range("time_constant_s", self.time_constant_s, 0.05, 60.0)
        check_range("vehicle_lag_s", self.vehicle_lag_s, 0.0, 10.0)
        check_range("max_gap_s", self.max_gap_s, 0.01, 60.0)
        check_range("max_drift_m_s", self.max_drift_m_s, 0.0, 10.0)


DRIFT_PARAMS: Final = DriftParams()  # the servo's (core/mission/servo.py)


@dataclass(frozen=True, kw_only=True, slots=True)
class DriftMemory:
    """What the estimate keeps between frames: the last frame's time (s) and distance error (m),
    the vehicle's modelled forward speed (m/s), the last commanded one and the drift (m/s)."""

    t_s: float = math.nan
    error_m: float = math.nan
    speed_m_s: float = 0.0
    command_m_s: float = 0.0
    drift_m_s: float = 0.0

    def commanded(self, forward_m_s: float) -> DriftMemory:
        """The memory with the forward speed just commanded."""
        return DriftMemory(
            t_s=self.t_s,
            error_m=self.error_m,
            speed_m_s=self.speed_m_s,
            command_m_s=forward_m_s,
            drift_m_s=self.drift_m_s,
        )


def update_drift(
    memory: DriftMemory | None, error_m: float, t_s: float, params: DriftParams
) -> DriftMemory:
    """The drift estimate after a frame with distance error ``error_m`` (m) at ``t_s`` (s).

    A first frame, a gap over ``max_gap_s`` or a non-finite error starts again from no drift.

    >>> p = DriftParams(time_constant_s=0.25, vehicle_lag_s=0.0)
    >>> m = update_drift(None, 0.0, 0.0, p).commanded(0.0)
    >>> for k in range(1, 9):  # the error grows by 0.05 m per 0.25 s with nothing commanded
    ...     m = update_drift(m, 0.05 * k, 0.25 * k, p).commanded(0.0)
    >>> round(m.drift_m_s, 3)  # 0.2 m/s away from the trajectory
    -0.2
    """
    fresh = DriftMemory(t_s=t_s, error_m=error_m)
    if memory is None or not math.isfinite(error_m) or not math.isfinite(memory.error_m):
        return fresh
    dt = t_s - memory.t_s
    if not 0.0 < dt <= params.max_gap_s:
        return fresh
    # the speed the vehicle had on average over the frame interval, lagging the last command
    lag = params.vehicle_lag_s
    keep = math.exp(-dt / lag) if lag > 0 else 0.0
    speed = memory.command_m_s + (memory.speed_m_s - memory.command_m_s) * keep
    mean_speed = 0.5 * (memory.speed_m_s + speed)
    measured = -(error_m - memory.error_m) / dt - mean_speed
    measured = max(-params.max_drift_m_s, min(params.max_drift_m_s, measured))
    a = 1.0 - math.exp(-dt / params.time_constant_s)
    drift = memory.drift_m_s + a * (measured - memory.drift_m_s)
    return DriftMemory(
        t_s=t_s,
        error_m=error_m,
        speed_m_s=speed,
        command_m_s=memory.command_m_s,
        drift_m_s=drift,
    )

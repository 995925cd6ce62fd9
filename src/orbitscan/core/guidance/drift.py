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

In calm air that estimate is mostly frame noise differentiated, and feeding it back cost
accuracy (the default scene's seeded 16-shot servo flight: radial RMS 1.09 -> 1.44 %; the
tower's first level 0.66 -> 0.82 %). So it is fed back only while the air flown is gusty, as
measured in flight from the vehicle's own odometry: the *disturbance* is the forward speed the
vehicle's position estimate shows beyond the one the lag model gives for the commands,
low-passed over ``disturbance_time_s`` (the position noise differentiated mostly cancels); the
*activity* is its RMS over ``activity_time_s``. The feedback turns on when the activity reaches
``on_m_s`` and off again below ``off_m_s`` (hysteresis: a flight near the threshold does not
switch frame by frame). Nothing here reads the simulator's wind or the scene file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

from orbitscan.core.markers.params import check_range

__all__ = ["DRIFT_PARAMS", "DriftMemory", "DriftParams", "update_drift"]


@dataclass(frozen=True, kw_only=True, slots=True)
class DriftParams:
    """How the drift is estimated and fed back, and when."""

    gain: float = 1.0  # fraction of the estimated drift cancelled (0: off)
    time_constant_s: float = 0.5  # low-pass of the drift: frame noise (~2 cm) differentiated
    vehicle_lag_s: float = 0.5  # first-order lag of the vehicle's speed to the command
    max_gap_s: float = 1.0  # frames farther apart start the estimate again
    max_drift_m_s: float = 0.5  # the largest drift believed (a jump of the estimate is not one)
    # When it is fed back, measured on the odometry of the seeded flights (2 cm position noise):
    # the default scene's servo flight (0.85 m/s of wind) reads an activity of at most 0.026
    # m/s, the tower's first level (2.1 m/s) 0.030 (at most 0.056), the 6 m/s gusts of
    # circle10-magenta-gusty 0.075 (10 % of the time below 0.052).
    disturbance_time_s: float = 1.5  # low-pass of the odometry's speed beyond the commanded
    activity_time_s: float = 6.0  # the disturbance's RMS is taken over about this long
    on_m_s: float = 0.065  # the feedback turns on at this disturbance RMS ...
    off_m_s: float = 0.03  # ... and off below this one (0.045 switched off 4 times in 6 m/s)

    def __post_init__(self) -> None:
        check_range("gain", self.gain, 0.0, 1.0)
        check_range("time_constant_s", self.time_constant_s, 0.05, 60.0)
        check_range("vehicle_lag_s", self.vehicle_lag_s, 0.0, 10.0)
        check_range("max_gap_s", self.max_gap_s, 0.01, 60.0)
        check_range("max_drift_m_s", self.max_drift_m_s, 0.0, 10.0)
        check_range("disturbance_time_s", self.disturbance_time_s, 0.05, 60.0)
        check_range("activity_time_s", self.activity_time_s, 0.05, 600.0)
        check_range("on_m_s", self.on_m_s, 0.0, 10.0)
        check_range("off_m_s", self.off_m_s, 0.0, self.on_m_s)


DRIFT_PARAMS: Final = DriftParams()  # the servo's (core/mission/servo.py)


@dataclass(frozen=True, kw_only=True, slots=True)
class DriftMemory:
    """What the estimate keeps between frames: the last frame's time (s), distance error (m),
    position estimate (east, north m, world) and yaw (rad, counter-clockwise from east); the
    vehicle's modelled forward speed (m/s), the last commanded one, the drift (m/s), the
    odometry's disturbance (m/s), its mean square over ``activity_time_s`` ((m/s)^2) and
    whether the drift is fed back."""

    t_s: float = math.nan
    error_m: float = math.nan
    position_m: tuple[float, float] | None = None
    yaw: float = math.nan
    speed_m_s: float = 0.0
    command_m_s: float = 0.0
    drift_m_s: float = 0.0
    disturbance_m_s: float = 0.0
    activity_sq: float = 0.0
    active: bool = False

    @property
    def activity_m_s(self) -> float:
        """The disturbance's RMS over the last ``activity_time_s`` (m/s)."""
        return math.sqrt(self.activity_sq)

    def feedback_m_s(self, params: DriftParams) -> float:
        """The drift to cancel in the forward command (m/s, towards the trajectory): the
        estimate times ``gain`` while the air is gusty, else 0."""
        return params.gain * self.drift_m_s if self.active else 0.0

    def commanded(self, forward_m_s: float) -> DriftMemory:
        """The memory with the forward speed just commanded."""
        return replace(self, command_m_s=forward_m_s)


def update_drift(
    memory: DriftMemory | None,
    error_m: float,
    t_s: float,
    params: DriftParams,
    *,
    position_m: tuple[float, float] | None = None,
    yaw: float = math.nan,
) -> DriftMemory:
    """The drift estimate after a frame with distance error ``error_m`` (m) at ``t_s`` (s),
    the vehicle's position estimate ``position_m`` (east, north m) and yaw (rad) then.

    A first frame, a gap over ``max_gap_s`` or a non-finite error starts the drift again from
    none; the activity and the switch are kept (the air has not changed), and they are updated
    from the odometry whenever two frames within ``max_gap_s`` both have a position and yaw.

    >>> p = DriftParams(time_constant_s=0.25, vehicle_lag_s=0.0)
    >>> m = update_drift(None, 0.0, 0.0, p).commanded(0.0)
    >>> for k in range(1, 9):  # the error grows by 0.05 m per 0.25 s with nothing commanded
    ...     m = update_drift(m, 0.05 * k, 0.25 * k, p).commanded(0.0)
    >>> round(m.drift_m_s, 3)  # 0.2 m/s away from the trajectory
    -0.2
    >>> m.active  # no odometry: calm as far as anyone knows, so nothing is fed back
    False
    """
    if memory is None:
        return DriftMemory(t_s=t_s, error_m=error_m, position_m=position_m, yaw=yaw)
    dt = t_s - memory.t_s
    in_time = 0.0 < dt <= params.max_gap_s
    lag = params.vehicle_lag_s
    keep = math.exp(-dt / lag) if lag > 0 and in_time else 0.0
    # the speed the vehicle had on average over the frame interval, lagging the last command
    speed = memory.command_m_s + (memory.speed_m_s - memory.command_m_s) * keep
    mean_speed = 0.5 * (memory.speed_m_s + speed)
    gust = _activity(memory, dt if in_time else math.nan, mean_speed, position_m, yaw, params)
    fresh = replace(
        gust, t_s=t_s, error_m=error_m, position_m=position_m, yaw=yaw,
        speed_m_s=0.0, command_m_s=0.0, drift_m_s=0.0,
    )  # fmt: skip
    if not (in_time and math.isfinite(error_m) and math.isfinite(memory.error_m)):
        return fresh
    measured = -(error_m - memory.error_m) / dt - mean_speed
    measured = max(-params.max_drift_m_s, min(params.max_drift_m_s, measured))
    a = 1.0 - math.exp(-dt / params.time_constant_s)
    drift = memory.drift_m_s + a * (measured - memory.drift_m_s)
    return replace(fresh, speed_m_s=speed, command_m_s=memory.command_m_s, drift_m_s=drift)


def _activity(
    memory: DriftMemory,
    dt: float,
    mean_speed: float,
    position_m: tuple[float, float] | None,
    yaw: float,
    params: DriftParams,
) -> DriftMemory:
    """The memory with the odometry's disturbance, its activity and the switch updated (as it
    was when the frame interval ``dt`` is not usable or a position or yaw is missing)."""
    then = memory.position_m
    if then is None or position_m is None or not math.isfinite(dt):
        return memory
    mid = memory.yaw + 0.5 * math.remainder(yaw - memory.yaw, 2.0 * math.pi)
    if not math.isfinite(mid):
        return memory
    # forward along the mean heading: the orbit's sideways motion and its turn drop out
    forward = math.cos(mid) * (position_m[0] - then[0]) + math.sin(mid) * (position_m[1] - then[1])
    beyond = max(-params.max_drift_m_s, min(params.max_drift_m_s, forward / dt - mean_speed))
    a = 1.0 - math.exp(-dt / params.disturbance_time_s)
    disturbance = memory.disturbance_m_s + a * (beyond - memory.disturbance_m_s)
    slow = 1.0 - math.exp(-dt / params.activity_time_s)
    activity_sq = memory.activity_sq + slow * (disturbance * disturbance - memory.activity_sq)
    active = math.sqrt(activity_sq) >= (params.off_m_s if memory.active else params.on_m_s)
    return replace(memory, disturbance_m_s=disturbance, activity_sq=activity_sq, active=active)

"""Latency compensation of a flight over a link: where the drone will be when a command acts.

In-process the simulator waits while a frame is analysed, so a command acts at the frame's
instant. Over MAVLink a frame is already old when it is analysed (its transport and the
analysis: 0.06-0.3 s of vehicle time, ``sitl_fly.frame_age_at_analysis_*``), and the command
then travels to the autopilot and acts later still. The mission therefore estimates the drone's
place relative to the marker trajectory not at the frame but at the instant its command will
act: the frame's ground points are moved by the drone's motion over that lead
(:attr:`~orbitscan.core.mission.observation.Observation.lead`, which
``core/mission/step.py::_odometry`` uses in place of the shrunk odometry), so the servo's
distance and heading errors are the ones the command will meet.

The motion is predicted from the vehicle's own velocity and yaw rate (smooth where position
differences carry the estimator's noise): over the frame's age with the mean of the rates at the
frame and at the decision, over the command's delay with the rates at the decision, each as an
arc of constant body velocity and yaw rate. Pure: numbers in, a motion out.

A motion is ``(forward m, left m, yaw rad counter-clockwise)`` in the heading frame of its
start, as :attr:`Observation.motion` is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Motion", "Rates", "arc_motion", "compose_motion", "lead_motion", "rates_in_heading"]

Motion = tuple[float, float, float]


@dataclass(frozen=True, kw_only=True, slots=True)
class Rates:
    """The vehicle's velocity in its heading frame and its yaw rate at one instant."""

    forward_m_s: float
    left_m_s: float
    yaw_rate: float  # rad/s, counter-clockwise

    def __post_init__(self) -> None:
        for name in ("forward_m_s", "left_m_s", "yaw_rate"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)}")


def rates_in_heading(east_m_s: float, north_m_s: float, yaw: float, yaw_rate: float) -> Rates:
    """The world (ENU) horizontal velocity turned into the heading frame of ``yaw`` (rad,
    counter-clockwise from east).

    >>> r = rates_in_heading(0.0, 1.0, math.pi / 2, 0.1)  # flying north, facing north
    >>> round(r.forward_m_s, 9), round(r.left_m_s, 9), r.yaw_rate
    (1.0, 0.0, 0.1)
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return Rates(
        forward_m_s=c * east_m_s + s * north_m_s,
        left_m_s=-s * east_m_s + c * north_m_s,
        yaw_rate=yaw_rate,
    )


def arc_motion(rates: Rates, duration_s: float) -> Motion:
    """The motion over ``duration_s`` (s) at a constant body velocity and yaw rate: the exact
    arc (a straight line without yaw rate).

    >>> [round(x, 6) for x in arc_motion(Rates(forward_m_s=1.0, left_m_s=0.0, yaw_rate=0.0), 0.5)]
    [0.5, 0.0, 0.0]
    >>> dx, dy, dyaw = arc_motion(Rates(forward_m_s=0.0, left_m_s=-1.0, yaw_rate=0.1), 0.2)
    >>> round(dx, 4), round(dy, 4), round(dyaw, 4)  # sideways on a circle of 10 m
    (0.002, -0.2, 0.02)
    """
    if not (duration_s >= 0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be a finite number >= 0, got {duration_s}")
    u, v, w = rates.forward_m_s, rates.left_m_s, rates.yaw_rate
    theta = w * duration_s
    if abs(theta) < 1e-6:  # the series to second order: no division by a tiny rate
        return (
            (u - 0.5 * v * theta) * duration_s,
            (v + 0.5 * u * theta) * duration_s,
            theta,
        )
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    return ((u * sin_t + v * (cos_t - 1.0)) / w, (u * (1.0 - cos_t) + v * sin_t) / w, theta)


def compose_motion(first: Motion, second: Motion) -> Motion:
    """``first``, then ``second`` (given in the heading frame where ``first`` ends).

    >>> [round(x, 9) for x in compose_motion((1.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0))]
    [1.0, 1.0, 1.570796327]
    """
    dx, dy, dyaw = first
    c, s = math.cos(dyaw), math.sin(dyaw)
    return (
        dx + c * second[0] - s * second[1],
        dy + s * second[0] + c * second[1],
        dyaw + second[2],
    )


def lead_motion(frame: Rates, decision: Rates, age_s: float, delay_s: float) -> Motion:
    """The motion from a frame's capture to the instant its command acts.

    ``age_s`` (s) is the frame's age at the decision (capture to the newest telemetry, on the
    vehicle's clock), ``delay_s`` (s) the command's delay from the decision until it acts.
    Over the age the mean of the rates at the frame and at the decision is flown, over the
    delay the decision's.

    >>> still = Rates(forward_m_s=0.0, left_m_s=0.0, yaw_rate=0.0)
    >>> lead_motion(still, still, 0.2, 0.1)
    (0.0, 0.0, 0.0)
    """
    for name, value in (("age_s", age_s), ("delay_s", delay_s)):
        if not (value >= 0 and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    mean = Rates(
        forward_m_s=0.5 * (frame.forward_m_s + decision.forward_m_s),
        left_m_s=0.5 * (frame.left_m_s + decision.left_m_s),
        yaw_rate=0.5 * (frame.yaw_rate + decision.yaw_rate),
    )
    return compose_motion(arc_motion(mean, age_s), arc_motion(decision, delay_s))

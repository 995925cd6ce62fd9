"""What the mission tells the runner to do: virtual-stick primitives, body velocity setpoints,
hover, photos, gimbal, land and warnings. The runner executes them in order before the next
analysed frame."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Capture", "Command", "Hover", "Land", "SetGimbal", "Stick", "Velocity", "Warn"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Stick:
    """Virtual-stick primitive (DJI sign): m/s forward, m/s right, rad/s clockwise, m/s up."""

    pitch: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.0
    duration_s: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Velocity:
    """Continuous body setpoint, FLU (m/s) and counter-clockwise yaw rate (rad/s)."""

    forward_m_s: float = 0.0
    left_m_s: float = 0.0
    up_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Hover:
    """Stop and hold position."""


@dataclass(frozen=True, kw_only=True, slots=True)
class Capture:
    """Take a full-resolution still ``delay_s`` from now (the vehicle flies on meanwhile);
    with ``gimbal_pitch`` (rad) the gimbal is tilted there for the shot and back after it."""

    delay_s: float = 0.0
    gimbal_pitch: float | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class SetGimbal:
    pitch: float


@dataclass(frozen=True, kw_only=True, slots=True)
class Land:
    reason: str = ""


@dataclass(frozen=True, kw_only=True, slots=True)
class Warn:
    message: str


Command = Stick | Velocity | Hover | Capture | SetGimbal | Land | Warn

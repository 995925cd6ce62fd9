"""The gimbal law: pitch, gimbal yaw and body yaw rate that keep the target at the image centre.

Closed-form geometry gives the camera direction to the predicted target from the drone's
predicted position and height: yaw* = atan2(dy, dx), pitch* = -atan2(h, |d|) (ENU, pitch < 0
looks down). The body turns towards yaw* at the bearing's rate plus a proportional term (the
body's rotation also turns the camera during the exposure, so the target is not smeared); the
gimbal yaw takes the rest within its range; an integral of the measured image error (the
detected target's angle from the optical axis) removes what the geometry gets wrong (a gimbal
offset, a biased height). Every angle stays within the gimbal's angle and rate limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angle

__all__ = ["GimbalCommand", "GimbalLawParams", "GimbalLawState", "aim_angles", "step_gimbal_law"]


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalLawParams:
    """Gains and limits (limits: the simulated gimbal's GimbalParams; gimbal yaw: a +-30 deg
    compensation range at 120 deg/s, the body does the large turns)."""

    min_pitch: float = math.radians(-90.0)
    max_pitch: float = math.radians(30.0)
    pitch_rate: float = math.radians(90.0)  # rad/s
    yaw_limit: float = math.radians(30.0)  # gimbal yaw relative to the body, either side
    yaw_rate: float = math.radians(120.0)  # rad/s
    max_body_yaw_rate: float = math.radians(90.0)
    k_body_yaw: float = 0.8  # 1/s: body yaw error to yaw rate (the gimbal yaw takes the rest)
    # The body's yaw rate turns the camera during the exposure: smoothed (time constant, s) so
    # it follows the target's bearing rate and not the noise of each frame's estimate.
    yaw_rate_tau_s: float = 0.3
    k_integral: float = 0.8  # 1/s: image-error integral gain
    integral_limit: float = math.radians(5.0)
    nadir_ground_m: float = 1.0  # closer than this horizontally the bearing is not turned to

    def __post_init__(self) -> None:
        if not self.min_pitch < self.max_pitch:
            raise ValueError("need min_pitch < max_pitch")
        for name in (
            "yaw_rate_tau_s",
            "pitch_rate",
            "yaw_limit",
            "yaw_rate",
            "max_body_yaw_rate",
            "k_body_yaw",
            "nadir_ground_m",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.k_integral < 0 or self.integral_limit < 0:
            raise ValueError("k_integral and integral_limit must be >= 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalLawState:
    """Last command (rad) and the image-error integrals (rad)."""

    pitch: float = math.radians(-45.0)
    gimbal_yaw: float = 0.0
    int_pitch: float = 0.0
    int_yaw: float = 0.0
    body_yaw_rate: float = 0.0  # the smoothed body yaw rate command (rad/s)


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalCommand:
    pitch: float  # gimbal pitch (rad, < 0 down)
    gimbal_yaw: float  # relative to the body (rad, ccw)
    body_yaw_rate: float  # rad/s ccw
    aim_yaw: float  # the camera's wanted world yaw (rad)
    aim_pitch: float  # the wanted pitch before limits (rad)
    # Feed-forward rates (rad/s) the gimbal moves on at until the next command, so the camera
    # pans with the target through the exposure: the depression's rate, and the bearing's rate
    # less the body's commanded yaw rate (0 where the angle is at its limit).
    pitch_rate: float = 0.0
    gimbal_yaw_rate: float = 0.0


def aim_angles(
    camera_in_world: NDArray[np.float64], target_in_world: NDArray[np.float64]
) -> tuple[float, float, float]:
    """Camera yaw and pitch (rad) that put a 3D target on the optical axis, and the ground
    distance (m).

    >>> y, p, d = aim_angles(np.array([0.0, 0.0, 30.0]), np.array([30.0, 0.0, 0.0]))
    >>> round(math.degrees(y), 6), round(math.degrees(p), 6), d
    (0.0, -45.0, 30.0)
    """
    d = np.asarray(target_in_world, float) - np.asarray(camera_in_world, float)
    ground = float(math.hypot(d[0], d[1]))
    return math.atan2(d[1], d[0]), -math.atan2(-d[2], ground), ground


def _clamp(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


def _toward(current: float, want: float, max_step: float) -> float:
    return current + max(-max_step, min(max_step, want - current))


def step_gimbal_law(
    state: GimbalLawState,
    *,
    camera_in_world: NDArray[np.float64],
    camera_velocity_in_world: NDArray[np.float64],
    body_yaw: float,
    target_in_world: NDArray[np.float64],
    target_velocity_in_world: NDArray[np.float64],
    image_error: tuple[float, float] | None,
    dt_s: float,
    params: GimbalLawParams | None = None,
) -> tuple[GimbalLawState, GimbalCommand]:
    """One step of the law.

    Parameters
    ----------
    camera_in_world, target_in_world
        (3,) predicted positions (ENU m) at the moment the command acts.
    camera_velocity_in_world, target_velocity_in_world
        (3,) or (2,) velocities (m/s), for the bearing's rate.
    body_yaw
        The body's yaw now (rad ENU).
    image_error
        The target's angle off the optical axis in the last frame (rad; right, down), or None.
    dt_s
        Time since the last command (s).
    """
    p = params or GimbalLawParams()
    dt = max(1e-3, float(dt_s))
    aim_yaw, aim_pitch, ground = aim_angles(camera_in_world, target_in_world)
    st = state
    if image_error is not None:
        ex, ey = image_error  # right of centre: turn clockwise (yaw down); below: pitch down
        lim = p.integral_limit
        st = replace(
            st,
            int_yaw=max(-lim, min(lim, st.int_yaw - p.k_integral * ex * dt)),
            int_pitch=max(-lim, min(lim, st.int_pitch - p.k_integral * ey * dt)),
        )
    want_pitch = min(p.max_pitch, max(p.min_pitch, aim_pitch + st.int_pitch))
    pitch = _toward(st.pitch, want_pitch, p.pitch_rate * dt)
    want_yaw = aim_yaw + st.int_yaw
    rel = (
        np.asarray(target_velocity_in_world, float)[:2]
        - np.asarray(camera_velocity_in_world, float)[:2]
    )
    d = np.asarray(target_in_world, float)[:2] - np.asarray(camera_in_world, float)[:2]
    if ground > p.nadir_ground_m:
        bearing_rate = float(d[0] * rel[1] - d[1] * rel[0]) / (ground * ground)
        rel3 = np.zeros(3)
        rel3[: len(target_velocity_in_world)] = target_velocity_in_world
        rel3 -= np.asarray(camera_velocity_in_world, float)[:3]
        dz = float(target_in_world[2] - camera_in_world[2])
        # d(pitch)/dt of pitch = atan2(dz, ground): (ground * dz' - dz * ground') / range^2
        ground_rate = float(d[0] * rel3[0] + d[1] * rel3[1]) / ground
        pitch_ff = (ground * float(rel3[2]) - dz * ground_rate) / (ground * ground + dz * dz)
        yaw_err = wrap_angle(want_yaw - body_yaw)
    else:  # over the target the bearing is undefined: keep the heading
        bearing_rate, yaw_err = 0.0, wrap_angle(st.gimbal_yaw)
        want_yaw = body_yaw + st.gimbal_yaw
        pitch_ff = 0.0
    rate = bearing_rate + p.k_body_yaw * yaw_err
    rate = max(-p.max_body_yaw_rate, min(p.max_body_yaw_rate, rate))
    rate = st.body_yaw_rate + (rate - st.body_yaw_rate) * min(1.0, dt / p.yaw_rate_tau_s)
    want_gyaw = max(-p.yaw_limit, min(p.yaw_limit, wrap_angle(want_yaw - body_yaw)))
    gyaw = _toward(st.gimbal_yaw, want_gyaw, p.yaw_rate * dt)
    free_pitch = p.min_pitch < pitch < p.max_pitch
    free_yaw = abs(gyaw) < p.yaw_limit and ground > p.nadir_ground_m
    cmd = GimbalCommand(
        pitch=pitch,
        gimbal_yaw=gyaw,
        body_yaw_rate=rate,
        aim_yaw=aim_yaw,
        aim_pitch=aim_pitch,
        pitch_rate=_clamp(pitch_ff, p.pitch_rate) if free_pitch else 0.0,
        gimbal_yaw_rate=_clamp(bearing_rate - rate, p.yaw_rate) if free_yaw else 0.0,
    )
    return replace(st, pitch=pitch, gimbal_yaw=gyaw, body_yaw_rate=rate), cmd

"""Heading, pitch and roll of a camera rotation, the inverse of ``core/frames.py``'s
``world_from_camera``, and the angle of a rotation."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from orbitscan.core.frames import body_from_camera, heading_deg_from_yaw

__all__ = [
    "camera_attitude_deg",
    "relative_attitude_deg",
    "rotation_angle_deg",
    "ypr_from_rotation",
]

# The optical axes in FLU for a level camera facing forward (frames.world_from_camera's last
# factor): a camera rotation times its transpose is the FLU rotation that ypr decomposes.
_FLU_FROM_OPTICAL = body_from_camera(0.0)[:3, :3]
_GIMBAL_LOCK_COS = 1e-9  # below this cos(pitch) the heading and roll are one angle


def ypr_from_rotation(world_from_flu: ArrayLike) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in radians with ``R = Rz(yaw) Ry(-pitch) Rx(roll)``, the inverse of
    ``frames.rotation_from_ypr``. At pitch +-90 deg the roll is set to 0.

    >>> from orbitscan.core.frames import rotation_from_ypr
    >>> [round(a, 6) for a in ypr_from_rotation(rotation_from_ypr(0.3, -0.2, 0.1))]
    [0.3, -0.2, 0.1]
    """
    r = np.asarray(world_from_flu, dtype=float).reshape(3, 3)
    pitch = math.asin(max(-1.0, min(1.0, r[2, 0])))
    if math.cos(pitch) < _GIMBAL_LOCK_COS:
        return math.atan2(-r[0, 1], r[1, 1]), pitch, 0.0
    return math.atan2(r[1, 0], r[0, 0]), pitch, math.atan2(r[2, 1], r[2, 2])


def camera_attitude_deg(world_from_camera: ArrayLike) -> tuple[float, float, float]:
    """Compass heading [0, 360), pitch and roll (deg) of a camera rotation (optical frame in
    ENU, 3x3 or the 4x4 pose): the inverse of ``frames.world_from_camera(p, yaw, pitch,
    gimbal_roll=roll)``.

    >>> from orbitscan.core.frames import world_from_camera, yaw_from_heading_deg
    >>> t = world_from_camera([0, 0, 0], yaw_from_heading_deg(120.0), math.radians(-30),
    ...     gimbal_roll=math.radians(5))
    >>> [round(a, 6) for a in camera_attitude_deg(t)]
    [120.0, -30.0, 5.0]
    """
    r = np.asarray(world_from_camera, dtype=float)[:3, :3]
    yaw, pitch, roll = ypr_from_rotation(r @ _FLU_FROM_OPTICAL.T)
    return heading_deg_from_yaw(yaw) % 360.0, math.degrees(pitch), math.degrees(roll)


def relative_attitude_deg(a_from_b: ArrayLike) -> tuple[float, float, float]:
    """Heading (right positive, (-180, 180]), pitch (up positive) and roll (deg) of camera B as
    seen from camera A, from the rotation between their optical frames (3x3 or 4x4).

    >>> from orbitscan.core.frames import world_from_camera
    >>> a = world_from_camera([0, 0, 0], 0.0, 0.0)
    >>> b = world_from_camera([0, 0, 0], -math.radians(10), math.radians(5))  # 10 deg right
    >>> [round(v, 6) for v in relative_attitude_deg(np.linalg.inv(a) @ b)]
    [10.0, 5.0, 0.0]
    """
    r = np.asarray(a_from_b, dtype=float)[:3, :3]
    yaw, pitch, roll = ypr_from_rotation(_FLU_FROM_OPTICAL @ r @ _FLU_FROM_OPTICAL.T)
    heading = -math.degrees(yaw)
    if heading <= -180.0:
        heading += 360.0
    return heading, math.degrees(pitch), math.degrees(roll)


def rotation_angle_deg(rotation: ArrayLike) -> float:
    """The angle (deg) of a rotation matrix, in [0, 180].

    >>> from orbitscan.core.frames import rot_x
    >>> round(rotation_angle_deg(rot_x(math.radians(40))), 6)
    40.0
    """
    r = np.asarray(rotation, dtype=float)[:3, :3]
    # The arccos of the trace loses precision near 0; the axis-angle from both parts does not.
    s = np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    c = (np.trace(r) - 1.0) / 2.0
    return math.degrees(math.atan2(s, c))

"""Frame transforms: world ENU, body FLU, gimbal and camera optical frame; yaw conventions.

Conventions (see docs/architecture.md):

- world: local ENU, z up. body: FLU (x forward, y left, z up).
- camera: OpenCV optical frame (x right, y down, z forward).
- yaw: radians counter-clockwise from east. Compass heading: degrees clockwise from north.
- gimbal pitch: radians, 0 = horizontal, negative = looking down (-pi/2 is nadir), as DJI and
  MAVLink report it.

Transforms are 4x4 homogeneous matrices named ``a_from_b``: ``p_in_a = a_from_b @ p_in_b``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "body_from_camera",
    "heading_deg_from_yaw",
    "make_transform",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_from_ypr",
    "transform_points",
    "world_from_body",
    "world_from_camera",
    "wrap_angle",
    "wrap_angles",
    "yaw_from_heading_deg",
]

# Rows are the optical axes (x right, y down, z forward) expressed in FLU when the gimbal is level:
# right = -left, down = -up, forward = forward.
_FLU_FROM_OPTICAL_LEVEL = np.array(
    [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
)


def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi).

    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(a: ArrayLike) -> NDArray[np.float64]:
    """:func:`wrap_angle` of every element of an array.

    >>> wrap_angles([3 * math.pi / 2, 0.5]).round(6).tolist()
    [-1.570796, 0.5]
    """
    return (np.asarray(a, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


def yaw_from_heading_deg(heading_deg: float) -> float:
    """Compass heading (deg clockwise from north) -> ENU yaw (rad counter-clockwise from east).

    >>> round(yaw_from_heading_deg(90.0), 6)  # heading east
    0.0
    """
    return wrap_angle(math.radians(90.0 - heading_deg))


def heading_deg_from_yaw(yaw: float) -> float:
    """ENU yaw (rad) -> compass heading in degrees, in [0, 360).

    >>> heading_deg_from_yaw(math.pi / 2)  # facing north
    0.0
    """
    return (90.0 - math.degrees(yaw)) % 360.0


def rot_x(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_ypr(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> NDArray[np.float64]:
    """world_from_body rotation for FLU body axes: R = Rz(yaw) Ry(-pitch) Rx(roll).

    ``pitch`` is nose-up positive (so a FLU rotation about +y by ``-pitch``), ``roll`` is
    right-wing-down positive about the forward axis.
    """
    return rot_z(yaw) @ rot_y(-pitch) @ rot_x(roll)


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> NDArray[np.float64]:
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=float)
    t[:3, 3] = np.asarray(translation, dtype=float).reshape(3)
    return t


def transform_points(a_from_b: ArrayLike, points_in_b: ArrayLike) -> NDArray[np.float64]:
    """Apply a 4x4 transform to points (N, 3)."""
    t = np.asarray(a_from_b, dtype=float)
    p = np.asarray(points_in_b, dtype=float).reshape(-1, 3)
    return p @ t[:3, :3].T + t[:3, 3]


def world_from_body(
    position_in_world: ArrayLike, yaw: float, pitch: float = 0.0, roll: float = 0.0
) -> NDArray[np.float64]:
    """Pose of the FLU body in the ENU world."""
    return make_transform(rotation_from_ypr(yaw, pitch, roll), position_in_world)


def body_from_camera(
    gimbal_pitch: float, gimbal_yaw: float = 0.0, offset_in_body: ArrayLike = (0.0, 0.0, 0.0)
) -> NDArray[np.float64]:
    """Pose of the camera optical frame in the body frame for a gimbal at (pitch, yaw).

    The gimbal keeps roll level; ``gimbal_pitch`` < 0 tilts the optical axis down.

    >>> r = body_from_camera(-math.pi / 2)[:3, :3]
    >>> np.round(r @ [0, 0, 1], 6).tolist()  # optical axis points straight down (nadir)
    [0.0, 0.0, -1.0]
    """
    r = rot_z(gimbal_yaw) @ rot_y(-gimbal_pitch) @ _FLU_FROM_OPTICAL_LEVEL
    return make_transform(r, offset_in_body)


def world_from_camera(
    position_in_world: ArrayLike,
    yaw: float,
    gimbal_pitch: float,
    *,
    gimbal_yaw: float = 0.0,
    gimbal_roll: float = 0.0,
) -> NDArray[np.float64]:
    """Camera pose in the world for a stabilised gimbal: heading ``yaw + gimbal_yaw``, level roll
    (plus a small residual ``gimbal_roll``), tilt ``gimbal_pitch``. ``position_in_world`` is the
    camera centre."""
    r = (
        rot_z(yaw + gimbal_yaw)
        @ rot_y(-gimbal_pitch)
        @ rot_x(gimbal_roll)
        @ _FLU_FROM_OPTICAL_LEVEL
    )
    return make_transform(r, position_in_world)

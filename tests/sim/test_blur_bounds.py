"""Motion blur stays bounded when the point it follows is out of view: a sweeping SITL camera
once asked for a 117,187-px kernel (51 GiB) and the SITL died mid-landing."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.sim.camera import blur_displacement_px, motion_blur

K = CameraIntrinsics.from_sensor(
    sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=640, height_px=480
)


def _yawed(rad: float) -> np.ndarray:
    c, s = math.cos(rad), math.sin(rad)
    t = np.eye(4)
    t[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]  # about the camera's y axis
    return t


def test_a_point_at_the_edge_of_the_camera_plane_gives_the_blur_of_the_view_centre() -> None:
    start, end = np.eye(4), _yawed(math.radians(0.5))  # 0.5 deg during the exposure
    grazing = np.array([5.0, 0.0, 0.05])  # in front by 5 cm, 89 deg off the axis
    d = blur_displacement_px(K, start, end, grazing)
    centre = blur_displacement_px(K, start, end, np.array([0.0, 0.0, 5.0]))
    assert np.allclose(d, centre)
    assert 0 < np.hypot(*d) < 0.01 * K.fx  # about fx * 0.5 deg, not 1e5 px


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    z=st.floats(-50, 50),
    turn_deg=st.floats(-5, 5),
)
def test_blur_is_never_longer_than_the_turn_sweeps_over_the_image(
    x: float, y: float, z: float, turn_deg: float
) -> None:
    d = blur_displacement_px(K, np.eye(4), _yawed(math.radians(turn_deg)), np.array([x, y, z]))
    assert np.all(np.isfinite(d))
    # a pure rotation moves a point within half an image of the edges by at most
    # fx * turn * |(1 + x^2, x y)| with x <= 1.71, y <= 1.28 here (normalised): 4.5 fx * turn
    assert np.hypot(*d) <= 6.0 * K.fx * math.tan(math.radians(abs(turn_deg))) + 1e-6


def test_a_huge_displacement_is_capped_at_the_image_diagonal() -> None:
    image = np.full((48, 64, 3), 128, np.uint8)
    image[20:28, 28:36] = 255
    out = motion_blur(image, np.array([117187.0, 3.0]))  # once: a 51 GiB kernel
    assert out.shape == image.shape
    assert out.dtype == np.uint8
    assert motion_blur(image, np.array([np.nan, 1.0])) is image

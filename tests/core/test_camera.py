import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.io.cameras import find_camera, load_camera_database


def test_phantom4_from_database():
    spec = find_camera("phantom4")
    k = spec.intrinsics
    assert (k.width_px, k.height_px) == (4000, 3000)
    assert k.fx == pytest.approx(3.61 * 4000 / 6.17)
    # Phantom 4's published 94 deg diagonal FOV (35 mm equivalent 20 mm).
    assert k.dfov_deg == pytest.approx(94.0, abs=1.0)
    assert spec.focal_35mm == pytest.approx(20.0, abs=0.5)


def test_database_has_required_cameras():
    db = load_camera_database()
    for key in (
        "phantom4",
        "phantom4pro",
        "phantom4rtk",
        "mavic3e",
        "mini4pro",
        "air2s",
        "skydio2",
        "sony_qx1",
    ):
        assert key in db


def test_unknown_camera_names_the_known_ones():
    with pytest.raises(ValueError, match="known cameras: .*phantom4"):
        find_camera("phantom9")


def test_user_camera_file(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        '[camera.mine]\nname="Mine"\nmake="X"\nmodel="Y"\nsensor_width_mm=10\n'
        "sensor_height_mm=7.5\nfocal_mm=8\nwidth_px=4000\nheight_px=3000\n"
    )
    assert find_camera("mine", f).focal_mm == 8
    f.write_text('[camera.bad]\nname="B"\nfoo=1\n')
    with pytest.raises(ValueError, match="unknown field"):
        load_camera_database(f)


intrinsics = st.builds(
    CameraIntrinsics,
    fx=st.floats(300, 5000),
    fy=st.floats(300, 5000),
    cx=st.floats(100, 2000),
    cy=st.floats(100, 1500),
    width_px=st.just(4000),
    height_px=st.just(3000),
    k1=st.floats(-0.2, 0.2),
    k2=st.floats(-0.05, 0.05),
    p1=st.floats(-0.002, 0.002),
    p2=st.floats(-0.002, 0.002),
)


@given(intrinsics, st.floats(-0.6, 0.6), st.floats(-0.45, 0.45), st.floats(0.5, 100))
def test_project_unproject_round_trip(k, x, y, depth):
    p = np.array([[x * depth, y * depth, depth]])
    uv = k.project(p)
    back = k.unproject(uv, [depth])
    np.testing.assert_allclose(back, p, rtol=1e-7, atol=1e-7 * depth)


def test_ray_is_unit_and_points_forward():
    k = find_camera("phantom4").intrinsics
    rays = k.ray([[0, 0], [k.cx, k.cy], [3999, 2999]])
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0)
    np.testing.assert_allclose(rays[1], [0, 0, 1], atol=1e-12)
    assert math.isnan(k.project([[0, 0, -1.0]])[0, 0])


def test_scaled_keeps_fov():
    k = find_camera("phantom4").intrinsics
    s = k.scaled(1000, 750)
    assert s.hfov == pytest.approx(k.hfov)
    assert s.cx == pytest.approx((1000 - 1) / 2)


def test_bad_intrinsics_rejected():
    with pytest.raises(ValueError, match="fx"):
        CameraIntrinsics(fx=-1, fy=1, cx=0, cy=0, width_px=10, height_px=10)

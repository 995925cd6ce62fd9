"""Camera response: motion blur, exposure, vignetting, noise, JPEG, video intrinsics."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from orbitscan.core.frames import world_from_camera
from orbitscan.io.cameras import find_camera
from orbitscan.sim.camera import (
    PhotometricParams,
    apply_photometrics,
    blur_displacement_px,
    motion_blur,
)


@pytest.mark.parametrize("d", [(0.0, 0.0), (6.0, 0.0), (3.0, -4.0), (0.3, 0.2)])
def test_motion_blur_spreads_a_dot_along_the_motion(d: tuple[float, float]) -> None:
    img = np.zeros((41, 41, 3), np.uint8)
    img[20, 20] = 255
    out = motion_blur(img, np.array(d)).astype(float)[..., 0]
    yy, xx = np.mgrid[0:41, 0:41]
    w = out / out.sum()
    mx, my = (w * xx).sum(), (w * yy).sum()
    assert (mx, my) == (pytest.approx(20.0, abs=0.05), pytest.approx(20.0, abs=0.05))
    length = math.hypot(*d)
    if length < 0.5:
        assert np.array_equal(out, img[..., 0])
        return
    # a uniform segment of length L has std L / sqrt(12) along it
    u = np.array(d) / length
    along = (xx - mx) * u[0] + (yy - my) * u[1]
    across = -(xx - mx) * u[1] + (yy - my) * u[0]
    assert math.sqrt((w * along**2).sum()) == pytest.approx(length / math.sqrt(12), rel=0.25)
    assert math.sqrt((w * across**2).sum()) < 0.6


def test_blur_displacement_of_a_yaw() -> None:
    k = find_camera("phantom4").intrinsics.scaled(1000, 750)
    a = world_from_camera([0, 0, 2], 0.0, 0.0)
    b = world_from_camera([0, 0, 2], 0.01, 0.0)  # yaw left by 0.01 rad
    d = blur_displacement_px(k, a, b, np.array([10.0, 0.0, 2.0]))
    assert d[0] == pytest.approx(k.fx * math.tan(0.01), rel=1e-3)  # content moves right
    assert abs(d[1]) < 1e-6
    assert np.allclose(blur_displacement_px(k, a, a, np.array([10.0, 0, 2])), 0.0)


def test_photometrics_exposure_vignetting_noise_jpeg() -> None:
    p = PhotometricParams()
    grey = np.full((120, 160, 3), 60, np.uint8)
    out, jpeg, gain = apply_photometrics(grey, np.random.default_rng(0), p)
    assert gain > 1.0  # a dark frame is exposed up
    assert out.mean() > grey.mean()
    centre = out[50:70, 70:90].mean()
    corner = out[:10, :10].mean()
    assert corner < centre * 0.95  # vignetting
    assert out[50:70, 70:90].std() > 0.3  # sensor noise
    bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert bgr is not None
    assert np.array_equal(bgr[:, :, ::-1], out)  # the returned image is what the JPEG holds
    bright = np.full((120, 160, 3), 250, np.uint8)
    assert apply_photometrics(bright, np.random.default_rng(0), p)[2] < 1.0
    # deterministic for a given generator state, different for another
    a = apply_photometrics(grey, np.random.default_rng(3), p)[0]
    b = apply_photometrics(grey, np.random.default_rng(3), p)[0]
    c = apply_photometrics(grey, np.random.default_rng(4), p)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    off = apply_photometrics(grey, np.random.default_rng(0), PhotometricParams(enabled=False))
    assert np.array_equal(off[0], grey)


def test_glare_washes_out_contrast() -> None:
    img = np.zeros((90, 120, 3), np.uint8)
    img[:, 60:] = 200
    p = PhotometricParams(auto_exposure=False, vignetting=0.0)
    plain = apply_photometrics(img, np.random.default_rng(0), p)[0].astype(float)
    glare = apply_photometrics(
        img, np.random.default_rng(0), p, sun_uv=(10.0, 10.0), sun_off_axis=0.3
    )[0].astype(float)
    assert np.ptp(glare[45, 20:100]) < np.ptp(plain[45, 20:100])
    assert glare[10, 10].mean() > 240


def test_video_intrinsics_crop_a_16_9_stream() -> None:
    full = find_camera("phantom4").intrinsics
    k = full.cropped_to_aspect(1280, 720)
    assert k.fx == pytest.approx(full.fx * 1280 / 4000)
    assert k.fy / k.fx == pytest.approx(full.fy / full.fx)
    assert k.hfov == pytest.approx(full.hfov)
    assert k.vfov < full.vfov  # top and bottom cropped
    assert full.cropped_to_aspect(640, 480) == full.scaled(640, 480)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="vignetting"):
        PhotometricParams(vignetting=1.5)
    with pytest.raises(ValueError, match="jpeg_quality_still"):
        PhotometricParams(jpeg_quality_still=0)

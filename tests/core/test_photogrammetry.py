"""Photogrammetry formulas against published examples and hand-computed values."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.core.photogrammetry import (
    AngleParams,
    HeightParams,
    best_shooting_angle,
    camera_calc,
    distance_from_gsd,
    footprint_at,
    ground_footprint,
    gsd_from_distance,
    height_fixed,
    height_sloped,
    height_surround,
    line_spacing_m,
    max_speed_for_blur,
    max_speed_for_interval,
    plan_height_range,
    trigger_distance_m,
)
from orbitscan.io.cameras import find_camera

P4 = find_camera("phantom4").intrinsics


def test_qgroundcontrol_sony_qx1_example():
    # QGroundControl survey docs: 23.2 x 15.4 mm, 5456 x 3632 px, 16 mm, 25 cm/px, 70 % overlaps.
    qx1 = find_camera("sony_qx1")
    c = camera_calc(qx1, 0.25, front_overlap=0.7, side_overlap=0.7)
    assert c.distance_m == 940.6896551724138
    assert round(c.adjusted_footprint_side_m, 9) == 409.2
    assert round(c.adjusted_footprint_front_m, 9) == 272.4
    # the seed's D = GSD n / (2 tan(FOV/2)) is the same number through the intrinsics
    assert distance_from_gsd(qx1.intrinsics, 0.25) == pytest.approx(c.distance_m, rel=1e-12)
    fp = footprint_at(qx1.intrinsics, c.distance_m)
    assert line_spacing_m(fp.width_m, 0.7) == pytest.approx(409.2, rel=1e-9)
    # QGroundControl takes the front footprint as height_px * GSD (square pixels); the QX1's
    # pixels are 0.3 % taller than wide, so the sensor-height footprint is a little shorter.
    assert trigger_distance_m(3632 * 0.25, 0.7) == pytest.approx(272.4, rel=1e-12)
    assert trigger_distance_m(fp.height_m, 0.7) == pytest.approx(271.624, abs=1e-3)


def test_phantom4_fixed_height_for_4_273_mm():
    d = distance_from_gsd(P4, 0.004273)
    assert round(height_fixed(d), 1) == 10.0
    # by hand: 0.004273 m * 4000 px * 3.61 mm / 6.17 mm
    assert d == pytest.approx(0.004273 * 4000 * 3.61 / 6.17, rel=1e-12)


def test_seed_route_height_formulas_by_hand():
    # f = L tan a + D cos a with L = 20 m, a = 10 deg, D = 10 m: 3.52654 + 9.84808
    assert height_sloped(10.0, 20.0, math.radians(10.0)) == pytest.approx(13.37462, abs=1e-5)
    # f = D sin(pitch): D = 20 m at 30 deg below the horizon -> 10 m
    assert height_surround(20.0, math.radians(30.0)) == pytest.approx(10.0)
    assert height_surround(20.0, math.radians(90.0)) == pytest.approx(20.0)  # nadir: f = D
    assert height_sloped(10.0, 50.0, 0.0) == pytest.approx(10.0)  # flat ground: f = D


def test_height_range_limits_and_best():
    d = distance_from_gsd(P4, 0.01)  # 23.40 m
    r = plan_height_range(P4, HeightParams(gsd_max_m=0.01))
    assert r and r.best_m == pytest.approx(d) and r.low_m == pytest.approx(d / 2)
    assert "required GSD" in r.reason
    r = plan_height_range(P4, HeightParams(gsd_max_m=0.01, ceiling_m=20.0))
    assert r.best_m == 20.0 and "ceiling" in r.reason
    r = plan_height_range(P4, HeightParams(gsd_max_m=0.01, obstacle_height_m=15, clearance_m=5))
    assert r.low_m == 20.0 and r.high_m == pytest.approx(d)
    r = plan_height_range(P4, HeightParams(gsd_max_m=0.01, terrain_relief_m=3.0))
    assert r.high_m == pytest.approx(d - 3.0)
    r = plan_height_range(
        P4, HeightParams(gsd_max_m=0.01, route="surround", depression_rad=math.radians(30))
    )
    assert r.best_m == pytest.approx(d / 2)


def test_empty_height_range_is_falsy_with_reason():
    r = plan_height_range(P4, HeightParams(gsd_max_m=0.01, obstacle_height_m=30.0))
    assert not r
    assert "empty height range" in r.reason and "accepted" in r.reason


@pytest.mark.parametrize("bad", [-0.002, 0.0, math.nan, math.inf])
def test_bad_gsd_rejected(bad):
    with pytest.raises(ValueError, match="gsd_m must be a positive"):
        distance_from_gsd(P4, bad)


def test_speed_limits_by_hand():
    assert max_speed_for_blur(0.01, 0.001, 0.5) == pytest.approx(5.0)  # 0.5 px * 1 cm / 1 ms
    assert max_speed_for_interval(10.0, 2.0) == pytest.approx(5.0)
    with pytest.raises(ValueError):
        max_speed_for_blur(0.01, -1.0)


cams = st.builds(
    lambda w, f, fov: CameraIntrinsics(
        fx=f, fy=f * fov, cx=(w - 1) / 2, cy=(w * 3 // 4 - 1) / 2, width_px=w, height_px=w * 3 // 4
    ),
    st.integers(320, 8000),
    st.floats(200.0, 20000.0),
    st.floats(0.9, 1.1),
)


@given(cams, st.floats(1e-4, 1.0))
def test_gsd_distance_round_trip(cam, gsd):
    d = distance_from_gsd(cam, gsd)
    assert gsd_from_distance(cam, d) == pytest.approx(gsd, rel=1e-12)
    assert d == pytest.approx(gsd * cam.fx, rel=1e-9)


@given(cams, st.floats(0.1, 500.0), st.floats(1.0001, 3.0))
def test_footprint_grows_with_distance(cam, d, k):
    a, b = footprint_at(cam, d), footprint_at(cam, d * k)
    assert b.width_m > a.width_m and b.height_m > a.height_m
    assert b.width_m / a.width_m == pytest.approx(k)
    assert a.width_m == pytest.approx(gsd_from_distance(cam, d) * cam.width_px, rel=1e-9)


def test_nadir_ground_footprint_matches_formula():
    pose = world_from_camera((0.0, 0.0, 30.0), 0.0, -math.pi / 2)
    poly = ground_footprint(P4, pose)
    fp = footprint_at(P4, 30.0)
    assert np.allclose(poly[:, 2], 0.0)
    extent = np.ptp(poly[:, :2], axis=0)
    # heading east: image width across the track (north-south), height along it
    assert sorted(extent) == pytest.approx(sorted([fp.width_m, fp.height_m]), rel=1e-9)


def test_best_angle_region_below_is_nadir():
    r = best_shooting_angle(P4, AngleParams(height_m=20, speed_m_s=2, near_m=-3, far_m=3))
    assert r and r.pitch_rad == pytest.approx(-math.pi / 2)
    # nadir GSD over a region right below: h / fx across, h / fy along (20 / 2340.4, 20 / 2380.2)
    assert r.gsd_max_m == pytest.approx(20 / P4.fx, rel=0.01)
    assert r.gsd_min_m == pytest.approx(20 / P4.fy, rel=0.01)


def test_best_angle_region_ahead_is_steepest_in_frame():
    params = AngleParams(height_m=30, speed_m_s=5, near_m=20, far_m=60, width_m=20)
    r = best_shooting_angle(P4, params)
    assert r
    i = int(np.argmin(np.abs(r.pitches_rad - r.pitch_rad)))
    assert r.in_frame[i] and not r.in_frame[i - 1]  # one step steeper loses the near edge
    assert math.degrees(r.feasible_min_rad) <= math.degrees(r.pitch_rad) < -5
    # obliquity: the far edge is coarser than the near edge
    assert r.gsd_max_m > 2 * r.gsd_min_m
    finite = np.isfinite(r.worst_gsd_m)
    assert r.worst_gsd_m[finite].min() == pytest.approx(r.gsd_max_m)


def test_best_angle_infeasible_when_blur_too_high():
    r = best_shooting_angle(P4, AngleParams(height_m=10, speed_m_s=100, near_m=-2, far_m=2))
    assert not r and "blur" in r.reason

"""Orbit planning: Pix4D's circular-mission spacing, overlaps, levels, standoff, framing."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.planning.orbit import OrbitParams, plan_orbit
from orbitscan.io.cameras import find_camera

P4 = find_camera("phantom4").intrinsics


def _pixels_of(point, waypoint):
    cam_from_world = np.linalg.inv(
        world_from_camera(waypoint.position_in_world, waypoint.yaw, waypoint.gimbal_pitch)
    )
    return P4.project(transform_points(cam_from_world, [point]))[0]


@pytest.mark.parametrize(("step_deg", "shots"), [(5, 72), (10, 36), (15, 24), (20, 24), (45, 24)])
def test_pix4d_circular_mission_spacing(step_deg, shots):
    # Pix4D: one image every 5-15 degrees; coarser requests are capped at 15 degrees.
    p = plan_orbit(P4, OrbitParams(standoff_m=20, angle_step_rad=math.radians(step_deg)))
    assert p.route.photo_count == shots
    step = math.degrees(p.angle_step_rad)
    assert 5.0 <= step <= 15.0
    xy = p.route.positions[:, :2]
    ang = np.degrees(np.unwrap(np.arctan2(xy[:, 1], xy[:, 0])))
    assert np.allclose(np.diff(ang), step, atol=1e-6)


def test_side_overlap_spacing_by_hand():
    # Phantom 4, object radius 5 m, standoff 15 m: footprint width 15 * 4000 / 2340.36 = 25.637 m;
    # 80 % side overlap -> 5.127 m between shots on a 2 pi 20 = 125.66 m ring -> 25 shots (14.4°)
    p = plan_orbit(
        P4, OrbitParams(object_radius_m=5, standoff_m=15, side_overlap=0.8, angle_step_rad=None)
    )
    assert p.route.photo_count == 25
    assert math.degrees(p.angle_step_rad) == pytest.approx(14.4)
    assert p.path_length_m == pytest.approx(2 * math.pi * 20, rel=1e-4)


def test_standoff_from_gsd():
    p = plan_orbit(P4, OrbitParams(object_radius_m=4, gsd_m=0.002))
    assert p.standoff_m == pytest.approx(0.002 * P4.fx)
    r = np.hypot(*p.route.positions[:, :2].T)
    assert np.allclose(r, 4 + p.standoff_m, atol=1e-3)


def test_levels_auto_by_hand():
    # standoff 10 m: vertical footprint 10 * 3000 / 2380.2 = 12.604 m; 60 % overlap -> 5.04 m
    # bands; a 12 m object needs ceil(12 / 5.04) = 3 levels centred at 2, 6 and 10 m.
    p = plan_orbit(P4, OrbitParams(object_radius_m=3, standoff_m=10, object_height_m=12,
                                   levels="auto"))  # fmt: skip
    assert [lv.aim_z_m for lv in p.levels] == pytest.approx([2.0, 6.0, 10.0])
    assert [lv.altitude_m for lv in p.levels] == pytest.approx([2.0, 6.0, 10.0])
    assert all(lv.gimbal_pitch_rad == pytest.approx(0.0) for lv in p.levels)
    assert p.route.photo_count == 3 * 36


def test_low_band_pitches_down_from_min_altitude():
    p = plan_orbit(P4, OrbitParams(standoff_m=10, object_height_m=2, levels=1, min_altitude_m=3))
    (lv,) = p.levels
    assert lv.altitude_m == 3.0
    assert lv.gimbal_pitch_rad == pytest.approx(math.atan2(1.0 - 3.0, 10.0))


def test_top_cap_looks_at_the_top():
    p = plan_orbit(P4, OrbitParams(object_radius_m=4, standoff_m=8, object_height_m=10,
                                   levels=2, top_cap=True))  # fmt: skip
    cap = p.levels[-1]
    assert cap.cap and cap.altitude_m == pytest.approx(18.0) and cap.shots == 8
    top = np.array([0.0, 0.0, 10.0])
    for w in p.route.waypoints[-8:]:
        uv = _pixels_of(top, w)
        assert np.allclose(uv, [P4.cx, P4.cy], atol=1e-6)


def test_point_top_gets_one_nadir_shot():
    p = plan_orbit(P4, OrbitParams(standoff_m=8, object_height_m=10, top_cap=True))
    last = p.route.waypoints[-1]
    assert p.levels[-1].shots == 1 and last.gimbal_pitch == pytest.approx(-math.pi / 2)


def test_top_cap_ring_radius_follows_its_fraction():
    """A 4 m top: the cap ring flies at cap_radius_fraction x 4 m around the centre; with the
    point-top threshold above that it is one nadir shot instead."""
    base = dict(object_radius_m=4, standoff_m=8, object_height_m=10, top_cap=True, cap_shots=6)
    for fraction in (0.5, 0.25):
        p = plan_orbit(P4, OrbitParams(**base, cap_radius_fraction=fraction))
        cap = p.route.waypoints[-6:]
        assert p.levels[-1].cap and p.levels[-1].shots == 6
        for w in cap:
            assert math.hypot(*w.position_in_world[:2]) == pytest.approx(fraction * 4)
    point = plan_orbit(P4, OrbitParams(**base, point_top_fraction=0.3))  # 2 m < 0.3 x 8 m
    assert point.levels[-1].shots == 1


@settings(max_examples=40, deadline=None)
@given(
    radius=st.floats(0.0, 30.0),
    semi_minor=st.one_of(st.none(), st.floats(0.5, 30.0)),
    standoff=st.floats(2.0, 60.0),
    height=st.floats(0.0, 80.0),
    levels=st.one_of(st.just("auto"), st.integers(1, 4)),
    cx=st.floats(-100, 100),
    cy=st.floats(-100, 100),
    top_cap=st.booleans(),
)
def test_every_shot_sees_the_object_centre(radius, semi_minor, standoff, height, levels, cx, cy,
                                           top_cap):  # fmt: skip
    params = OrbitParams(
        shape="ellipse" if semi_minor is not None else "circle",
        center_xy=(cx, cy),
        object_radius_m=radius,
        object_semi_minor_m=semi_minor,
        rotation_rad=0.3,
        standoff_m=standoff,
        object_height_m=height,
        levels=levels,
        top_cap=top_cap,
        ceiling_m=150.0,  # the top cap of an 80 m object with 60 m standoff flies at 140 m
    )
    p = plan_orbit(P4, params)
    assert len(p.aim_points) == len(p.route.waypoints)
    for w, aim in zip(p.route.waypoints, p.aim_points, strict=True):
        assert aim[0] == pytest.approx(cx) and aim[1] == pytest.approx(cy)  # the object's axis
        uv = _pixels_of(aim, w)
        assert P4.in_image(uv[None, :])[0]
        assert np.allclose(uv, [P4.cx, P4.cy], atol=1e-6)  # and it is centred


L_SHAPE = [(0, 0), (30, 0), (30, 10), (10, 10), (10, 25), (0, 25)]


def test_concave_footprint_keeps_the_standoff_and_rounds_corners():
    p = plan_orbit(P4, OrbitParams(shape="polygon", standoff_m=6, side_overlap=0.7,
                                   angle_step_rad=None, object_height_m=5),
                   footprint=L_SHAPE)  # fmt: skip
    poly = Polygon(L_SHAPE)
    for w in p.route.waypoints:
        pt = Point(w.position_in_world[:2])
        # on the offset curve: exactly standoff from the nearest wall (rounded corners)
        assert poly.exterior.distance(pt) == pytest.approx(6.0, abs=0.02)
        assert not poly.contains(pt)
    # facing the wall: the aim point is standoff away along the heading
    for w, aim in zip(p.route.waypoints, p.aim_points, strict=True):
        d = aim[:2] - np.asarray(w.position_in_world[:2])
        assert np.linalg.norm(d) == pytest.approx(6.0, abs=0.02)
        assert math.atan2(d[1], d[0]) == pytest.approx(w.yaw, abs=1e-9)
    # the inner corner of the L: the path passes it at the standoff, not cut off
    inner = Point(10, 10)
    gaps = [inner.distance(Point(w.position_in_world[:2])) for w in p.route.waypoints]
    assert min(gaps) >= 6.0 - 0.02


def test_self_intersecting_footprint_is_rejected():
    bowtie = [(0, 0), (10, 10), (10, 0), (0, 10)]
    with pytest.raises(ValueError, match=r"not a valid polygon \(Self-intersection.*accepted"):
        plan_orbit(P4, OrbitParams(shape="polygon", standoff_m=5), footprint=bowtie)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"standoff_m": -1.0}, "standoff_m must be > 0"),
        ({}, "give standoff_m or gsd_m"),
        ({"standoff_m": 5, "levels": 0}, "levels must be 'auto' or an integer"),
        ({"standoff_m": 5, "shape": "square"}, "shape must be"),
        ({"standoff_m": 5, "cap_radius_fraction": 0.0}, "cap_radius_fraction must be in"),
        ({"standoff_m": 5, "point_top_fraction": 1.0}, "point_top_fraction must be in"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OrbitParams(**kwargs)

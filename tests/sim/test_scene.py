"""Scene files: defaults, geometry of the start view, marker layouts, errors with field and line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.io.cameras import find_camera
from orbitscan.sim.object_mesh import object_mesh_in_world
from orbitscan.sim.scene import load_scene, parse_scene, scene_names


def test_default_scene_is_the_papers_case() -> None:
    scene = load_scene()
    markers = scene.markers_in_world()
    assert scene.camera == "phantom4"
    assert markers.shape == (8, 3)
    np.testing.assert_allclose(markers[:, 2], scene.marker_radius_m)
    d = np.linalg.norm(markers[:, :2] - scene.object_centre_in_world[:2], axis=1)
    assert np.all(np.abs(d - 2.5) < 0.3)
    gaps = np.linalg.norm(markers[:, None, :2] - markers[None, :, :2], axis=2)
    gaps[np.eye(8, dtype=bool)] = np.inf
    assert gaps.min() >= scene.markers.min_spacing_m
    # the drone starts outside the ring, facing the object
    start = scene.start
    r = np.hypot(*(start.position_in_world[:2] - scene.object_centre_in_world[:2]))
    assert r == pytest.approx(scene.orbit_radius_m)
    assert r > d.max()
    to_obj = scene.object_centre_in_world[:2] - start.position_in_world[:2]
    assert math.atan2(to_obj[1], to_obj[0]) == pytest.approx(start.yaw)
    assert start.gimbal_pitch < 0


def test_start_view_holds_whole_sculpture_and_two_near_markers() -> None:
    scene = load_scene()
    k = find_camera(scene.camera).intrinsics
    st_ = scene.start
    cam_from_world = np.linalg.inv(
        world_from_camera(st_.position_in_world, st_.yaw, st_.gimbal_pitch)
    )
    verts, faces = object_mesh_in_world(scene)
    assert faces.max() < len(verts)
    assert np.ptp(verts[:, 2]) == pytest.approx(3.5, abs=0.01)
    uv = k.project(transform_points(cam_from_world, verts))
    assert k.in_image(uv, margin_px=20).all()
    muv = k.project(transform_points(cam_from_world, scene.markers_in_world()))
    bottom = k.in_image(muv) & (muv[:, 1] > k.height_px / 2)
    assert np.sum(bottom & (muv[:, 0] < k.cx)) >= 1
    assert np.sum(bottom & (muv[:, 0] > k.cx)) >= 1


def test_geodetic_origin_is_the_planners_dataclass() -> None:
    scene = parse_scene("[geodetic_origin]\nlat_deg = -33.5\n")
    assert scene.geodetic_origin == GeodeticOrigin(lat_deg=-33.5, lon_deg=9.2270, alt_m=120.0)
    with pytest.raises(ValueError, match="geodetic_origin.lon_deg"):
        parse_scene("[geodetic_origin]\nlon_deg = 200.0\n")


@pytest.mark.parametrize("name", scene_names())
def test_shipped_scenes_load(name: str) -> None:
    scene = load_scene(name)
    assert scene.markers_in_world().shape[1] == 3
    assert scene.object.height_m > 0


def test_ellipse_and_polygon_layouts() -> None:
    ell = parse_scene(
        "[markers]\nlayout = 'ellipse'\nsemi_axes_m = [3.0, 2.0]\njitter_m = 0.0\n"
    ).markers_in_world()
    assert np.abs(ell[:, 0]).max() == pytest.approx(3.0 * math.cos(math.pi / 8), abs=1e-9)
    assert np.all((ell[:, 0] / 3.0) ** 2 + (ell[:, 1] / 2.0) ** 2 == pytest.approx(1.0))
    poly = parse_scene(
        "[markers]\ncount = 4\nlayout = 'polygon'\njitter_m = 0.0\n"
        "polygon = [[-3, -3], [3, -3], [3, 3], [-3, 3]]\n"
    ).markers_in_world()
    assert np.all(np.isclose(np.abs(poly[:, :2]), 3.0).any(axis=1))


BAD = [
    ("[markers]\nradius_m = -1\n", "markers.radius_m", 2),
    ("name = 'x'\n\n[sun]\nelevation_deg = 0\n", "sun.elevation_deg", 4),
    ("[object]\nkind = 'sculpture'\nheigth_m = 3\n", "object.heigth_m", 3),
    ("[object]\nkind = 'pyramid'\n", "object.kind", 2),
    (
        "[[distractors]]\nkind = 'car'\nposition = [1, 2]\n[[distractors]]\nkind = 'boat'\n"
        "position = [0, 0]\n",
        "distractors.1.kind",
        5,
    ),
    ("[start]\nheight_m = 'high'\n", "start.height_m", 2),
    ("[markers]\nlayout = 'ellipse'\n", "markers", 1),
]


@pytest.mark.parametrize(("text", "field", "line"), BAD)
def test_bad_scene_names_field_and_line(text: str, field: str, line: int) -> None:
    with pytest.raises(ValueError) as err:
        parse_scene(text, source="s.toml")
    msg = str(err.value)
    assert f"s.toml:line {line}:" in msg
    assert field in msg


def test_invalid_toml_and_missing_file(tmp_path) -> None:
    with pytest.raises(ValueError, match="line 2"):
        parse_scene("[markers]\nradius_m = = 3\n")
    with pytest.raises(ValueError, match="does not exist"):
        load_scene(tmp_path / "nope.toml")


@settings(max_examples=30, deadline=None)
@given(
    pad=st.integers(min_value=0, max_value=5),
    value=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False),
)
def test_error_line_follows_the_key(pad: int, value: float) -> None:
    text = "# comment\n" * pad + f"[wind]\nfrom_deg = 10\nspeed_m_s = {value - 1.0!r}\n"
    with pytest.raises(ValueError, match=rf"line {pad + 3}: wind\.speed_m_s"):
        parse_scene(text)


def test_user_mesh_is_placed_on_the_ground_and_scaled(tmp_path) -> None:
    import trimesh

    blob = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    blob.apply_translation([5.0, 5.0, 1.0])
    blob.export(tmp_path / "blob.stl")
    (tmp_path / "s.toml").write_text(
        "[object]\nkind = 'mesh'\nmesh = 'blob.stl'\nheight_m = 3.0\ncentre = [1.0, 2.0]\n"
    )
    scene = load_scene(tmp_path / "s.toml")
    v, f = object_mesh_in_world(scene)
    assert len(f) == 320
    np.testing.assert_allclose(v.min(axis=0), [-0.5, 0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(v.max(axis=0), [2.5, 3.5, 3.0], atol=1e-6)
    (tmp_path / "bad.toml").write_text("[object]\nkind = 'mesh'\nmesh = 'nope.obj'\n")
    with pytest.raises(ValueError, match="object.mesh"):
        object_mesh_in_world(load_scene(tmp_path / "bad.toml"))


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("geodetic_origin", "alt_m", "1e9"),
        ("geodetic_origin", "alt_m", "nan"),
        ("markers", "jitter_m", "1e300"),
        ("markers", "distance_m", "inf"),
        ("start", "orbit_radius_m", "1e6"),
        ("start", "bearing_deg", "nan"),
        ("sun", "azimuth_deg", "1e9"),
        ("object", "centre", "[1e300, 0.0]"),
    ],
)
def test_out_of_range_scene_values_are_refused_by_name(tmp_path, table, key, value):
    p = tmp_path / "s.toml"
    p.write_text(f'name = "x"\ncamera = "phantom4"\n[{table}]\n{key} = {value}\n')
    with pytest.raises(ValueError, match=rf"{table}\.{key}"):
        load_scene(str(p))

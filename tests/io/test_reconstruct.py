"""Reconstruction: alignment maths, surface scoring, pair lists, bad run folders, and a small
orbit rendered with MuJoCo that must register completely and align within tolerance."""

from __future__ import annotations

import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.camera import CameraSpec
from orbitscan.core.frames import world_from_camera
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.telemetry import GroundTruth, Photo, Telemetry
from orbitscan.io.dataset import DatasetWriter
from orbitscan.io.reconstruct import (
    ReconstructionReport,
    ReconstructParams,
    align_similarity,
    find_images,
    level_pairs,
    levels_by_height,
    name_ranges,
    orbit_pairs,
    read_focal_prior,
    reconstruct_run,
    score_against_mesh,
)

os.environ.setdefault("MUJOCO_GL", "egl")

# A small camera whose 320x240 stills give fx = 277 px (60 deg vertical field of view).
TEST_CAMERA = CameraSpec(
    key="test320",
    name="test camera",
    make="orbitscan",
    model="test320",
    sensor_width_mm=6.4,
    sensor_height_mm=4.8,
    focal_mm=5.5426,
    width_px=320,
    height_px=240,
)
BOX_HALF = (0.5, 0.4, 0.6)
BOX_YAW = math.radians(20.0)


def _noise_texture(size: int, seed: int) -> np.ndarray:
    """Colour noise at three scales so features exist at the rendered pixel scale."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.zeros((size, size, 3), np.float32)
    for s, w in ((8, 0.5), (32, 0.3), (128, 0.2)):
        n = rng.random((size // s + 2, size // s + 2, 3)).astype(np.float32)
        big = cv2.resize(n, (size + 2 * s, size + 2 * s), interpolation=cv2.INTER_CUBIC)
        img += w * big[s : s + size, s : s + size]
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def make_orbit_run(
    run_dir: Path,
    *,
    n_images: int = 16,
    radius_m: float = 3.0,
    height_m: float = 2.0,
    plain_ground: bool = False,
    levels: tuple[float, ...] | None = None,
) -> Path:
    """Render an orbit around a textured box on textured ground (``plain_ground``: one flat
    grey, nothing to match on it) and write it as a dataset with ground truth (poses.csv truth
    columns, truth/object.ply)."""
    import mujoco
    import trimesh
    from PIL import Image

    w, h = TEST_CAMERA.width_px, TEST_CAMERA.height_px
    k = TEST_CAMERA.intrinsics
    fovy = math.degrees(2 * math.atan(h / 2 / k.fy))
    assets = run_dir / "_assets"
    assets.mkdir(parents=True, exist_ok=True)
    # Six different faces (a single-image cube texture would repeat one face six times, and
    # repeated structure makes opposite views match wrongly), and a ground that does not tile.
    cell = 256
    faces = np.zeros((3 * cell, 4 * cell, 3), np.uint8)
    for n, (r, c) in enumerate(((0, 1), (1, 0), (1, 1), (1, 2), (1, 3), (2, 1))):
        faces[r * cell : (r + 1) * cell, c * cell : (c + 1) * cell] = _noise_texture(cell, 10 + n)
    Image.fromarray(faces).save(assets / "obj.png")
    Image.fromarray(_noise_texture(1024, 2)).save(assets / "gnd.png")
    bx, by, bz = BOX_HALF
    gnd_material = (
        '<material name="m_gnd" rgba="0.5 0.5 0.5 1" specular="0"/>'
        if plain_ground
        else '<material name="m_gnd" texture="t_gnd" texrepeat="1 1" specular="0"/>'
    )
    xml = f"""<mujoco><asset>
<texture name="t_obj" type="cube" file="{assets / "obj.png"}" gridsize="3 4"
 gridlayout=".U..LFRB.D.."/>
<texture name="t_gnd" type="2d" file="{assets / "gnd.png"}"/>
<material name="m_obj" texture="t_obj" specular="0" shininess="0"/>
{gnd_material}
</asset>
<visual><global offwidth="{w}" offheight="{h}"/>
<headlight ambient="0.6 0.6 0.6" diffuse="0 0 0" specular="0 0 0"/></visual>
<worldbody>
<light directional="true" dir="-0.3 -0.2 -1" diffuse="0.5 0.5 0.5" specular="0 0 0"
 castshadow="false"/>
<geom type="plane" size="5 5 0.1" material="m_gnd"/>
<geom type="box" size="{bx} {by} {bz}" pos="0 0 {bz}" euler="0 0 {math.degrees(BOX_YAW)}"
 material="m_obj"/>
<camera name="c" pos="0 0 5" fovy="{fovy}"/>
</worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, h, w)
    origin = GeodeticOrigin(lat_deg=45.4781, lon_deg=9.2273, alt_m=120.0)
    start = datetime(2026, 6, 1, 9, 0, 0, tzinfo=UTC)
    writer = DatasetWriter(run_dir, camera=TEST_CAMERA, origin=origin, start_utc=start)
    shots = [(h_m, i) for h_m in (levels or (height_m,)) for i in range(n_images)]
    for j, (level_m, i) in enumerate(shots):
        pitch = -math.atan2(level_m - bz, radius_m)
        a = 2 * math.pi * i / n_images
        p = np.array([radius_m * math.cos(a), radius_m * math.sin(a), level_m])
        yaw = a + math.pi
        t = world_from_camera(p, yaw, pitch)
        quat = np.zeros(4)
        # MuJoCo cameras look along -z with +y up: flip y and z of the optical frame.
        mujoco.mju_mat2Quat(quat, (t[:3, :3] @ np.diag([1.0, -1.0, -1.0])).flatten())
        model.cam_pos[0] = p
        model.cam_quat[0] = quat
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera="c")
        image = renderer.render().copy()
        # The drone's own estimate is off by a few centimetres, as a GNSS fix would be.
        p_est = p + np.random.default_rng(j).normal(0.0, 0.03, 3)
        tel = Telemetry(
            t_s=2.0 * j,
            position_in_world=p_est,
            velocity_in_world=np.zeros(3),
            yaw=yaw,
            gimbal_pitch=pitch,
        )
        writer.add(
            Photo(
                image=image,
                t_s=tel.t_s,
                intrinsics=k,
                telemetry=tel,
                exposure_s=1 / 1000,
                truth=GroundTruth(world_from_camera=t),
            )
        )
    writer.close()
    renderer.close()
    box = trimesh.creation.box(extents=[2 * bx, 2 * by, 2 * bz])
    box.apply_transform(
        trimesh.transformations.compose_matrix(angles=[0, 0, BOX_YAW], translate=[0, 0, bz])
    )
    (run_dir / "truth").mkdir(exist_ok=True)
    box.export(run_dir / "truth" / "object.ply")
    return run_dir


@pytest.fixture(scope="module")
def orbit_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_orbit_run(tmp_path_factory.mktemp("orbit"))


def test_small_orbit_registers_and_aligns(orbit_run: Path) -> None:
    stages: set[str] = set()
    report = reconstruct_run(
        orbit_run,
        ReconstructParams(max_num_features=2000, overlap=4),
        progress=lambda stage, done, total: stages.add(stage),
    )
    assert {"features", "matching", "mapping", "evaluation"} <= stages
    assert report.images_total == 16
    assert report.images_registered == 16, report.problems
    assert report.models == 1
    assert bool(report)
    assert report.reprojection_error_px < 1.0
    assert report.points > 500
    assert report.mean_track_length > 2.0
    # Truth: centres within 0.5 % of the 3 m radius (~1.5 cm at 320 px, 1.1 cm per pixel).
    assert report.camera_rmse_pct_radius is not None
    assert report.camera_rmse_pct_radius < 0.5
    assert report.alignment_scale is not None and report.alignment_scale > 0
    assert report.object_points and report.object_points > 100
    assert report.accuracy_frac_within_1cm is not None and report.accuracy_frac_within_1cm > 0.7
    assert report.completeness_frac is not None and 0.0 < report.completeness_frac <= 1.0
    colmap = orbit_run / "colmap"
    saved = json.loads((colmap / "report.json").read_text())
    for key in (
        "images_total",
        "images_registered",
        "models",
        "reprojection_error_px",
        "points",
        "mean_track_length",
        "wall_s",
        "camera_rmse_m",
        "camera_rmse_pct_radius",
        "accuracy_frac_within_1cm",
        "completeness_frac",
    ):
        assert saved[key] is not None, key
    assert saved["images_registered"] == 16
    import pycolmap

    rec = pycolmap.Reconstruction()
    rec.read_binary(str(orbit_run / report.outputs["model"]))
    assert rec.num_reg_images() == 16
    # The saved model holds exactly the points the report counts, and each obeys the rule.
    assert report.points == rec.num_points3D() < report.points_mapped
    centres = {i: np.asarray(rec.image(i).projection_center()) for i in rec.reg_image_ids()}
    for p in rec.points3D.values():
        assert p.track.length() >= report.min_track_length == 3
        assert p.error <= report.max_point_error_px == 1.0
        rays = np.array([centres[e.image_id] - p.xyz for e in p.track.elements])
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        widest = math.degrees(math.acos(float(np.clip((rays @ rays.T).min(), -1.0, 1.0))))
        assert widest >= report.min_tri_angle_deg - 1e-6
    assert report.accuracy_frac_within_1cm_mapped is not None
    assert report.object_points_mapped is not None
    assert report.object_points_mapped >= report.object_points
    ply = (colmap / "cloud.ply").read_bytes()
    assert ply.startswith(b"ply\n") and f"element vertex {report.points}".encode() in ply
    assert (colmap / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert 'id="reconstruction"' in (colmap / "report.html").read_text()


def test_two_levels_are_one_model_from_the_recorded_poses(tmp_path: Path) -> None:
    # two rings 1.6 m apart: "auto" triangulates from the flight's poses (colmap_priors/) and
    # adjusts them; every image registered in one model where the cameras flew
    run = make_orbit_run(tmp_path / "two", n_images=12, levels=(1.4, 3.0))
    params = ReconstructParams(max_num_features=2000, overlap=3, level_gap_m=1.0)
    report = reconstruct_run(run, params)
    assert report.images_total == 24
    assert report.models == 1 and report.images_registered == 24, report.problems
    assert report.camera_rmse_pct_radius is not None and report.camera_rmse_pct_radius < 1.0
    pairs = (run / "colmap" / "pairs.txt").read_text().split("\n")
    assert "IMG_0001.jpg IMG_0013.jpg" in pairs  # each photo with the one above it
    assert "IMG_0001.jpg IMG_0012.jpg" in pairs  # the first ring closes on its own
    assert "IMG_0001.jpg IMG_0022.jpg" not in pairs  # no wrap from the top ring to the first
    with pytest.raises(ValueError, match="mapper"):
        ReconstructParams(mapper="global")


def test_dropped_images_are_named(orbit_run: Path, tmp_path: Path) -> None:
    """Images that share nothing with the orbit do not register and are named in the report."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(orbit_run / "images", run / "images")
    for name in ("IMG_0017.jpg", "IMG_0018.jpg"):
        src = run / "images" / "IMG_0001.jpg"
        from PIL import Image

        with Image.open(src) as im:
            exif = im.getexif()
            noise = np.random.default_rng(len(name)).integers(0, 255, (240, 320, 3), np.uint8)
            Image.fromarray(noise).save(run / "images" / name, exif=exif)
    report = reconstruct_run(run, ReconstructParams(max_num_features=1500, overlap=3))
    assert not report
    assert {"IMG_0017.jpg", "IMG_0018.jpg"} <= set(report.unregistered)
    assert any("IMG_0017.jpg" in p for p in report.problems)
    assert report.suggestions
    assert report.camera_rmse_m is None  # no poses.csv copied: no truth


@pytest.fixture(scope="module")
def plain_orbit_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_orbit_run(tmp_path_factory.mktemp("plain"), n_images=32, plain_ground=True)


def test_orbit_with_gaps_splits_and_says_so(plain_orbit_run: Path, tmp_path: Path) -> None:
    """Only the box can be matched (the ground is plain: the textured ground of ``orbit_run``
    links even opposite views). The whole 32-image orbit makes one model; two arcs of 7 images
    on opposite corners of the box (the rest of the orbit missing) see different faces, so
    COLMAP makes two models, and the report names both groups and what to do."""
    import shutil

    params = ReconstructParams(max_num_features=1500, overlap=3)
    whole = reconstruct_run(plain_orbit_run, params)
    assert whole and whole.model_sizes == [32], whole.problems
    run = tmp_path / "gappy"
    (run / "images").mkdir(parents=True)
    kept = [f"IMG_{i:04d}.jpg" for i in (*range(2, 9), *range(18, 25))]
    for name in kept:
        shutil.copy(plain_orbit_run / "images" / name, run / "images" / name)
    shutil.copy(plain_orbit_run / "poses.csv", run / "poses.csv")
    shutil.copytree(plain_orbit_run / "truth", run / "truth")
    (run / "report.html").write_text("<html><body><h1>flight</h1></body></html>")
    report = reconstruct_run(run, params)
    assert not report
    assert report.models == 2, report.problems
    arcs = [set(kept[:7]), set(kept[7:])]
    main_first = report.model_images[0][0].split("-")[0]
    main_arc = next(arc for arc in arcs if main_first in arc)
    assert all(size >= 3 for size in report.model_sizes)
    # Each model lies within one arc, and the main one is what counts as registered.
    for ranges, size in zip(report.model_images, report.model_sizes, strict=True):
        first, last = ranges[0].split("-")[0], ranges[-1].split("-")[-1]
        assert any({first, last} <= arc for arc in arcs), ranges
        ends = [(r.split("-")[0], r.split("-")[-1]) for r in ranges]
        assert sum(int(b[4:8]) - int(a[4:8]) + 1 for a, b in ends) == size
    assert report.images_registered == report.model_sizes[0]
    assert set(report.unregistered) >= (arcs[0] | arcs[1]) - main_arc
    split = next(p for p in report.problems if "split into 2 separate models" in p)
    for ranges in report.model_images:
        assert all(r in split for r in ranges)
    missing = next(p for p in report.problems if "not in the main model" in p)
    assert name_ranges(report.unregistered) == missing.split(": ", 1)[1].split(" (")[0].split(", ")
    assert any("more photos per round" in s and "slower" in s for s in report.suggestions)
    # The main model is still measured against the truth, and the run's page says what failed.
    assert report.camera_rmse_m is not None
    page = (run / "report.html").read_text()
    assert "Reconstruction (COLMAP): incomplete" in page
    assert "split into 2 separate models" in page
    saved = json.loads((run / "colmap" / "report.json").read_text())
    assert saved["models"] == 2 and saved["unregistered"] == report.unregistered


def test_no_images(tmp_path: Path) -> None:
    (tmp_path / "images").mkdir()
    with pytest.raises(ValueError, match="no JPEG images"):
        find_images(tmp_path)
    with pytest.raises(ValueError, match="does not exist"):
        find_images(tmp_path / "nope")


def test_corrupt_and_exifless_jpegs(tmp_path: Path) -> None:
    from PIL import Image

    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 this is not a jpeg")
    with pytest.raises(ValueError, match=r"bad\.jpg: not a readable JPEG"):
        read_focal_prior(bad)
    plain = tmp_path / "plain.jpg"
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(plain)
    with pytest.raises(ValueError, match=r"plain\.jpg: no EXIF focal length"):
        read_focal_prior(plain)
    (tmp_path / "images").mkdir()
    plain.rename(tmp_path / "images" / "IMG_0001.jpg")
    with pytest.raises(ValueError, match="no EXIF focal"):
        reconstruct_run(tmp_path)


def test_focal_prior_from_writer(orbit_run: Path) -> None:
    prior = read_focal_prior(orbit_run / "images" / "IMG_0001.jpg")
    assert prior.focal_px == pytest.approx(TEST_CAMERA.intrinsics.fx, rel=1e-4)
    assert (prior.width_px, prior.height_px) == (320, 240)


def test_focal_prior_non_square_pixels(tmp_path: Path) -> None:
    """The Phantom 4 database entry (6.17 x 4.55 mm, 4000 x 3000 px) has fy/fx = 1.017: EXIF
    keeps both, so the reconstruction can pick a two-focal camera model."""
    from orbitscan.io.cameras import find_camera

    spec = find_camera("phantom4")
    k = spec.intrinsics.scaled(400, 300)
    tel = Telemetry(t_s=0.0, position_in_world=np.zeros(3), velocity_in_world=np.zeros(3), yaw=0.0)
    origin = GeodeticOrigin(lat_deg=45.0, lon_deg=9.0)
    with DatasetWriter(tmp_path, camera=spec, origin=origin) as w:
        path = w.add(
            Photo(
                image=np.zeros((300, 400, 3), np.uint8),
                t_s=0.0,
                intrinsics=k,
                telemetry=tel,
                exposure_s=0.001,
            )
        )
    prior = read_focal_prior(path)
    assert prior.focal_px == pytest.approx(k.fx, rel=1e-4)
    assert prior.focal_y_px == pytest.approx(k.fy, rel=1e-4)


def test_params_validated() -> None:
    with pytest.raises(ValueError, match="matcher"):
        ReconstructParams(matcher="vocab")
    with pytest.raises(ValueError, match="max_image_size"):
        ReconstructParams(max_image_size=50)
    with pytest.raises(ValueError, match="camera_model"):
        ReconstructParams(camera_model="FISHEYE")
    with pytest.raises(ValueError, match="sift_first_octave"):
        ReconstructParams(sift_first_octave=-2)
    with pytest.raises(ValueError, match="ba_global_growth"):
        ReconstructParams(ba_global_growth=1.0)
    with pytest.raises(ValueError, match="ba_global_max_refinements"):
        ReconstructParams(ba_global_max_refinements=0)


def test_orbit_pairs_close_the_loop() -> None:
    names = [f"IMG_{i:04d}.jpg" for i in range(1, 21)]
    pairs = orbit_pairs(names, overlap=3)
    assert len(pairs) == 20 * 3
    assert ("IMG_0001.jpg", "IMG_0020.jpg") in pairs  # last meets first
    assert len(set(pairs)) == len(pairs)
    # Two stacked rings: spatial neighbours link ring 1 image k with ring 2 image k.
    pos = {
        n: np.array([math.cos(i % 10), math.sin(i % 10), 0.5 * (i // 10)])
        for i, n in enumerate(names)
    }
    linked = orbit_pairs(names, overlap=1, positions=pos, spatial_neighbours=3)
    assert ("IMG_0001.jpg", "IMG_0011.jpg") in linked


def test_level_pairs_close_each_ring_and_link_it_to_the_ring_above() -> None:
    # three rings of 24 photos 7 m apart on a 15 m circle (the tower's spacing), each ring
    # starting where the climb left the one below
    names = [f"IMG_{i:04d}.jpg" for i in range(1, 73)]
    step = 2 * math.pi / 24
    pos = {
        n: np.array(
            [15 * math.cos(step * (i % 24)), 15 * math.sin(step * (i % 24)), 6.0 + 7 * (i // 24)]
        )
        for i, n in enumerate(names)
    }
    pairs = level_pairs(names, pos, overlap=2, across=2, gap_m=2.0, spatial_neighbours=3)
    assert len(set(pairs)) == len(pairs)
    assert ("IMG_0001.jpg", "IMG_0024.jpg") in pairs  # ring 1's last meets its first
    assert ("IMG_0025.jpg", "IMG_0048.jpg") in pairs
    assert ("IMG_0001.jpg", "IMG_0072.jpg") not in pairs  # no wrap from the top ring to the first
    # every photo meets the photo straight above it
    for i in range(48):
        assert (names[i], names[i + 24]) in pairs
    # one level: the orbit's own pairs
    ring = names[:24]
    one = level_pairs(ring, {n: pos[n] for n in ring}, overlap=2, across=2, gap_m=2.0)
    assert sorted(one) == sorted(orbit_pairs(ring, overlap=2))
    assert levels_by_height(np.array([6.0, 13.0, 6.1, 20.0]), 2.0).tolist() == [0, 1, 0, 2]


@settings(max_examples=50, deadline=None)
@given(
    scale=st.floats(0.05, 20.0),
    angles=st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)),
    shift=st.tuples(*[st.floats(-100, 100)] * 3),
    seed=st.integers(0, 1000),
)
def test_similarity_recovers_transform(
    scale: float, angles: tuple[float, float, float], shift: tuple[float, float, float], seed: int
) -> None:
    from scipy.spatial.transform import Rotation

    r = Rotation.from_euler("zyx", angles).as_matrix()
    src = np.random.default_rng(seed).normal(size=(12, 3)) * 5
    dst = scale * src @ r.T + np.array(shift)
    sim = align_similarity(src, dst)
    assert sim
    assert sim.scale == pytest.approx(scale, rel=1e-9)
    assert np.allclose(sim.rotation, r, atol=1e-9)
    assert np.allclose(sim.apply(src), dst, atol=1e-7 * max(1.0, scale))


def test_similarity_failures_are_falsy() -> None:
    assert not align_similarity(np.zeros((2, 3)), np.zeros((2, 3)))
    line = np.outer(np.arange(5.0), [1.0, 0.0, 0.0])
    assert "collinear" in align_similarity(line, line).reason


def test_score_against_mesh_by_construction() -> None:
    import trimesh

    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    box.apply_translation([0, 0, 0.5])
    rng = np.random.default_rng(3)
    on, faces = trimesh.sample.sample_surface(box, 4000, seed=1)
    on, normals = np.asarray(on), box.face_normals[faces]
    seen = on[:, 2] > 0.05  # what a camera sees: not the face on the ground
    on, normals = on[seen], normals[seen]
    off = on[:500] + 0.04 * normals[:500]  # 4 cm out along the face normal
    ground = np.c_[rng.uniform(-3, 3, (300, 2)), np.zeros(300)]
    score = score_against_mesh(np.vstack([on, off, ground]), box, tolerance_m=0.01)
    # The ground is not the object; the offset points are exactly 4 cm off.
    assert score.object_points == len(on) + len(off)
    assert score.accuracy_frac == pytest.approx(len(on) / (len(on) + len(off)), abs=1e-9)
    assert score.median_error_m < 1e-6
    # ~4000 points on 6 m^2: 1 cm discs cover a few percent of the area, and the bottom face none.
    assert 0.0 < score.completeness_frac < 0.5


def _render_sim_orbit():  # the SimWorld orbit renderer of benchmarks/reconstruct.py
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "reconstruct.py"
    spec = importlib.util.spec_from_file_location("_orbitscan_bench_reconstruct", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.render_orbit_run


@pytest.mark.slow
def test_sim_sculpture_orbit(tmp_path: Path) -> None:
    """16 low-resolution images of the default sculpture scene through the simulator."""
    run = _render_sim_orbit()(tmp_path / "sim", n_images=16, size=(400, 300))
    report = reconstruct_run(run, ReconstructParams(max_num_features=2500, overlap=4))
    assert report.images_registered == 16, report.problems
    assert report.models == 1
    assert report.reprojection_error_px < 0.8
    assert report.camera_rmse_pct_radius is not None and report.camera_rmse_pct_radius < 0.5
    # At 400x300 one pixel spans ~1.8 cm on the sculpture (seen: median 4.7 mm, 78 % within 1 cm).
    assert report.object_points is not None and report.object_points > 50
    assert report.median_point_error_m is not None and report.median_point_error_m < 0.01
    assert report.accuracy_frac_within_1cm is not None and report.accuracy_frac_within_1cm > 0.5


def _fake_report(registered: int = 12, **kw: object) -> ReconstructionReport:
    fields: dict[str, object] = dict(
        images_total=12,
        images_registered=registered,
        models=1,
        model_sizes=[registered],
        unregistered=[],
        reprojection_error_px=0.5,
        points=1000,
        mean_track_length=4.0,
        wall_s=10.0,
        stage_wall_s={"features": 1.0},
        matcher="sequential",
        pairs=48,
        focal_prior_px=900.0,
        focal_px=900.0,
        problems=[],
        suggestions=[],
    )
    fields.update(kw)
    return ReconstructionReport(**fields)  # type: ignore[arg-type]


def test_section_embedded_in_run_report(tmp_path: Path) -> None:
    from orbitscan.io.reconstruct.section import SECTION_BEGIN, SECTION_END, embed_in_run_report

    page = tmp_path / "report.html"
    head = "<!doctype html><html><body><h1>Flight report</h1><table><tr><td>x</td></tr></table>"
    page.write_text(head + "</body></html>", encoding="utf-8")
    assert embed_in_run_report(page, _fake_report(points=1234))
    text = page.read_text(encoding="utf-8")
    assert text.startswith(head)  # the flight report is kept as written
    assert text.endswith("</body></html>")
    assert text.count(SECTION_BEGIN) == 1 and text.count(SECTION_END) == 1
    assert text.index(SECTION_BEGIN) < text.index('id="reconstruction"') < text.index(SECTION_END)
    assert "<td>1234</td>" in text
    # A second reconstruction replaces the section instead of adding one.
    assert embed_in_run_report(page, _fake_report(points=777, registered=9))
    again = page.read_text(encoding="utf-8")
    assert again.startswith(head) and again.endswith("</body></html>")
    assert again.count(SECTION_BEGIN) == 1 and again.count('id="reconstruction"') == 1
    assert "<td>777</td>" in again and "<td>1234</td>" not in again
    assert "incomplete" in again  # 9 of 12 registered


def test_section_without_body_tag_or_page(tmp_path: Path) -> None:
    from orbitscan.io.reconstruct.section import SECTION_BEGIN, embed_in_run_report

    page = tmp_path / "report.html"
    page.write_text("<h1>partial page</h1>", encoding="utf-8")
    assert embed_in_run_report(page, _fake_report())
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<h1>partial page</h1>\n" + SECTION_BEGIN)
    missing = tmp_path / "none" / "report.html"
    assert not embed_in_run_report(missing, _fake_report())
    assert not missing.exists()

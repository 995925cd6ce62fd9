"""The dense model: TSDF fusion of exact depth maps of a sphere, and a small rendered orbit of a
textured box (sparse + dense) whose mesh must lie on the true box and load back as .ply and
.glb; the report's 3D view drawn by headless Chromium; bad input and failed stages."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_reconstruct import make_orbit_run

from orbitscan.io.reconstruct import ReconstructParams, reconstruct_run
from orbitscan.io.reconstruct.dense import DenseParams, dense_params_for, run_dense
from orbitscan.io.reconstruct.dense.tsdf import TsdfVolume, extract_mesh, integrate
from orbitscan.io.reconstruct.score import distances_to_mesh

CHROMIUM = Path("/usr/bin/chromium")

# A 24-image 320x240 box orbit: ~1.1 cm per pixel at 3 m, 15 deg between views (at 22.5 deg,
# 16 images, semi-global matching found a depth for only 4 % of the pixels of a pair).
SMALL = dict(
    max_image_size=0,
    voxel_m=0.015,
    pair_angles_deg=(15.0,),
    check_angle_deg=20.0,
    min_views_agree=1,
    target_faces=20_000,
    pair_agree_frac=0.01,
)


def _look_at(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cam_from_world (rotation, translation), camera z towards ``target``, world z up."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z])
    return rot, -rot @ eye


def test_tsdf_of_exact_sphere_depths() -> None:
    """Depth maps of a 0.5 m sphere from 12 cameras on a ring fuse into a mesh on the sphere
    within a third of a voxel."""
    k = np.array([[200.0, 0, 80], [0, 200.0, 60], [0, 0, 1]])
    radius, voxel = 0.5, 0.02
    vol = TsdfVolume.over_box(np.full(3, -0.7), np.full(3, 0.7), voxel, 4 * voxel, 4 * voxel)
    v, u = np.mgrid[0:120, 0:160].astype(float)
    rays = np.stack([(u - 80) / 200, (v - 60) / 200, np.ones_like(u)], axis=-1)
    for i in range(12):
        a = 2 * math.pi * i / 12
        eye = np.array([3 * math.cos(a), 3 * math.sin(a), 1.0])
        rot, trans = _look_at(eye, np.zeros(3))
        d = rays @ rot  # world directions (unnormalised, unit camera z)
        # |eye + t d| = r: t^2 |d|^2 + 2 t eye.d + |eye|^2 - r^2 = 0
        a2, b2, c2 = np.sum(d * d, -1), 2 * d @ eye, eye @ eye - radius**2
        disc = b2**2 - 4 * a2 * c2
        t = np.where(disc > 0, (-b2 - np.sqrt(np.maximum(disc, 0))) / (2 * a2), 0.0)
        integrate(vol, rot, trans, k, t.astype(np.float32))
    verts, faces = extract_mesh(vol, min_weight=1.0)
    assert len(faces) > 500
    err = np.abs(np.linalg.norm(verts, axis=1) - radius)
    assert np.percentile(err, 95) < voxel / 3, np.percentile(err, 95)


@pytest.fixture(scope="module")
def dense_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = make_orbit_run(tmp_path_factory.mktemp("dense"), n_images=24)
    (run / "report.html").write_text("<html><body><h1>flight</h1></body></html>")
    report = reconstruct_run(
        run,
        ReconstructParams(max_num_features=2000, overlap=4),
        dense=DenseParams(quality="draft", **SMALL),
    )
    assert report.sparse_complete, report.problems
    assert report.dense is not None
    assert report, report.dense["problems"]
    return run


def test_mesh_lies_on_the_true_box(dense_run: Path) -> None:
    import trimesh

    d = json.loads((dense_run / "model" / "report.json").read_text())
    assert d["failed_stage"] is None and d["faces"] > 1000
    assert d["scale_source"].startswith("GPS")
    mesh = trimesh.load(dense_run / "model" / "mesh.ply", force="mesh")
    truth = trimesh.load(dense_run / "truth" / "object.ply", force="mesh")
    assert len(mesh.faces) == d["faces"]
    # The mesh is in the world frame fixed by the drone's (noisy, 3 cm) positions.
    dist = distances_to_mesh(np.asarray(mesh.vertices), truth)
    assert np.median(dist) < 0.02, np.median(dist)
    assert np.mean(dist < 0.04) > 0.85, np.mean(dist < 0.04)
    # No ground in the model: nothing below the ground plane + clearance, nothing far out.
    assert np.asarray(mesh.vertices)[:, 2].min() > 0.0
    assert np.linalg.norm(np.asarray(mesh.vertices)[:, :2], axis=1).max() < 1.2
    # Coloured from the photos (the box is noise-textured: colours vary).
    rgb = np.asarray(mesh.visual.vertex_colors)[:, :3].astype(float)
    assert rgb.std(axis=0).min() > 10
    # measured: 97 % / 92 % within 1 cm (in the truth frame)
    assert d["truth"]["accuracy_1cm"] > 0.85 and d["truth"]["completeness_1cm"] > 0.75


def test_glb_and_points_load_back(dense_run: Path) -> None:
    import trimesh

    scene = trimesh.load(dense_run / "model" / "mesh.glb")
    glb = scene.to_geometry() if hasattr(scene, "to_geometry") else scene.dump(concatenate=True)
    ply = trimesh.load(dense_run / "model" / "mesh.ply", force="mesh")
    assert len(glb.faces) == len(ply.faces)
    # glTF is y up: the box's height (world z) is the glb's y extent.
    assert glb.extents[1] == pytest.approx(ply.extents[2], rel=1e-4)
    assert np.asarray(glb.visual.vertex_colors).shape[0] == len(glb.vertices)
    pts = trimesh.load(dense_run / "model" / "points.ply")
    assert (
        len(pts.vertices) == json.loads((dense_run / "model" / "report.json").read_text())["points"]
    )


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed")
def test_report_page_draws_the_model(dense_run: Path, tmp_path: Path) -> None:
    """The run's report.html, opened from the file (offline, no server), loads the .glb bytes
    and draws them with WebGL; the screenshot is kept in the test's folder."""
    from playwright.sync_api import sync_playwright

    page_html = (dense_run / "report.html").read_text()
    assert 'id="orbitscan-model"' in page_html and "http" not in page_html.split("<body>")[1]
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM), args=["--headless", "--no-sandbox"]
        )
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 1400})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.route("http*://**", lambda route: route.abort())  # offline: nothing from a network
            page.goto((dense_run / "report.html").as_uri())
            page.wait_for_function(
                "['drawn', 'error'].includes(document.getElementById('orbitscan-model').dataset.state)",
                timeout=30_000,
            )
            canvas = page.locator("#orbitscan-model")
            assert canvas.get_attribute("data-state") == "drawn", canvas.get_attribute("data-error")
            tris = int(canvas.get_attribute("data-triangles") or 0)
            assert tris == json.loads((dense_run / "model" / "report.json").read_text())["faces"]
            shot = tmp_path / "model_view.png"
            canvas.screenshot(path=str(shot))
            drag = canvas.bounding_box()
            assert drag is not None
            page.mouse.move(drag["x"] + 300, drag["y"] + 300)
            page.mouse.down()
            page.mouse.move(drag["x"] + 420, drag["y"] + 330)
            page.mouse.up()
            canvas.screenshot(path=str(tmp_path / "model_view_turned.png"))
            assert not errors, errors
            _served_page_fetches_the_glb(browser, dense_run)
        finally:
            browser.close()
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    background = np.array([237, 240, 245])
    drawn = np.abs(img - background).sum(axis=2) > 30
    assert 0.03 < drawn.mean() < 0.9, drawn.mean()  # the model covers part of the view
    orange = (img[..., 0] > 200) & (img[..., 1] > 80) & (img[..., 1] < 150) & (img[..., 2] < 80)
    assert orange.sum() > 20  # the camera ring
    shutil.copy(shot, dense_run / "model_view.png")


def _served_page_fetches_the_glb(browser, run: Path) -> None:
    """Over http (a loopback server on a free port) the page fetches model/mesh.glb itself."""
    import functools
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(run)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        page = browser.new_page()
        fetched: list[str] = []
        page.on("request", lambda req: fetched.append(req.url))
        page.goto(f"http://127.0.0.1:{server.server_address[1]}/report.html")
        page.wait_for_function(
            "['drawn', 'error'].includes(document.getElementById('orbitscan-model').dataset.state)",
            timeout=30_000,
        )
        state = page.locator("#orbitscan-model").get_attribute("data-state")
        assert state == "drawn", page.locator("#orbitscan-model").get_attribute("data-error")
        assert any(u.endswith("/model/mesh.glb") for u in fetched), fetched
        page.close()
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def test_failed_depth_stage_names_stage_and_images(dense_run: Path, tmp_path: Path) -> None:
    """Images without texture (flat grey) after the sparse model was made: the depth stage
    finds nothing, says so in one line with the images, and the sparse model stays."""
    from PIL import Image

    run = tmp_path / "run"
    shutil.copytree(dense_run, run, ignore=shutil.ignore_patterns("dense", "model"))
    for p in (run / "images").iterdir():
        with Image.open(p) as im:
            exif = im.getexif()
            Image.new("RGB", im.size, (128, 128, 128)).save(p, exif=exif)
    sparse = run / "colmap" / "sparse" / "0"
    before = sorted(q.name for q in sparse.iterdir())
    r = run_dense(run, sparse, DenseParams(quality="draft", **SMALL))
    assert not r and r.failed_stage == "depth"
    assert len(r.problems) == 1 and "dense stage 'depth' failed (images IMG_0001" in r.problems[0]
    assert sorted(q.name for q in sparse.iterdir()) == before
    assert not (run / "model" / "mesh.ply").exists()


def test_incomplete_sparse_model_skips_dense(tmp_path: Path, dense_run: Path) -> None:
    """Three images of a 24-image orbit, 45 deg apart, do not make one model: the dense stage
    is not run, the report says why in one line, and the command would exit 1."""
    run = tmp_path / "few"
    (run / "images").mkdir(parents=True)
    for name in ("IMG_0001.jpg", "IMG_0004.jpg", "IMG_0007.jpg"):
        shutil.copy(dense_run / "images" / name, run / "images" / name)
    report = reconstruct_run(
        run,
        ReconstructParams(max_num_features=1000, overlap=2),
        dense=DenseParams(quality="draft", **SMALL),
    )
    assert not report
    assert report.dense is not None and report.dense["failed_stage"] == "sparse"
    assert report.dense["problems"][0].startswith(
        "dense model not made: the sparse model is incomplete"
    )
    assert json.loads((run / "model" / "report.json").read_text())["failed_stage"] == "sparse"


def test_dense_params_validated() -> None:
    with pytest.raises(ValueError, match="quality"):
        dense_params_for("ultra")
    with pytest.raises(ValueError, match="voxel_m"):
        DenseParams(voxel_m=0.0)
    with pytest.raises(ValueError, match="pair_angles_deg"):
        DenseParams(pair_angles_deg=())
    with pytest.raises(ValueError, match="sgbm_block_px"):
        DenseParams(sgbm_block_px=4)
    assert dense_params_for("draft").voxel_m > dense_params_for("high").voxel_m


def test_colmap_array_reader(tmp_path: Path) -> None:
    """The reader of COLMAP's depth-map files (used on CUDA machines) on a file written the
    way COLMAP writes them: a text header, then float32 rows of each channel."""
    from orbitscan.io.reconstruct.dense.pipeline import read_colmap_array

    depth = np.arange(12, dtype="<f4").reshape(3, 4)
    path = tmp_path / "IMG.jpg.geometric.bin"
    path.write_bytes(b"4&3&1&" + depth.tobytes())
    assert np.array_equal(read_colmap_array(path), depth)


def test_rewritten_flight_report_keeps_the_model(dense_run: Path, tmp_path: Path) -> None:
    """A flight report written again after the reconstruction (io/report.py calls this) gets
    the saved section with the 3D view back, once."""
    from orbitscan.io.reconstruct.section import SECTION_BEGIN, embed_saved_section

    run = tmp_path / "run"
    (run / "colmap").mkdir(parents=True)
    shutil.copy(dense_run / "colmap" / "report.html", run / "colmap" / "report.html")
    assert not embed_saved_section(run)  # no flight page yet
    (run / "report.html").write_text("<html><body><h1>flight</h1></body></html>")
    assert embed_saved_section(run) and embed_saved_section(run)
    page = (run / "report.html").read_text()
    assert page.count(SECTION_BEGIN) == 1 and 'id="orbitscan-model"' in page
    assert page.startswith("<html><body><h1>flight</h1>") and page.endswith("</body></html>")


def test_without_positions_the_model_says_it_has_no_scale(dense_run: Path, tmp_path: Path) -> None:
    """No poses.csv: the mesh is still made (up from the cameras' roll, the cameras put 5 m
    away), and the report says the model has no real scale."""
    import trimesh

    run = tmp_path / "run"
    shutil.copytree(dense_run, run, ignore=shutil.ignore_patterns("dense", "model", "poses.csv"))
    params = DenseParams(quality="draft", **{**SMALL, "voxel_m": 0.025})
    r = run_dense(run, run / "colmap" / "sparse" / "0", params)
    assert r, r.problems
    assert r.scale_source.startswith("none") and r.scale_residual_rmse_m is None
    assert any("no real scale" in p for p in r.problems)
    mesh = trimesh.load(run / "model" / "mesh.ply", force="mesh")
    # 3 m ring shown as 5 m: the 1.2 m tall box is ~2 m tall, and up is up
    height = mesh.extents[2] * 3.0 / 5.0
    assert 0.9 < height < 1.4, mesh.extents

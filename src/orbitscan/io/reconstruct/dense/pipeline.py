"""``run_dense``: the dense model of a run from its sparse model, stage by stage (undistort,
depth, filter, fusion, mesh, colour, export), each timed, into ``run_dir/model/``."""

from __future__ import annotations

import logging
import shutil
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.reconstruct.align import Similarity
from orbitscan.io.reconstruct.clock import StageClock
from orbitscan.io.reconstruct.dense.clean import ObjectRegion, clean_mesh, object_region
from orbitscan.io.reconstruct.dense.colour import colour_vertices
from orbitscan.io.reconstruct.dense.export import (
    decimate,
    write_glb,
    write_mesh_ply,
    write_points_ply,
)
from orbitscan.io.reconstruct.dense.filtering import agree_pairs, confirm_across_views, unproject
from orbitscan.io.reconstruct.dense.params import DenseParams
from orbitscan.io.reconstruct.dense.report import DenseReport, DenseStageError
from orbitscan.io.reconstruct.dense.stereo import pair_depth
from orbitscan.io.reconstruct.dense.tsdf import TsdfVolume, extract_mesh, integrate
from orbitscan.io.reconstruct.dense.viewer import write_viewer_files
from orbitscan.io.reconstruct.dense.views import (
    Georef,
    View,
    georeference,
    load_views,
    near_views,
    stereo_partners,
    undistort_model,
)
from orbitscan.io.reconstruct.diagnosis import name_ranges
from orbitscan.io.reconstruct.inputs import read_positions

__all__ = ["CPU_BACKEND", "run_dense"]

log = logging.getLogger(__name__)

CPU_BACKEND = "OpenCV semi-global matching on rectified pairs (CPU)"
CUDA_BACKEND = "COLMAP patch-match stereo (CUDA)"
MIN_VIEWS = 3

Progress = Callable[[str, int, int], None]


@dataclass(kw_only=True, slots=True)
class _Scene:
    """What the stages share: the views in the world frame and the object region."""

    views: list[View]
    region: ObjectRegion
    georef: Georef
    rec: Any
    lengths: float  # metres per world unit assumed (1 with GPS)


def _images_text(views: list[View] | list[str]) -> str:
    names = [v if isinstance(v, str) else v.name for v in views]
    return "images " + ", ".join(name_ranges(names)) if names else "no images"


def _unit_similarity(rec: Any, reference_m: float) -> Similarity:
    """No recorded positions: scale so that cameras are ``reference_m`` from their centroid's
    axis, and turn the cameras' mean image-up direction to +z."""
    centres = np.array([rec.image(i).projection_center() for i in rec.reg_image_ids()])
    ups = []
    for i in rec.reg_image_ids():
        m = np.asarray(rec.image(i).cam_from_world().matrix())
        ups.append(-m[1, :3])  # image y points down
    up = np.mean(ups, axis=0)
    up /= np.linalg.norm(up)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(up, z)
    c = float(up @ z)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    rot = np.eye(3) + vx + vx @ vx / (1 + c) if c > -0.999 else np.diag([1.0, -1.0, -1.0])
    spread = float(np.median(np.linalg.norm(centres - centres.mean(axis=0), axis=1)))
    s = reference_m / spread if spread > 0 else 1.0
    return Similarity(scale=s, rotation=rot, translation=-s * rot @ centres.mean(axis=0))


def _prepare(run_dir: Path, sparse_dir: Path, work: Path, params: DenseParams) -> _Scene:
    import pycolmap

    pycolmap.logging.minloglevel = 2  # warnings and errors only; progress goes through prog
    if work.exists():
        shutil.rmtree(work)
    undistort_model(sparse_dir, run_dir / "images", work, params.max_image_size)
    rec = pycolmap.Reconstruction(str(work / "sparse"))
    names = sorted(rec.image(i).name for i in rec.reg_image_ids())
    if len(names) < MIN_VIEWS:
        raise DenseStageError(
            "undistort",
            _images_text(names),
            f"{len(names)} registered images; a dense model needs >= {MIN_VIEWS} around the object",
        )
    georef = georeference(rec, read_positions(run_dir, truth=False))
    if georef.source == "none":
        georef = replace(georef, sim=_unit_similarity(rec, params.reference_distance_m))
    sim = georef.sim
    cams = sim.apply(np.array([rec.image(i).projection_center() for i in rec.reg_image_ids()]))
    sparse = sim.apply(np.array([p.xyz for p in rec.points3D.values()]).reshape(-1, 3))
    up = np.array([0.0, 0.0, 1.0])
    region = object_region(
        sparse, cams, crop_radius_frac=params.crop_radius_frac, margin_m=0.05, up=up
    )
    views = load_views(rec, work / "images", sim, region.lo, region.hi)
    return _Scene(views=views, region=region, georef=georef, rec=rec, lengths=1.0)


def _grey(view: View) -> NDArray[np.uint8]:
    import cv2

    img = cv2.imread(str(view.path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DenseStageError("depth", view.name, "the undistorted image could not be read")
    return np.asarray(img, np.uint8)


def _rgb(view: View) -> NDArray[np.uint8]:
    import cv2

    img = cv2.imread(str(view.path), cv2.IMREAD_COLOR)
    if img is None:
        raise DenseStageError("colour", view.name, "the undistorted image could not be read")
    return np.asarray(img[:, :, ::-1], np.uint8)


def _mask_region(
    view: View, depth: NDArray[np.float32], region: ObjectRegion
) -> NDArray[np.float32]:
    """``depth`` with the pixels whose points lie outside the object region (or under the
    ground) set to 0."""
    ok = depth > 0
    pts = unproject(view, depth)
    keep = region.inside(pts, 0.0)
    out = np.zeros_like(depth)
    v, u = np.nonzero(ok)
    out[v[keep], u[keep]] = depth[v[keep], u[keep]]
    return out


def _depth_maps(
    scene: _Scene, params: DenseParams, prog: Progress
) -> tuple[list[NDArray[np.float32]], int]:
    """One depth map per view from its stereo partners (the pairs must agree); the number of
    pairs matched."""
    views = scene.views
    partners = stereo_partners(views, scene.region.centre, params.pair_angles_deg)
    lonely = [v.name for v, p in zip(views, partners, strict=True) if not p]
    if len(lonely) == len(views):
        raise DenseStageError(
            "depth",
            _images_text(lonely),
            "no view has a stereo partner at the pair angles: the images do not overlap around the object",
        )
    grey = [_grey(v) for v in views]
    depths: list[NDArray[np.float32]] = []
    n_pairs = 0
    for i, view in enumerate(views):
        maps = [pair_depth(view, views[j], grey[i], grey[j], params) for j in partners[i]]
        n_pairs += len(maps)
        d = (
            agree_pairs(maps, params.pair_agree_frac)
            if maps
            else np.zeros(grey[i].shape, np.float32)
        )
        depths.append(_mask_region(view, d, scene.region))
        prog("depth", i + 1, len(views))
    empty = [v.name for v, d in zip(views, depths, strict=True) if not (d > 0).any()]
    if len(empty) == len(views):
        raise DenseStageError(
            "depth",
            _images_text(empty),
            "no pixel got a depth the pairs agree on: the images do not overlap on the object, or it has no texture",
        )
    return depths, n_pairs


def read_colmap_array(path: Path) -> NDArray[np.float32]:
    """A COLMAP dense array file (``width&height&channels&`` then float32 rows), first channel."""
    raw = path.read_bytes()
    fields, pos = [], 0
    for _ in range(3):
        end = raw.index(b"&", pos)
        fields.append(int(raw[pos:end]))
        pos = end + 1
    w, h, c = fields
    data = np.frombuffer(raw, dtype="<f4", count=w * h * c, offset=pos)
    return data.reshape(c, h, w)[0].copy()


def _patch_match_depths(
    scene: _Scene, work: Path, params: DenseParams, prog: Progress
) -> tuple[list[NDArray[np.float32]], int]:
    """COLMAP's patch-match stereo (CUDA builds only) in the undistorted workspace: its
    geometric depth maps, rescaled to metres and cut to the object region. Not exercised on
    CPU machines (no test here can run it)."""
    import pycolmap

    opts = pycolmap.PatchMatchOptions()
    opts.geom_consistency = True
    prog("depth", 0, len(scene.views))
    pycolmap.patch_match_stereo(work, options=opts)
    depths = []
    for i, view in enumerate(scene.views):
        path = work / "stereo" / "depth_maps" / f"{view.name}.geometric.bin"
        if not path.is_file():
            raise DenseStageError(
                "depth", view.name, f"patch-match wrote no depth map ({path.name})"
            )
        # COLMAP's depths are in model units: the georeference scales them to metres
        d = read_colmap_array(path) * np.float32(scene.georef.sim.scale)
        depths.append(_mask_region(view, np.where(d > 0, d, 0).astype(np.float32), scene.region))
        prog("depth", i + 1, len(scene.views))
    return depths, 0


def _filter(
    scene: _Scene, depths: list[NDArray[np.float32]], params: DenseParams, prog: Progress
) -> list[NDArray[np.float32]]:
    near = near_views(scene.views, scene.region.centre, params.check_angle_deg)
    out = []
    for i in range(len(depths)):
        keep = confirm_across_views(
            scene.views,
            depths,
            i,
            near[i],
            params.pair_agree_frac,
            min(params.min_views_agree, len(near[i])),
        )
        out.append(np.where(keep, depths[i], 0.0).astype(np.float32))
        prog("filter", i + 1, len(depths))
    return out


def _fuse(
    scene: _Scene, depths: list[NDArray[np.float32]], params: DenseParams, prog: Progress
) -> TsdfVolume:
    r = scene.region
    trunc = params.trunc_voxels * params.voxel_m
    vol = TsdfVolume.over_box(r.lo, r.hi, params.voxel_m, trunc, params.free_space_trunc * trunc)
    for i, (view, d) in enumerate(zip(scene.views, depths, strict=True)):
        integrate(vol, view.rotation, view.translation, view.k, d)
        prog("fusion", i + 1, len(depths))
    return vol


def _cloud(
    scene: _Scene, depths: list[NDArray[np.float32]], voxel_m: float
) -> tuple[NDArray[np.float64], NDArray[np.uint8]]:
    """The confirmed depth points of all views, one per voxel (the first seen), coloured."""
    pts, cols = [], []
    for view, d in zip(scene.views, depths, strict=True):
        if not (d > 0).any():
            continue
        pts.append(unproject(view, d))
        cols.append(_rgb(view)[d > 0])
    if not pts:
        return np.empty((0, 3)), np.empty((0, 3), np.uint8)
    p, c = np.concatenate(pts), np.concatenate(cols)
    _, first = np.unique(np.floor(p / voxel_m).astype(np.int64), axis=0, return_index=True)
    return p[first], c[first]


def _mesh(
    scene: _Scene, vol: TsdfVolume, params: DenseParams
) -> tuple[NDArray[np.float64], NDArray[np.int64], dict[str, int]]:
    verts, faces = extract_mesh(vol, params.min_weight)
    if not len(faces):
        raise DenseStageError(
            "mesh",
            _images_text(scene.views),
            "the fused volume has no surface (too few depth maps agree)",
        )
    verts, faces, stats = clean_mesh(
        verts,
        faces,
        scene.region,
        clearance_m=params.ground_clearance_m,
        keep_frac=params.keep_component_frac,
    )
    if not len(faces):
        raise DenseStageError(
            "mesh",
            _images_text(scene.views),
            "nothing is left once the ground and the pieces outside the orbit are cut away",
        )
    verts, faces = decimate(verts, faces, params.target_faces)
    return verts, faces, stats


def _outward_normals(
    verts: NDArray[np.float64], faces: NDArray[np.int64], region: ObjectRegion
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Faces wound so that normals point out of the object (towards the ring), and the
    vertex normals."""
    import trimesh

    mesh = trimesh.Trimesh(verts, faces, process=False)
    n = np.asarray(mesh.vertex_normals)
    radial = verts.copy()
    radial[:, :2] -= region.centre
    radial[:, 2] = 0.0
    if float(np.sum(n * radial)) < 0:
        faces = faces[:, ::-1].copy()
        n = -n
    return faces, n


def _problems(scene: _Scene, verts: NDArray[np.float64]) -> list[str]:
    """What the user must know about the mesh: a region edge it runs into (ground or background
    may be in it), a ground plane with little support, a model without a real scale."""
    out = []
    r = np.linalg.norm(verts[:, :2] - scene.region.centre, axis=1)
    if len(r) and float(r.max()) > 0.95 * scene.region.radius_m:
        out.append(
            f"the mesh reaches the edge of the object region ({r.max():.2f} m from the orbit's axis): ground or background may be part of it"
        )
    if scene.region.ground_points < 20:
        out.append(
            f"the ground plane rests on {scene.region.ground_points} sparse points only: the ground cut may be off"
        )
    if scene.georef.source == "none":
        out.append(
            "no recorded positions (poses.csv): the model has no real scale; lengths assume the cameras 5 m from the object and up from the camera roll"
        )
    return out


def _export(
    out: Path,
    verts: NDArray[np.float64],
    faces: NDArray[np.int64],
    rgb: NDArray[np.uint8],
    cloud: tuple[NDArray[np.float64], NDArray[np.uint8]],
) -> tuple[int, dict[str, str]]:
    out.mkdir(parents=True, exist_ok=True)
    write_mesh_ply(out / "mesh.ply", verts, faces, rgb)
    size = write_glb(out / "mesh.glb", verts, faces, rgb)
    write_points_ply(out / "points.ply", cloud[0], cloud[1])
    files = {"mesh": "model/mesh.ply", "glb": "model/mesh.glb", "points": "model/points.ply"}
    return size, {**files, **write_viewer_files(out)}


def _has_cuda() -> bool:
    try:
        import pycolmap

        return bool(getattr(pycolmap, "has_cuda", False))
    except ImportError:
        return False


# long: the stages in order, each timed, and the one failure path
def run_dense(
    run_dir: Path,
    sparse_dir: Path,
    params: DenseParams | None = None,
    *,
    progress: Progress | None = None,
) -> DenseReport:
    """The dense model of ``run_dir`` from the sparse model in ``sparse_dir`` (COLMAP binary);
    writes ``run_dir/model/`` (mesh.ply, mesh.glb, points.ply, report.json) and the undistorted
    workspace ``run_dir/colmap/dense/``. A stage that cannot go on gives a report naming the
    stage and the images (``bool(report)`` False); the sparse model is never touched."""
    params = params or DenseParams()
    run_dir = Path(run_dir)
    prog: Progress = progress or (lambda stage, done, total: None)
    clock = StageClock()
    # pycolmap's patch-match needs CUDA; this build path is chosen when pycolmap has it but is
    # not exercised on CPU machines (the CPU matcher below is what the tests and benchmarks run).
    backend = CUDA_BACKEND if _has_cuda() else CPU_BACKEND
    out = run_dir / "model"
    for stale in ("mesh.ply", "mesh.glb", "points.ply", "report.json", "viewer.js", "mesh_glb.js"):
        (out / stale).unlink(missing_ok=True)  # a failed run must not leave an older model
    fields: dict[str, Any] = {
        "quality": params.quality,
        "backend": backend,
        "voxel_m": params.voxel_m,
    }
    problems: list[str] = []
    stage = "undistort"
    try:
        with clock.stage("undistort"):
            prog("undistort", 0, 1)
            scene = _prepare(run_dir, sparse_dir, run_dir / "colmap" / "dense", params)
            prog("undistort", 1, 1)
        fields.update(_scene_fields(scene))
        stage = "depth"
        with clock.stage("depth"):
            if backend == CUDA_BACKEND:
                depths, fields["pairs"] = _patch_match_depths(
                    scene, run_dir / "colmap" / "dense", params, prog
                )
            else:
                depths, fields["pairs"] = _depth_maps(scene, params, prog)
        fields["depth_pixels"] = int(sum(int((d > 0).sum()) for d in depths))
        stage = "filter"
        with clock.stage("filter"):
            depths = _filter(scene, depths, params, prog)
        fields["confirmed_pixels"] = int(sum(int((d > 0).sum()) for d in depths))
        stage = "fusion"
        with clock.stage("fusion"):
            vol = _fuse(scene, depths, params, prog)
            cloud = _cloud(scene, depths, params.voxel_m)
        del depths
        stage = "mesh"
        with clock.stage("mesh"):
            prog("mesh", 0, 1)
            verts, faces, stats = _mesh(scene, vol, params)
            faces, normals = _outward_normals(verts, faces, scene.region)
            prog("mesh", 1, 1)
        del vol
        stage = "colour"
        with clock.stage("colour"):
            rgb, blank = colour_vertices(
                verts,
                normals,
                scene.views,
                _rgb,
                tol_m=3 * params.voxel_m,
                progress=lambda d, t: prog("colour", d, t),
            )
        stage = "export"
        with clock.stage("export"):
            glb, outputs = _export(out, verts, faces, rgb, cloud)
        problems += _problems(scene, verts)
        fields.update(
            points=len(cloud[0]),
            faces_marching_cubes=stats["faces_marching_cubes"],
            faces_cut_ground_or_outside=stats["faces_ground_or_outside"],
            faces_cut_floating=stats["faces_floating"],
            faces=len(faces),
            vertices=len(verts),
            uncoloured_vertices=blank,
            glb_bytes=glb,
            outputs=outputs,
        )
    except DenseStageError as exc:
        problems.append(str(exc))
        fields["failed_stage"] = exc.stage
    except (
        MemoryError,
        RuntimeError,
        ValueError,
        OSError,
    ) as exc:  # a library failing inside a stage
        log.debug("dense stage %s failed", stage, exc_info=True)
        problems.append(f"dense stage '{stage}' failed: {type(exc).__name__}: {exc}")
        fields["failed_stage"] = stage
    return DenseReport(
        problems=problems,
        wall_s=clock.total_wall_s(),
        cpu_s=clock.total_cpu_s(),
        stage_wall_s={k: round(v, 3) for k, v in clock.wall_s.items()},
        stage_cpu_s={k: round(v, 3) for k, v in clock.cpu_s.items()},
        stage_peak_rss_mb={k: round(v, 1) for k, v in clock.peak_rss_mb.items()},
        **fields,
    )


def _scene_fields(scene: _Scene) -> dict[str, Any]:
    g, r = scene.georef, scene.region
    v0 = scene.views[0]
    return dict(
        views=len(scene.views),
        image_size_px=[v0.width, v0.height],
        scale_source="GPS/barometric positions of poses.csv"
        if g.source == "gps"
        else "none (assumed 5 m camera distance)",
        scale_residual_rmse_m=None if g.source == "none" else g.residual_rmse_m,
        scale_std_pct=None if g.source == "none" else 100.0 * g.scale_std_frac,
        ground_normal=[round(float(x), 5) for x in r.normal],
        ground_height_m=float(r.offset),
        ground_support_points=r.ground_points,
        ring_radius_m=r.ring_radius_m,
        object_box_m=[[round(float(x), 4) for x in r.lo], [round(float(x), 4) for x in r.hi]],
        camera_centres_m=[[round(float(x), 4) for x in v.centre] for v in scene.views],
    )

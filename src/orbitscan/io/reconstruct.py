"""Structure-from-Motion of a run folder with pycolmap, and its measured quality.

``reconstruct_run(run_dir)`` reads ``run_dir/images/*.jpg`` (focal prior from EXIF), extracts
SIFT features on the CPU, matches orbit neighbours cyclically (which closes the loop of an orbit)
plus the nearest neighbours by the recorded positions, or every pair (``matcher="exhaustive"``),
and maps incrementally. It writes ``run_dir/colmap/``: ``database.db``, ``sparse/<k>/`` (COLMAP
binary models), ``cloud.ply``, ``report.json``; :mod:`orbitscan.io.recon_report` adds the
preview PNG and the HTML fragment. With ground truth (``poses.csv`` truth columns and
``truth/object.ply``) the model is aligned to the true camera centres by a similarity transform
and compared with the true surface.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.io.jsonable import to_jsonable
from orbitscan.io.ply import write_ply

__all__ = [
    "ReconstructParams",
    "ReconstructionReport",
    "Similarity",
    "SurfaceScore",
    "align_similarity",
    "filter_points",
    "find_images",
    "name_ranges",
    "read_focal_prior",
    "reconstruct_run",
    "score_against_mesh",
]

log = logging.getLogger(__name__)

MATCHERS = ("sequential", "exhaustive")
CAMERA_MODELS = ("auto", "SIMPLE_RADIAL", "RADIAL", "PINHOLE", "OPENCV")
_SQUARE_PIXEL_TOL = 1e-3  # |fy/fx - 1| below this: one focal length
IMAGE_SUFFIXES = (".jpg", ".jpeg")

# progress(stage, done, total): stage is "features", "matching", "mapping", "refinement",
# "evaluation".
ProgressFn = Callable[[str, int, int], None]


@dataclass(frozen=True, kw_only=True, slots=True)
class ReconstructParams:
    """Settings of one reconstruction.

    ``overlap``: images matched on each side in sequential mode, cyclically (the last image
    matches the first ones, closing an orbit). ``spatial_neighbours``: extra pairs per image
    with the nearest recorded positions (poses.csv), which links stacked orbit rings; 0 = off.
    ``max_image_size``: longest side SIFT sees, 0 = full resolution. ``refine_focal``: let
    bundle adjustment change the EXIF focal length (see the note at the field). ``tolerance_m``: distance
    for accuracy and completeness. The object is the true mesh's bounding box grown by
    ``object_margin_m``, cut ``ground_clearance_m`` above its lowest point so that the ground it
    stands on does not count.
    """

    matcher: str = "sequential"
    # Speed (issue 6 floor: <= 5 min for 48 x 1600x1200 on 2 cores). Brute-force CPU matching
    # costs ~features^2 per pair. On the 48 x 1600x1200 sculpture orbit, 6000 features, first
    # octave 0 and 4 neighbours each side (+ 3 spatial, which coincide on one ring): 192 pairs,
    # 194 s wall / 303 s CPU (was 8192 / -1 / 8 / 6: 384 pairs, 674 s / 624 s), 91 % of object
    # points within 1 cm. 4096 features fell to 88.9 %, below the 90 % floor. With the point
    # filter below, 3 neighbours each side on the hard 49-image orbit: matching CPU 105 -> 79 s,
    # total CPU 273 -> 244 s, 94.9 -> 94.5 % within 1 cm, all 49 registered.
    overlap: int = 3
    spatial_neighbours: int = 3
    max_image_size: int = 0
    # COLMAP default 8192; x ~1.6 keypoints (2 orientations). 6000 with the mapper settings
    # below, quiet machine (issue 6 runs): default 50 images 189 s wall / 299 s CPU, 94.6 %
    # within 1 cm, 4269 object points; hard 49 images 160 s / 248 s, 94.6 %, 4662 object
    # points. 4500 cut CPU to 209 / 200 s (loaded) but kept ~43 % fewer object points
    # (92.3 / 92.4 %, completeness 0.068 -> 0.038): the surface is worth the minute.
    max_num_features: int = 6000
    # SIFT's first octave: COLMAP's default -1 doubles the image before the pyramid (4x the
    # pixels of the first octave); 0 starts at full resolution, which 1600x1200 stills afford.
    # None (auto): 0 when the longest side SIFT sees is >= 1000 px, else -1 (small images need
    # the doubled octave to find enough features).
    sift_first_octave: int | None = None
    # Smallest ray angle at which the mapper creates and keeps a point (COLMAP default 1.5).
    # 5 on the hard 49-image orbit: mapping CPU 97 -> 89 s, the same final points (the 15
    # degree filter below removes those points anyway).
    mapper_min_tri_angle_deg: float = 5.0
    # Global bundle adjustment runs after the model grew by this factor (COLMAP default 1.1),
    # with at most this many passes each (adjust, re-triangulate, filter; COLMAP default 5).
    # Fewer global adjustments while the model grows; the final adjustment after the point
    # filter polishes the result (measured together with the features above). 5 passes instead
    # of 2 on the hard orbit gave the same model and CPU (200.9 vs 200.5 s): the passes stop
    # once converged, before 2 here, so that setting only bounds larger runs. On the default
    # orbit at 4500 features (loaded), growth 1.1 gave the same points and accuracy with mapping CPU
    # 99 s instead of 73 s, and a mapper angle of 1.5 deg the same final points (17524 vs 17509,
    # 92.5 vs 92.3 %) with mapping 78 s: the lost object points come from the feature count.
    ba_global_growth: float = 1.2
    ba_global_max_refinements: int = 2
    tolerance_m: float = 0.01  # issue 6: 1 cm
    object_margin_m: float = 0.05
    ground_clearance_m: float = 0.02
    num_threads: int = -1
    seed: int = 0
    # An orbit at one height and pitch is a critical motion for focal self-calibration: refining
    # let fx drift -1 % (SIMPLE_RADIAL) and +4 %/+16 % (OPENCV fx/fy) on the 48-image sculpture
    # orbit, with points 1-5 cm off the true surface. Keep the EXIF focal unless the capture
    # has several heights or pitches.
    refine_focal: bool = False
    camera_model: str = "auto"  # auto: SIMPLE_RADIAL, or OPENCV when EXIF says pixels not square
    # Upright SIFT (no orientation per keypoint; a stabilised gimbal keeps the horizon level)
    # saves the second descriptor COLMAP gives ~60 % of the keypoints: on the hard 49-image
    # sculpture orbit matching took 54 s instead of 91 s, but with 21 % fewer object points
    # (93.7 % vs 94.2 % within 1 cm after the point filter), and the 16-image 320x240 box orbit
    # of the tests split into 4 models. Off unless asked for.
    sift_upright: bool = False
    # Points kept in the final model (and counted everywhere in the report): seen in at least
    # ``min_track_length`` images with a mean reprojection error of at most
    # ``max_point_error_px``; a global bundle adjustment follows the filtering. COLMAP's mapper
    # itself keeps points up to 4 px and two-view tracks. 0 / inf: keep what the mapper kept.
    max_point_error_px: float = 1.0
    min_track_length: int = 3
    # Rays meeting at a small angle fix a point badly along them: at the ~5 mm per pixel of a
    # 1600x1200 orbit at 4.5 m, a 0.5 px error becomes ~1 cm in depth below ~15 degrees (three
    # images 7.5 degrees apart). COLMAP's mapper keeps points down to 1.5 degrees.
    min_tri_angle_deg: float = 15.0

    def __post_init__(self) -> None:
        if self.matcher not in MATCHERS:
            raise ValueError(f"matcher must be one of {', '.join(MATCHERS)}, got {self.matcher!r}")
        if self.overlap < 1:
            raise ValueError(f"overlap must be >= 1 image, got {self.overlap}")
        if self.spatial_neighbours < 0:
            raise ValueError(f"spatial_neighbours must be >= 0, got {self.spatial_neighbours}")
        if self.max_image_size < 0 or 0 < self.max_image_size < 100:
            raise ValueError(
                f"max_image_size must be 0 (full size) or >= 100 px, got {self.max_image_size}"
            )
        if self.max_num_features < 100:
            raise ValueError(f"max_num_features must be >= 100, got {self.max_num_features}")
        if self.sift_first_octave not in (None, -1, 0, 1):
            raise ValueError(
                f"sift_first_octave must be None (auto), -1, 0 or 1, got {self.sift_first_octave}"
            )
        if self.ba_global_max_refinements < 1:
            raise ValueError(
                f"ba_global_max_refinements must be >= 1, got {self.ba_global_max_refinements}"
            )
        if not self.ba_global_growth > 1.0:
            raise ValueError(f"ba_global_growth must be > 1, got {self.ba_global_growth}")
        if self.camera_model not in CAMERA_MODELS:
            raise ValueError(
                f"camera_model must be one of {', '.join(CAMERA_MODELS)}, got {self.camera_model!r}"
            )
        if not self.max_point_error_px > 0:
            raise ValueError(f"max_point_error_px must be > 0, got {self.max_point_error_px}")
        if not 0.0 <= self.min_tri_angle_deg < 90.0:
            raise ValueError(f"min_tri_angle_deg must be in [0, 90), got {self.min_tri_angle_deg}")
        if self.min_track_length < 2:
            raise ValueError(f"min_track_length must be >= 2 images, got {self.min_track_length}")
        if not self.tolerance_m > 0:
            raise ValueError(f"tolerance_m must be > 0, got {self.tolerance_m}")


@dataclass(frozen=True, kw_only=True, slots=True)
class Similarity:
    """``p_dst = scale * rotation @ p_src + translation``; falsy with a reason on failure."""

    scale: float = float("nan")
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    translation: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    reason: str = ""

    def __bool__(self) -> bool:
        return not self.reason

    def apply(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return self.scale * p @ self.rotation.T + self.translation


def align_similarity(src: NDArray[np.float64], dst: NDArray[np.float64]) -> Similarity:
    """Least-squares similarity taking points ``src`` (N, 3) onto ``dst`` (N, 3) (Umeyama 1991).

    >>> rng = np.random.default_rng(0)
    >>> a = rng.normal(size=(10, 3))
    >>> r = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> s = align_similarity(a, 2.0 * a @ r.T + [1, 2, 3])
    >>> round(s.scale, 9), np.allclose(s.rotation, r), np.round(s.translation, 9).tolist()
    (2.0, True, [1.0, 2.0, 3.0])
    """
    a = np.asarray(src, dtype=float).reshape(-1, 3)
    b = np.asarray(dst, dtype=float).reshape(-1, 3)
    if len(a) != len(b):
        return Similarity(reason=f"{len(a)} source points but {len(b)} target points")
    if len(a) < 3:
        return Similarity(reason=f"need >= 3 point pairs to align, got {len(a)}")
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    da, db = a - mu_a, b - mu_b
    var_a = float((da**2).sum() / len(a))
    if var_a < 1e-18:
        return Similarity(reason="source points coincide")
    cov = db.T @ da / len(a)
    u, d, vt = np.linalg.svd(cov)
    if d[1] < 1e-12 * max(d[0], 1e-300):
        return Similarity(reason="points are collinear; rotation about their line is undefined")
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1.0
    rot = u @ s @ vt
    scale = float(np.trace(np.diag(d) @ s) / var_a)
    return Similarity(scale=scale, rotation=rot, translation=mu_b - scale * rot @ mu_a)


@dataclass(frozen=True, kw_only=True, slots=True)
class SurfaceScore:
    """Reconstructed points versus a true surface (both in the same frame, metres)."""

    object_points: int
    accuracy_frac: float  # fraction of object points within tolerance of the surface
    completeness_frac: float  # fraction of the surface area within tolerance of some point
    median_error_m: float
    tolerance_m: float


def _surface_samples(mesh: Any, spacing_m: float, max_samples: int, seed: int) -> Any:
    import trimesh

    n = int(min(max_samples, max(20_000, mesh.area / spacing_m**2)))
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts), np.asarray(faces)


def score_against_mesh(
    points_in_world: NDArray[np.float64],
    mesh: Any,
    *,
    tolerance_m: float = 0.01,
    object_margin_m: float = 0.05,
    ground_clearance_m: float = 0.02,
    seed: int = 0,
) -> SurfaceScore:
    """Accuracy and completeness of points (N, 3) against a ``trimesh.Trimesh``.

    Point-to-surface distances are exact point-to-triangle distances to the candidate faces
    found through a KD-tree over a dense area-uniform surface sampling (no rtree needed).
    """
    import trimesh
    from scipy.spatial import cKDTree

    pts = np.asarray(points_in_world, dtype=float).reshape(-1, 3)
    lo, hi = np.asarray(mesh.bounds[0]), np.asarray(mesh.bounds[1])
    box_lo = lo - object_margin_m
    box_lo[2] = lo[2] + ground_clearance_m
    box_hi = hi + object_margin_m
    inside = np.all((pts >= box_lo) & (pts <= box_hi), axis=1)
    obj = pts[inside]
    samples, sample_faces = _surface_samples(mesh, 0.004, 1_500_000, seed)
    tree = cKDTree(samples)
    if len(obj):
        k = 8
        _, idx = tree.query(obj, k=k)
        faces = sample_faces[idx]  # (M, k) candidate faces
        tris = np.asarray(mesh.triangles)[faces.reshape(-1)]
        closest = trimesh.triangles.closest_point(tris, np.repeat(obj, k, axis=0))
        d = np.linalg.norm(closest - np.repeat(obj, k, axis=0), axis=1).reshape(-1, k).min(axis=1)
        accuracy = float(np.mean(d <= tolerance_m))
        median = float(np.median(d))
    else:
        accuracy, median = 0.0, float("nan")
    if len(pts):
        rng = np.random.default_rng(seed)
        sub = samples[rng.choice(len(samples), size=min(len(samples), 300_000), replace=False)]
        dist, _ = cKDTree(pts).query(sub, k=1, distance_upper_bound=tolerance_m)
        completeness = float(np.mean(np.isfinite(dist)))
    else:
        completeness = 0.0
    return SurfaceScore(
        object_points=len(obj),
        accuracy_frac=accuracy,
        completeness_frac=completeness,
        median_error_m=median,
        tolerance_m=tolerance_m,
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class ReconstructionReport:
    """What a reconstruction gave and how good it is; ``bool(report)`` is True when every image
    registered in a single model."""

    images_total: int
    images_registered: int
    models: int
    model_sizes: list[int]
    unregistered: list[str]
    reprojection_error_px: float
    points: int
    mean_track_length: float
    wall_s: float
    stage_wall_s: dict[str, float]
    matcher: str
    pairs: int
    focal_prior_px: float
    focal_px: float
    problems: list[str]
    suggestions: list[str]
    cloud_frame: str = "colmap"
    camera_model: str = ""
    sift_upright: bool = False
    # Points: what the final model keeps (see ReconstructParams.max_point_error_px); every
    # figure (points, track length, reprojection, accuracy, completeness, cloud.ply) counts these.
    points_mapped: int = 0  # points the incremental mapper left in the model, before filtering
    model_images: list[list[str]] = field(default_factory=list)  # per model, ranges of names
    max_point_error_px: float = float("inf")
    min_track_length: int = 2
    min_tri_angle_deg: float = 0.0
    cpu_s: float = 0.0  # process CPU time, all threads: comparable on a shared machine
    stage_cpu_s: dict[str, float] = field(default_factory=dict)
    camera_rmse_m: float | None = None
    camera_rmse_pct_radius: float | None = None
    orbit_radius_m: float | None = None
    alignment_scale: float | None = None
    accuracy_frac_within_1cm: float | None = None
    completeness_frac: float | None = None
    object_points: int | None = None
    median_point_error_m: float | None = None
    # The accuracy measure on all points the mapper made (before the point filter), for scale.
    accuracy_frac_within_1cm_mapped: float | None = None
    object_points_mapped: int | None = None
    tolerance_m: float = 0.01
    outputs: dict[str, str] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.models == 1 and self.images_registered == self.images_total

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# --- inputs ------------------------------------------------------------------------------
def find_images(run_dir: Path) -> list[Path]:
    """The run's JPEG stills in capture order (sorted names); ValueError when there are none."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"run folder {run_dir} does not exist")
    img_dir = run_dir / "images"
    if not img_dir.is_dir():
        raise ValueError(
            f"{run_dir} has no images/ folder; expected a run written by orbitscan fly"
        )
    paths = sorted(p for p in img_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise ValueError(f"no JPEG images in {img_dir}; nothing to reconstruct")
    return paths


@dataclass(frozen=True, kw_only=True, slots=True)
class FocalPrior:
    """Focal lengths in pixels (x and y: pixels need not be square) and image size, from EXIF."""

    focal_px: float
    width_px: int
    height_px: int
    focal_y_px: float = float("nan")  # NaN: square pixels assumed


def read_focal_prior(path: Path) -> FocalPrior:
    """Focal length in pixels from EXIF FocalLength x FocalPlaneXResolution, else from the 35 mm
    equivalent. Raises ValueError for unreadable JPEGs and missing EXIF."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            width, height = im.size
            exif = im.getexif()
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"{path.name}: not a readable JPEG ({exc})") from exc
    sub = exif.get_ifd(0x8769)
    focal_mm = sub.get(0x920A)
    fp_xres = sub.get(0xA20E)
    fp_yres = sub.get(0xA20F)
    fp_unit = sub.get(0xA210, 2)
    f35 = sub.get(0xA405)
    unit_mm = {2: 25.4, 3: 10.0, 4: 1.0}.get(int(fp_unit), 0.0)
    fy = float("nan")
    if focal_mm and fp_xres and unit_mm:
        exif_w = sub.get(0xA002, width)
        f = float(focal_mm) * float(fp_xres) / unit_mm * width / float(exif_w)
        if fp_yres:
            exif_h = sub.get(0xA003, height)
            fy = float(focal_mm) * float(fp_yres) / unit_mm * height / float(exif_h)
    elif f35:
        # 35 mm equivalent is defined on the diagonal (36 x 24 mm frame).
        f = float(f35) * math.hypot(width, height) / math.hypot(36.0, 24.0)
    else:
        raise ValueError(
            f"{path.name}: no EXIF focal length (FocalLength with FocalPlaneXResolution, or "
            "FocalLengthIn35mmFilm); write the images with orbitscan's dataset writer or add it "
            "with exiftool"
        )
    if not f > 0:
        raise ValueError(f"{path.name}: EXIF focal length is not positive")
    return FocalPrior(focal_px=f, width_px=width, height_px=height, focal_y_px=fy)


def _read_truth(run_dir: Path) -> dict[str, NDArray[np.float64]]:
    from orbitscan.io.dataset import read_poses_csv

    path = run_dir / "poses.csv"
    if not path.is_file():
        return {}
    out: dict[str, NDArray[np.float64]] = {}
    for row in read_poses_csv(path):
        p = np.array([row.get("true_east_m"), row.get("true_north_m"), row.get("true_up_m")], float)
        if np.all(np.isfinite(p)):
            out[str(row["image"])] = p
    return out


def _read_estimates(run_dir: Path) -> dict[str, NDArray[np.float64]]:
    from orbitscan.io.dataset import read_poses_csv

    path = run_dir / "poses.csv"
    if not path.is_file():
        return {}
    out: dict[str, NDArray[np.float64]] = {}
    for row in read_poses_csv(path):
        p = np.array([row.get("east_m"), row.get("north_m"), row.get("up_m")], dtype=float)
        if np.all(np.isfinite(p)):
            out[str(row["image"])] = p
    return out


# --- pairs -------------------------------------------------------------------------------
def orbit_pairs(
    names: list[str],
    *,
    overlap: int,
    positions: dict[str, NDArray[np.float64]] | None = None,
    spatial_neighbours: int = 0,
) -> list[tuple[str, str]]:
    """Image pairs to match: each image with the next ``overlap`` ones, wrapping around (an
    orbit's last photos meet its first), plus the ``spatial_neighbours`` nearest by position.

    >>> orbit_pairs(["a", "b", "c", "d", "e"], overlap=1)
    [('a', 'b'), ('b', 'c'), ('c', 'd'), ('d', 'e'), ('a', 'e')]
    """
    n = len(names)
    seen: set[tuple[int, int]] = set()
    pairs: list[tuple[int, int]] = []

    def add(i: int, j: int) -> None:
        key = (min(i, j), max(i, j))
        if i != j and key not in seen:
            seen.add(key)
            pairs.append(key)

    for i in range(n):
        for k in range(1, min(overlap, n - 1) + 1):
            add(i, (i + k) % n)
    if positions and spatial_neighbours > 0:
        idx = [i for i, nm in enumerate(names) if nm in positions]
        if len(idx) > 1:
            from scipy.spatial import cKDTree

            xyz = np.array([positions[names[i]] for i in idx])
            kk = min(spatial_neighbours + 1, len(idx))
            _, nn = cKDTree(xyz).query(xyz, k=kk)
            for a, row in enumerate(np.atleast_2d(nn)):
                for b in row[1:]:
                    add(idx[a], idx[int(b)])
    return [(names[i], names[j]) for i, j in pairs]


def exhaustive_pairs(names: list[str]) -> list[tuple[str, str]]:
    return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]


# --- the pipeline ------------------------------------------------------------------------
def _quiet_colmap() -> None:
    import pycolmap

    pycolmap.logging.minloglevel = 2  # warnings and errors only; progress goes through ProgressFn


def reconstruct_run(
    run_dir: Path,
    params: ReconstructParams | None = None,
    *,
    progress: ProgressFn | None = None,
) -> ReconstructionReport:
    """Reconstruct ``run_dir`` and write ``run_dir/colmap/``; returns the report (also written as
    ``colmap/report.json``). Raises ValueError for a folder without usable images."""
    import pycolmap

    params = params or ReconstructParams()
    run_dir = Path(run_dir)
    prog: ProgressFn = progress or (lambda stage, done, total: None)
    images = find_images(run_dir)
    priors = [read_focal_prior(p) for p in images]
    sizes = {(p.width_px, p.height_px) for p in priors}
    if len(sizes) != 1:
        raise ValueError(
            f"images have different sizes {sorted(sizes)}; one camera per run is supported"
        )
    width, height = next(iter(sizes))
    focal = float(np.median([p.focal_px for p in priors]))
    focal_y = float(np.median([p.focal_y_px for p in priors]))
    if not math.isfinite(focal_y):
        focal_y = focal
    model_name = params.camera_model
    if model_name == "auto":
        square = abs(focal_y / focal - 1.0) < _SQUARE_PIXEL_TOL
        model_name = "SIMPLE_RADIAL" if square else "OPENCV"
    names = [p.name for p in images]
    out = run_dir / "colmap"
    out.mkdir(parents=True, exist_ok=True)
    db_path = out / "database.db"
    for stale in (db_path, out / "sparse"):
        if stale.is_dir():
            shutil.rmtree(stale)
        elif stale.exists():
            stale.unlink()
    _quiet_colmap()
    stage_s: dict[str, float] = {}
    t_all = time.perf_counter()
    cpu_all = time.process_time()
    stage_cpu: dict[str, float] = {}

    # Features: in chunks so the caller sees progress; later chunks reuse camera 1.
    t0, c0 = time.perf_counter(), time.process_time()
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = params.num_threads
    extraction.sift.max_num_features = params.max_num_features
    seen_px = max(width, height)
    if params.max_image_size:
        seen_px = min(seen_px, params.max_image_size)
    first_octave = params.sift_first_octave
    if first_octave is None:
        first_octave = 0 if seen_px >= 1000 else -1
    extraction.sift.first_octave = first_octave
    extraction.sift.upright = params.sift_upright
    if params.max_image_size:
        extraction.max_image_size = params.max_image_size
    cx, cy = width / 2.0, height / 2.0  # COLMAP: pixel centres at +0.5
    cam_params = {
        "SIMPLE_RADIAL": f"{focal},{cx},{cy},0",
        "RADIAL": f"{focal},{cx},{cy},0,0",
        "PINHOLE": f"{focal},{focal_y},{cx},{cy}",
        "OPENCV": f"{focal},{focal_y},{cx},{cy},0,0,0,0",
    }[model_name]
    chunk = max(1, min(8, math.ceil(len(names) / 10)))
    prog("features", 0, len(names))
    for start in range(0, len(names), chunk):
        reader = pycolmap.ImageReaderOptions(camera_model=model_name, camera_params=cam_params)
        if start:
            reader.existing_camera_id = 1
        pycolmap.extract_features(
            db_path,
            run_dir / "images",
            image_names=names[start : start + chunk],
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        prog("features", min(start + chunk, len(names)), len(names))
    stage_s["features"] = time.perf_counter() - t0
    stage_cpu["features"] = time.process_time() - c0

    # Matching through an explicit pair list (sequential-cyclic + spatial, or all pairs).
    t0, c0 = time.perf_counter(), time.process_time()
    if params.matcher == "exhaustive":
        pairs = exhaustive_pairs(names)
    else:
        pairs = orbit_pairs(
            names,
            overlap=params.overlap,
            positions=_read_estimates(run_dir),
            spatial_neighbours=params.spatial_neighbours,
        )
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = params.num_threads
    pchunk = max(1, math.ceil(len(pairs) / 20))
    prog("matching", 0, len(pairs))
    pair_file = out / "pairs.txt"
    for start in range(0, len(pairs), pchunk):
        block = pairs[start : start + pchunk]
        pair_file.write_text("".join(f"{a} {b}\n" for a, b in block), encoding="utf-8")
        pycolmap.match_image_pairs(
            db_path,
            matching_options=matching,
            pairing_options=pycolmap.ImportedPairingOptions(match_list_path=str(pair_file)),
            device=pycolmap.Device.cpu,
        )
        prog("matching", min(start + pchunk, len(pairs)), len(pairs))
    pair_file.write_text("".join(f"{a} {b}\n" for a, b in pairs), encoding="utf-8")
    stage_s["matching"] = time.perf_counter() - t0
    stage_cpu["matching"] = time.process_time() - c0

    # Incremental mapping.
    t0, c0 = time.perf_counter(), time.process_time()
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = params.num_threads
    mapping.random_seed = params.seed
    mapping.ba_refine_focal_length = params.refine_focal
    mapping.mapper.abs_pose_refine_focal_length = params.refine_focal
    mapping.min_model_size = max(3, min(10, len(names) // 3))
    mapping.ba_global_frames_ratio = params.ba_global_growth
    mapping.ba_global_points_ratio = params.ba_global_growth
    mapping.ba_global_max_refinements = params.ba_global_max_refinements
    mapping.triangulation.min_angle = params.mapper_min_tri_angle_deg
    mapping.mapper.filter_min_tri_angle = params.mapper_min_tri_angle_deg
    registered = [0]
    prog("mapping", 0, len(names))

    def on_image() -> None:
        registered[0] += 1
        prog("mapping", min(registered[0], len(names)), len(names))

    sparse = out / "sparse"
    sparse.mkdir()
    models = pycolmap.incremental_mapping(
        db_path, run_dir / "images", sparse, options=mapping, next_image_callback=on_image
    )
    prog("mapping", len(names), len(names))
    stage_s["mapping"] = time.perf_counter() - t0
    stage_cpu["mapping"] = time.process_time() - c0

    # Keep the points that several images agree on, then one more global bundle adjustment.
    t0, c0 = time.perf_counter(), time.process_time()
    prog("refinement", 0, len(models))
    unfiltered = {k: (_centres(m), _points_xyz(m)) for k, m in models.items()}
    rule = (params.max_point_error_px, params.min_track_length, params.min_tri_angle_deg)
    for done, (k, rec) in enumerate(sorted(models.items()), start=1):
        filter_points(rec, *rule)
        _final_bundle_adjustment(rec, params)
        filter_points(rec, *rule)  # the adjustment moved points: the rule holds for the output
        rec.write_binary(str(sparse / str(k)))
        prog("refinement", done, len(models))
    stage_s["refinement"] = time.perf_counter() - t0
    stage_cpu["refinement"] = time.process_time() - c0

    t0, c0 = time.perf_counter(), time.process_time()
    report = _evaluate(run_dir, names, models, params, focal, len(pairs), stage_s, prog, unfiltered)
    report = replace(report, camera_model=model_name, sift_upright=params.sift_upright)
    stage_s["evaluation"] = time.perf_counter() - t0
    stage_cpu["evaluation"] = time.process_time() - c0
    wall = time.perf_counter() - t_all
    final = _with_times(report, stage_s, wall, time.process_time() - cpu_all)
    final = replace(final, stage_cpu_s={k: round(v, 3) for k, v in stage_cpu.items()})
    from orbitscan.io import recon_report

    final.outputs["report_json"] = "colmap/report.json"
    final.outputs["html"] = "colmap/report.html"
    if (run_dir / "report.html").is_file():
        final.outputs["run_report"] = "report.html"
    recon_report.write_html_fragment(out / "report.html", final)
    recon_report.embed_in_run_report(run_dir / "report.html", final)
    (out / "report.json").write_text(json.dumps(to_jsonable(final.to_dict()), indent=2) + "\n")
    return final


def name_ranges(subset: list[str]) -> list[str]:
    """Consecutive image names (by their number) joined as ranges, in capture order.

    >>> name_ranges(["IMG_0001.jpg", "IMG_0002.jpg", "IMG_0003.jpg", "IMG_0007.jpg"])
    ['IMG_0001.jpg-IMG_0003.jpg', 'IMG_0007.jpg']
    """
    import re

    def number(name: str) -> int | None:
        m = re.search(r"(\d+)\D*$", name)
        return int(m.group(1)) if m else None

    out: list[str] = []
    run: list[str] = []
    for name in subset:
        prev = number(run[-1]) if run else None
        here = number(name)
        if run and (prev is None or here is None or here != prev + 1):
            out.append(run[0] if len(run) == 1 else f"{run[0]}-{run[-1]}")
            run = []
        run.append(name)
    if run:
        out.append(run[0] if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return out


def filter_points(
    rec: Any, max_error_px: float, min_track_length: int, min_tri_angle_deg: float = 0.0
) -> int:
    """Delete the 3D points of ``rec`` (a ``pycolmap.Reconstruction``) with a mean reprojection
    error above ``max_error_px``, then (COLMAP's own filters) those whose rays meet at less than
    ``min_tri_angle_deg`` for every pair of their images, and those seen in fewer than
    ``min_track_length`` images. Returns how many points were deleted."""
    import pycolmap

    before = int(rec.num_points3D())
    for pid in [pid for pid, p in rec.points3D.items() if not p.error <= max_error_px]:
        rec.delete_point3D(pid)
    obs = pycolmap.ObservationManager(rec)
    if min_tri_angle_deg > 0:
        obs.filter_points3D_with_small_triangulation_angle(
            min_tri_angle_deg, set(rec.point3D_ids())
        )
    obs.filter_points3D_with_short_tracks(min_track_length)
    return before - int(rec.num_points3D())


def _final_bundle_adjustment(rec: Any, params: ReconstructParams) -> None:
    import pycolmap

    if rec.num_reg_images() < 2 or rec.num_points3D() == 0:
        return
    ba = pycolmap.BundleAdjustmentOptions()
    ba.refine_focal_length = params.refine_focal
    ba.refine_principal_point = False
    ba.refine_extra_params = True  # as the mapper's global adjustments
    ba.print_summary = False
    ba.ceres.solver_options.num_threads = params.num_threads
    config = pycolmap.BundleAdjustmentConfig()
    for image_id in rec.reg_image_ids():
        config.add_image(image_id)
    config.fix_gauge(pycolmap.BundleAdjustmentGauge.TWO_CAMS_FROM_WORLD)
    # The adjuster itself, not pycolmap.bundle_adjustment(), which logs a heading at INFO level.
    pycolmap.create_default_bundle_adjuster(ba, config, rec).solve()
    rec.update_point_3d_errors()


def _with_times(
    r: ReconstructionReport, stage_s: dict[str, float], wall: float, cpu: float
) -> ReconstructionReport:
    return replace(
        r, stage_wall_s={k: round(v, 3) for k, v in stage_s.items()}, wall_s=wall, cpu_s=cpu
    )


def _evaluate(
    run_dir: Path,
    names: list[str],
    models: dict[int, Any],
    params: ReconstructParams,
    focal_prior: float,
    n_pairs: int,
    stage_s: dict[str, float],
    prog: ProgressFn,
    unfiltered: dict[int, tuple[dict[str, NDArray[np.float64]], NDArray[np.float64]]] | None = None,
) -> ReconstructionReport:
    from orbitscan.io import recon_report

    out = run_dir / "colmap"
    ordered = sorted(models.items(), key=lambda kv: -kv[1].num_reg_images())
    model_sizes = [int(m.num_reg_images()) for _, m in ordered]
    problems: list[str] = []
    suggestions: list[str] = []
    outputs: dict[str, str] = {"database": "colmap/database.db"}
    if not ordered:
        problems.append(
            f"no model: COLMAP could not initialise from any of the {len(names)} images"
        )
        suggestions += [
            "check that consecutive images overlap by >= 60% and show texture",
            "try --matcher exhaustive and full --max-image-size",
        ]
        return ReconstructionReport(
            images_total=len(names),
            images_registered=0,
            models=0,
            model_sizes=[],
            unregistered=list(names),
            reprojection_error_px=float("nan"),
            points=0,
            mean_track_length=0.0,
            wall_s=0.0,
            stage_wall_s={},
            matcher=params.matcher,
            pairs=n_pairs,
            focal_prior_px=focal_prior,
            focal_px=float("nan"),
            problems=problems,
            suggestions=suggestions,
            tolerance_m=params.tolerance_m,
            outputs=outputs,
        )
    best_idx, rec = ordered[0]
    reg_names = {rec.image(i).name for i in rec.reg_image_ids()}
    unregistered = [n for n in names if n not in reg_names]
    in_model = {k: {rec_k.image(i).name for i in rec_k.reg_image_ids()} for k, rec_k in ordered}
    model_images = [name_ranges([n for n in names if n in in_model[k]]) for k, _ in ordered]
    if len(ordered) > 1:
        groups = "; ".join(
            f"sparse/{k}{' (main)' if k == best_idx else ''}: {', '.join(r)} "
            f"({len(in_model[k])} images)"
            for (k, _), r in zip(ordered, model_images, strict=True)
        )
        problems.append(
            f"the orbit split into {len(ordered)} separate models ({groups}); the models do "
            f"not share a frame, so the figures below are for the largest, sparse/{best_idx}"
        )
        suggestions.append(
            "the gaps between those groups had too little overlap or too many blurred images: "
            "fly that part again with more photos per round (smaller step), slower, or with a "
            "shorter exposure; or rerun with --matcher exhaustive to look for links between the "
            "groups"
        )
    if unregistered:
        nowhere = [n for n in unregistered if not any(n in v for v in in_model.values())]
        problems.append(
            f"{len(unregistered)} of {len(names)} images not in the main model: "
            + ", ".join(name_ranges(unregistered))
            + (f" ({len(nowhere)} of them in no model at all)" if nowhere else "")
        )
        suggestions.append(
            "look at those images for blur, over/under exposure or too little overlap with their "
            "neighbours; fly slower or shoot more often there"
        )
    outputs["model"] = f"colmap/sparse/{best_idx}"
    cam = next(iter(rec.cameras.values()))
    focal = float(cam.params[0])

    # Align to truth when known, else to the recorded (estimated) positions.
    truth = _read_truth(run_dir)
    estimates = _read_estimates(run_dir)
    target = truth or estimates
    centres = _centres(rec)
    common = [n for n in names if n in centres and n in target]
    sim = (
        align_similarity(
            np.array([centres[n] for n in common]), np.array([target[n] for n in common])
        )
        if common
        else Similarity(reason="no recorded positions in poses.csv")
    )
    xyz = _points_xyz(rec)
    rgb = np.array([p.color for p in rec.points3D.values()], dtype=np.uint8).reshape(-1, 3)
    cloud_frame = "colmap"
    if sim:
        xyz_world = sim.apply(xyz)
        cloud_frame = (
            "world (aligned to true camera centres)"
            if truth
            else "world (aligned to recorded positions)"
        )
    else:
        xyz_world = xyz
        if target:
            problems.append(f"could not align the model to the world: {sim.reason}")
    write_ply(out / "cloud.ply", xyz_world, colours=rgb)
    outputs["cloud"] = "colmap/cloud.ply"

    kw: dict[str, Any] = {}
    cams_world = np.array(
        [sim.apply(centres[n])[0] if sim else centres[n] for n in names if n in centres]
    )
    if truth and sim:
        true_c = np.array([truth[n] for n in common])
        est_c = sim.apply(np.array([centres[n] for n in common]))
        rmse = float(np.sqrt(np.mean(np.sum((est_c - true_c) ** 2, axis=1))))
        mesh = _load_mesh(run_dir)
        centre_xy = (
            np.asarray(mesh.bounds).mean(axis=0)[:2]
            if mesh is not None
            else true_c[:, :2].mean(axis=0)
        )
        radius = float(np.mean(np.linalg.norm(true_c[:, :2] - centre_xy, axis=1)))
        kw.update(
            camera_rmse_m=rmse,
            orbit_radius_m=radius,
            camera_rmse_pct_radius=100.0 * rmse / radius if radius > 0 else float("nan"),
            alignment_scale=sim.scale,
        )
        if mesh is not None:

            def score_points(points: NDArray[np.float64]) -> SurfaceScore:
                return score_against_mesh(
                    points,
                    mesh,
                    tolerance_m=params.tolerance_m,
                    object_margin_m=params.object_margin_m,
                    ground_clearance_m=params.ground_clearance_m,
                    seed=params.seed,
                )

            prog("evaluation", 0, 1)
            score = score_points(xyz_world)
            prog("evaluation", 1, 1)
            kw.update(
                accuracy_frac_within_1cm=score.accuracy_frac,
                completeness_frac=score.completeness_frac,
                object_points=score.object_points,
                median_point_error_m=score.median_error_m,
            )
            if unfiltered and best_idx in unfiltered:
                # The same measure on every point the mapper made, aligned on its own cameras,
                # so that the filter's effect is visible.
                c_u, xyz_u = unfiltered[best_idx]
                both = [n for n in common if n in c_u]
                sim_u = align_similarity(
                    np.array([c_u[n] for n in both]), np.array([truth[n] for n in both])
                )
                if sim_u:
                    raw = score_points(sim_u.apply(xyz_u))
                    kw.update(
                        accuracy_frac_within_1cm_mapped=raw.accuracy_frac,
                        object_points_mapped=raw.object_points,
                    )
            if score.object_points == 0:
                problems.append("no reconstructed point lies on the object")
        else:
            problems.append("truth/object.ply missing: accuracy and completeness not measured")
    report = ReconstructionReport(
        images_total=len(names),
        images_registered=len(reg_names),
        models=len(ordered),
        model_sizes=model_sizes,
        unregistered=unregistered,
        reprojection_error_px=float(rec.compute_mean_reprojection_error()),
        points=int(rec.num_points3D()),
        mean_track_length=float(rec.compute_mean_track_length()),
        wall_s=0.0,
        stage_wall_s={},
        matcher=params.matcher,
        pairs=n_pairs,
        focal_prior_px=focal_prior,
        focal_px=focal,
        problems=problems,
        suggestions=suggestions,
        cloud_frame=cloud_frame,
        # what the mapper made of the main model before the point filter
        points_mapped=len(unfiltered[best_idx][1]) if unfiltered and best_idx in unfiltered else 0,
        max_point_error_px=params.max_point_error_px,
        min_track_length=params.min_track_length,
        min_tri_angle_deg=params.min_tri_angle_deg,
        model_images=model_images,
        tolerance_m=params.tolerance_m,
        outputs=outputs,
        **kw,
    )
    recon_report.write_preview_png(out / "preview.png", xyz_world, rgb, cams_world)
    outputs["preview"] = "colmap/preview.png"
    return report


def _centres(rec: Any) -> dict[str, NDArray[np.float64]]:
    """Camera centres of a ``pycolmap.Reconstruction`` by image name (model frame)."""
    return {
        rec.image(i).name: np.asarray(rec.image(i).projection_center()) for i in rec.reg_image_ids()
    }


def _points_xyz(rec: Any) -> NDArray[np.float64]:
    return np.array([p.xyz for p in rec.points3D.values()], dtype=float).reshape(-1, 3)


def _load_mesh(run_dir: Path) -> Any:
    path = run_dir / "truth" / "object.ply"
    if not path.is_file():
        return None
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for broken files
        raise ValueError(f"{path}: not a readable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: the mesh has no faces")
    return mesh

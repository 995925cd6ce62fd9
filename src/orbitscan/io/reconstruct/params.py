"""Settings of one reconstruction (:class:`ReconstructParams`) and the progress callback type."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["CAMERA_MODELS", "MAPPERS", "MATCHERS", "ProgressFn", "ReconstructParams"]

MATCHERS = ("sequential", "exhaustive")
MAPPERS = ("auto", "incremental", "poses")
CAMERA_MODELS = ("auto", "SIMPLE_RADIAL", "RADIAL", "PINHOLE", "OPENCV")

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
    # A multi-level orbit (poses.csv heights in levels more than ``level_gap_m`` apart): the
    # sequential pairs close each level's own loop, and each photo is matched with the
    # ``level_neighbours`` photos of the level above nearest in azimuth (pairs.level_pairs). By
    # position alone the tower's cap (a 6 m circle 7 m over the top ring) has no neighbour on
    # the rings, and a ring photo at most one above it (3.9 m to its ring neighbours, 7.3 m up).
    level_neighbours: int = 2
    level_gap_m: float = 2.0
    # How the cameras are found: "incremental" (COLMAP's mapper), "poses" (the points
    # triangulated from the flight's recorded poses, colmap_priors/, then everything
    # bundle-adjusted: mapping.map_from_poses), "auto": "poses" for a multi-level orbit that has
    # colmap_priors/, else "incremental". The tower's 99 photos (3 levels + cap, 800x600):
    # incremental made 2-3 models or one degenerate one (cameras 2-15 m off: the four alike
    # faces, repeated windows, tiled ground); from the poses one model with all 99, camera
    # RMSE 0.058 m (the recorded estimate's 0.147 m).
    mapper: str = "auto"
    pose_refinements: int = 3  # bundle adjustments (each then the point filter) from the poses
    min_image_points: int = 20  # fewer points from the poses: the image is not registered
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
        if self.mapper not in MAPPERS:
            raise ValueError(f"mapper must be one of {', '.join(MAPPERS)}, got {self.mapper!r}")
        if self.pose_refinements < 1:
            raise ValueError(f"pose_refinements must be >= 1, got {self.pose_refinements}")
        if self.min_image_points < 1:
            raise ValueError(f"min_image_points must be >= 1, got {self.min_image_points}")
        if self.level_neighbours < 0:
            raise ValueError(f"level_neighbours must be >= 0, got {self.level_neighbours}")
        if not self.level_gap_m > 0:
            raise ValueError(f"level_gap_m must be > 0 m, got {self.level_gap_m}")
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

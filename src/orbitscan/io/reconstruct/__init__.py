"""Structure-from-Motion of a run folder with pycolmap, and its measured quality.

``reconstruct_run(run_dir)`` reads ``run_dir/images/*.jpg`` (focal prior from EXIF), extracts
SIFT features on the CPU, matches orbit neighbours cyclically (which closes the loop of an orbit)
plus the nearest neighbours by the recorded positions, or every pair (``matcher="exhaustive"``),
and maps incrementally. It writes ``run_dir/colmap/``: ``database.db``, ``sparse/<k>/`` (COLMAP
binary models), ``cloud.ply``, ``preview.png``, ``report.json`` and the HTML fragment
``report.html``. With ground truth (``poses.csv`` truth columns and ``truth/object.ply``) the
model is aligned to the true camera centres by a similarity transform and compared with the true
surface.

The modules, in the order the pipeline uses them: ``params`` (settings), ``inputs`` (images,
EXIF focal, poses.csv), ``pairs``, ``features`` (camera, SIFT, matching), ``mapping`` (incremental
mapping, point filter, final bundle adjustment), ``evaluate`` (with ``align``, ``score``,
``diagnosis``, ``preview``), ``result`` (the report), ``section`` (its HTML) and ``pipeline``.
"""

from orbitscan.io.reconstruct.align import Similarity, align_similarity
from orbitscan.io.reconstruct.diagnosis import name_ranges
from orbitscan.io.reconstruct.inputs import FocalPrior, find_images, read_focal_prior
from orbitscan.io.reconstruct.mapping import filter_points
from orbitscan.io.reconstruct.pairs import (
    exhaustive_pairs,
    level_pairs,
    levels_by_height,
    orbit_pairs,
)
from orbitscan.io.reconstruct.params import ProgressFn, ReconstructParams
from orbitscan.io.reconstruct.pipeline import reconstruct_run
from orbitscan.io.reconstruct.result import ReconstructionReport
from orbitscan.io.reconstruct.score import SurfaceSampling, SurfaceScore, score_against_mesh

__all__ = [
    "FocalPrior",
    "ProgressFn",
    "ReconstructParams",
    "ReconstructionReport",
    "Similarity",
    "SurfaceSampling",
    "SurfaceScore",
    "align_similarity",
    "exhaustive_pairs",
    "filter_points",
    "find_images",
    "level_pairs",
    "levels_by_height",
    "name_ranges",
    "orbit_pairs",
    "read_focal_prior",
    "reconstruct_run",
    "score_against_mesh",
]

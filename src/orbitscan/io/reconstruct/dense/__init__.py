"""The dense model of a run from its sparse COLMAP model, on the CPU.

Stages, in order (``pipeline.run_dense``): ``views`` (COLMAP undistortion, the georeference from
the recorded positions, stereo partners along the ring), ``clean.object_region`` (ground plane,
object box inside the orbit), ``stereo`` (OpenCV semi-global matching of rectified pairs),
``filtering`` (pairs agree, other views confirm), ``tsdf`` (fusion and marching cubes),
``clean`` (ground and floating pieces cut), ``export.decimate``, ``colour`` (vertex colours from
the photos), ``export`` (mesh.ply, mesh.glb, points.ply) and ``report``. ``evaluate`` compares
the mesh with the simulator's truth; ``viewer`` is the report's interactive 3D view.
"""

from orbitscan.io.reconstruct.dense.params import QUALITIES, DenseParams, dense_params_for
from orbitscan.io.reconstruct.dense.pipeline import run_dense
from orbitscan.io.reconstruct.dense.report import DenseReport, DenseStageError

__all__ = [
    "QUALITIES",
    "DenseParams",
    "DenseReport",
    "DenseStageError",
    "dense_params_for",
    "run_dense",
]

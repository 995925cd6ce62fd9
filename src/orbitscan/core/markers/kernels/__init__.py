"""Compiled (numba) loops of the default marker detector (:mod:`orbitscan.core.markers`).

- ``marker_mask`` (mask.py): the colour mask of every step-th pixel of a box, read in place
  (OpenCV's 8-bit ``COLOR_RGB2HSV_FULL`` + ``cv2.inRange``, equal to them on every colour).
- ``edge_points`` (edge.py): sub-pixel edge points along rays from each candidate centre.
- ``robust_fit`` (fit.py): Kasa circle fits with outlier rejection, then Gauss-Newton, per
  candidate.
- ``edge_circularity`` (edge.py) and ``roundness`` (fit.py): p10/p90 radius ratios, the
  perspective-stretch fit and the 4th radius harmonic (the square test).
- ``moment_refine`` (moment.py): the centre from the first moment of the shading-unmixed ball
  coverage.
- ``close_fill`` and ``dt_peaks`` (split.py): a split window's closed, hole-filled mask and
  the peaks of its distance transform (OpenCV's closing, flood fill, dilation and
  connected components, bit for bit).
- ``coverage_window``, ``coverage_figures`` and ``coverage_harmonics_of`` (cover.py): a
  candidate's relative-chroma coverage, its ground noise, and its shape figures and harmonics
  (the shape tests of :mod:`orbitscan.core.markers.coverage`).
- ``ring_samples`` (rings.py): the pixels on rings about each candidate, their colour test
  (``hsv_passes``, mask.py, the mask's per-pixel test) and chroma (the continuation and disc
  colour tests of :mod:`orbitscan.core.markers.shape_tests`).
- ``strong_part`` (strong.py): a split window's strong-chroma part (its pixels near the 99th
  percentile of their chroma per unit brightness).

The per-candidate work is small (tens of candidates, a few thousand samples each), so as numpy
code it was mostly per-call overhead; each kernel does it in one pass per candidate, in float32
where the samples are. The kernels index without bounds checks: their callers pass
C-contiguous, writeable arrays (one compiled signature per dtype) and the kernels check or clamp
every computed index and skip candidates whose centre or radius is not finite. Compiled once per
machine and kept in numba's on-disk cache (``jit.cached_njit``: without a writable cache
directory they are compiled in each process, with one logged warning); a first run compiles for
~20-30 s.
"""

from orbitscan.core.markers.kernels.cover import (
    coverage_figures,
    coverage_harmonics_of,
    coverage_window,
)
from orbitscan.core.markers.kernels.edge import edge_circularity, edge_points
from orbitscan.core.markers.kernels.fit import robust_fit, roundness
from orbitscan.core.markers.kernels.mask import hsv_passes, marker_mask
from orbitscan.core.markers.kernels.moment import moment_refine
from orbitscan.core.markers.kernels.rings import ring_samples
from orbitscan.core.markers.kernels.split import close_fill, dt_peaks
from orbitscan.core.markers.kernels.strong import strong_part

__all__ = [
    "close_fill",
    "coverage_figures",
    "coverage_harmonics_of",
    "coverage_window",
    "dt_peaks",
    "edge_circularity",
    "edge_points",
    "hsv_passes",
    "marker_mask",
    "moment_refine",
    "ring_samples",
    "robust_fit",
    "roundness",
    "strong_part",
]

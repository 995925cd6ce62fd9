"""Coloured ball markers: calibrate their colour from one photo, detect and localise them.

Two detectors share one calibration (seed paper, Mentasti & Pedersini 2019, section 3.2):

- ``method="paper"`` reproduces the paper (:mod:`.paper`): a per-channel ratio box around the
  mean marker colour, connected regions, an area interval, the circularity index
  ``CI = S / phi_max**2 >= pi / 8`` and the region barycentre as centre.
- ``method="default"`` works coarse to fine (:mod:`.default`, :mod:`.refine`): a hue/saturation
  test (invariant to the brightness loss of shadows; OpenCV's HSV_FULL arithmetic) on every
  s-th pixel of the frame, read in place, connected regions (non-disc-like ones split into
  balls by distance-transform peaks), then sub-pixel edge points along rays at full resolution
  around every candidate, a robust circle fit and strict roundness/residual tests (including
  the 4th radius harmonic of squares). Roundness is judged after removing the stretch
  perspective gives a sphere's image (an ellipse elongated away from the image centre, bounded
  for lenses up to ~96 deg diagonal), with a noise allowance for balls under ~6 px; the centre
  is moved from the ellipse centre to the projected ball centre by the same model. The final
  centre of a whole ball is the first moment of its coverage, each edge pixel unmixed between
  the local ball and ground colours of its sector, invariant to a shadow dimming the pixel and
  corrected for the rim shading of a sphere (edge fits are biased towards the lit side by that
  shading and the ball's cast shadow); the edge fit remains for touching and border-cut balls.
  The per-candidate loops are compiled with numba (:mod:`.kernels`, cached on disk after the
  first call).

Images are RGB ``uint8`` arrays of shape (H, W, 3), pixel centres at integer coordinates (OpenCV:
u right, v down). RGBA, 16-bit and ``channel_order="bgr"`` are accepted as well. Calibration
files are read and written by :mod:`orbitscan.io.calibration`.
"""

from orbitscan.core.markers.calibrate import CalibrationTuning, calibrate_markers
from orbitscan.core.markers.circle import CircleFit, fit_circle_robust
from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.detect import detect_markers, params_for_image
from orbitscan.core.markers.geometry import radius_limits_from_geometry
from orbitscan.core.markers.params import (
    DetectionParams,
    DetectorTuning,
    RadiusLimits,
    ReferenceSizing,
)
from orbitscan.core.markers.results import Marker

__all__ = [
    "CalibrationTuning",
    "CircleFit",
    "DetectionParams",
    "DetectorTuning",
    "Marker",
    "MarkerCalibration",
    "RadiusLimits",
    "ReferenceSizing",
    "calibrate_markers",
    "detect_markers",
    "fit_circle_robust",
    "params_for_image",
    "radius_limits_from_geometry",
]

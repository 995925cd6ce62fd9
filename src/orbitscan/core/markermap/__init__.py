"""The marker map: the balls' ground positions built over the flight, and guidance from it.

Each frame's detections are cast onto the ground from the frame's pose, matched to the mapped
balls, and fitted to them by least squares (the frame's pose correction: the drone's position
and compass bias); the sightings refine the balls, a batch least squares over the kept views
refines balls and biases together, and the loop closes when the first balls come back into
view. The mission steers on the closed periodic spline through the mapped ring.

``params`` (:class:`MarkerMapParams`), ``model`` (:class:`MarkerMap`, :class:`Ball`),
``update`` (:func:`update_map`, :func:`cast_points`), ``refine`` (:func:`refine_map`),
``curve`` (:func:`ring_curve`) and ``guide`` (:func:`estimate_from_map`). The modules import
each other directly; this package re-exports their public names for outside importers.
"""

from orbitscan.core.markermap.curve import RingCrossing, RingCurve, ring_curve
from orbitscan.core.markermap.guide import estimate_from_map
from orbitscan.core.markermap.model import Ball, MarkerMap, empty_map, map_from_balls
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.core.markermap.refine import refine_map
from orbitscan.core.markermap.update import FrameFix, cast_points, update_map

__all__ = [
    "Ball",
    "FrameFix",
    "MarkerMap",
    "MarkerMapParams",
    "RingCrossing",
    "RingCurve",
    "cast_points",
    "empty_map",
    "estimate_from_map",
    "map_from_balls",
    "refine_map",
    "ring_curve",
    "update_map",
]

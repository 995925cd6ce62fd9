"""The result of marker detection: one detected ball."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True, slots=True)
class Marker:
    """One detected ball marker.

    ``u, v``: centre in pixels (u right, v down, origin at the top-left pixel centre).
    ``radius_px``: image radius. ``area_px``: pixels covered (the fitted disc for the default
    method, the region's pixel count for the paper method). ``circularity``: 1 for a circle; the
    default method reports the ratio of the 10th to the 90th percentile edge radius, the paper
    method ``CI / (pi / 4)``. ``score``: confidence in [0, 1]. ``partial``: the ball is cut by the
    image border (its centre is still from a fit to the visible arc).
    """

    u: float
    v: float
    radius_px: float
    area_px: float
    circularity: float
    score: float
    partial: bool = False

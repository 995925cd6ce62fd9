"""The seed paper's detector (Mentasti & Pedersini 2019, section 3.2), ``method="paper"``.

A per-channel ratio box around the mean marker colour (``delta_min * Cm <= Ci <= delta_max * Cm``),
connected regions, an area interval, the circularity index ``CI = S / phi_max**2 >= pi / 8``
(``phi_max`` the maximal Feret diameter) and the region barycentre as centre.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from orbitscan.core.markers.colour import MarkerCalibration
from orbitscan.core.markers.params import DetectionParams
from orbitscan.core.markers.results import Marker
from orbitscan.core.markers.view import ImageView


def detect_paper(view: ImageView, cal: MarkerCalibration, p: DetectionParams) -> list[Marker]:
    """The paper's markers: ratio-box mask, regions, area interval, circularity index."""
    rgb = view.rgb8(view.array)
    cm = np.asarray(cal.mean_rgb)
    lo = tuple(float(x) for x in cal.delta_min * cm)
    hi = tuple(float(min(255.0, x)) for x in cal.delta_max * cm)
    mask = cv2.inRange(rgb, lo, hi)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    s_min = math.pi * p.min_radius_px**2
    s_max = math.pi * p.max_radius_px**2
    out: list[Marker] = []
    h_img, w_img = mask.shape
    for i in range(1, n):
        x, y, w, h, area = (int(s) for s in stats[i])
        if not s_min <= area <= s_max:
            continue
        roi = (labels[y : y + h, x : x + w] == i).astype(np.uint8)
        contours, _ = cv2.findContours(roi, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(float)
        hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(float)
        diff = hull[:, None, :] - hull[None, :, :]
        phi_max = float(np.sqrt((diff**2).sum(axis=2).max())) if len(hull) > 1 else 0.0
        if phi_max <= 0:
            continue
        ci = area / phi_max**2
        if ci < p.paper_min_ci:
            continue
        u, v = float(cents[i][0]), float(cents[i][1])
        radius = phi_max / 2.0
        if p.radius_limits is not None:
            rlo, rhi = p.radius_limits.bounds(v)
            if not float(rlo) <= math.sqrt(area / math.pi) <= float(rhi):
                continue
        partial = x == 0 or y == 0 or x + w == w_img or y + h == h_img
        if partial and not p.include_partial:
            continue
        out.append(
            Marker(
                u=u,
                v=v,
                radius_px=radius,
                area_px=float(area),
                circularity=float(ci / (math.pi / 4.0)),
                score=float(min(1.0, ci / (math.pi / 4.0))),
                partial=bool(partial),
            )
        )
    return out

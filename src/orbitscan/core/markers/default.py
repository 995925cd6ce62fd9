"""The default detector (``method="default"``): coarse candidates on a subsampled colour mask.

A hue/saturation test (invariant to the brightness loss of shadows; OpenCV's HSV_FULL
arithmetic) on every s-th pixel of the frame, read in place; connected regions gated by area;
disc-like regions start from their centroid, the others (touching balls, shaded balls that lost
their dark side, distractors) are split into balls by distance-transform peaks at full
resolution. All candidates are then refined at once (:mod:`orbitscan.core.markers.refine`).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.colour import MarkerCalibration, view_mask
from orbitscan.core.markers.kernels.split import close_fill, dt_peaks
from orbitscan.core.markers.kernels.strong import strong_part
from orbitscan.core.markers.params import DetectionParams, DetectorTuning
from orbitscan.core.markers.passes import Candidates
from orbitscan.core.markers.refine import dedupe, refine_candidates
from orbitscan.core.markers.results import Marker
from orbitscan.core.markers.view import ImageView, contiguous_f64


def detect_default(view: ImageView, cal: MarkerCalibration, p: DetectionParams) -> list[Marker]:
    """The default detector's markers: coarse candidates, refined by :mod:`.refine`."""
    t = p.tuning
    s = p.coarse_stride()
    r_lo = p.min_radius_px
    r_hi = p.max_radius_px
    if p.radius_limits is not None:
        lo_rows, hi_rows = p.radius_limits.bounds(
            np.arange(0, view.height, max(1, view.height // 64))
        )
        pos = hi_rows > 0
        if not pos.any():
            return []
        r_lo = max(r_lo, float(lo_rows[pos].min()))
        r_hi = min(r_hi, float(hi_rows[pos].max()))
    # Loose gates in subsampled pixels: a shaded ball may lose up to half of its disc to the
    # brightness floor, and clusters of touching balls can be several discs wide.
    a_min = max(1.0, t.min_area_fraction * math.pi * (r_lo / s) ** 2 - 1.0)
    a_max = t.max_area_discs * math.pi * (r_hi / s + 1.0) ** 2
    # A region too thin to hold a piece's peak (a band one sample wide spans at most 2 s - 1
    # pixels at full resolution) is not split: its pieces would be its neighbours', if any.
    peak_px = max(t.split_peak_min_px, t.split_peak_r * r_lo)
    mask = view_mask(view, cal, step=s, skip_lone=_one_row_idle(t, s, a_min, peak_px))
    st, ce = region_stats(mask, t.min_area_fraction * math.pi * (p.min_radius_px / s) ** 2 - 1.0)
    if st.shape[0] == 0:
        return []
    area = st[:, cv2.CC_STAT_AREA]
    bw, bh = st[:, cv2.CC_STAT_WIDTH], st[:, cv2.CC_STAT_HEIGHT]
    keep = (area >= a_min) & (area <= a_max) & (np.maximum(bw, bh) * s >= r_lo)
    # A region too large for balls alone may be a ball merged with a ground of its hue: only
    # its strong-chroma part is searched (split_regions' strong_only).
    oversize = np.nonzero((area > a_max) & (area <= t.oversize_area_discs * a_max))[0]
    idx = np.nonzero(keep)[0]
    if idx.size == 0 and oversize.size == 0:
        return []
    aspect = np.minimum(bw, bh) / np.maximum(bw, bh)
    fill = area / (bw * bh)
    # Disc-like regions start from their centroid; the others (touching balls, shaded balls that
    # lost their dark side, distractors) from distance-transform peaks in a full-resolution
    # window, which also splits touching balls. Then one vectorised refinement for all.
    # Two touching discs fill at most ~0.68 of their bounding box (0.54 side by side diagonally).
    simple = (
        (aspect[idx] >= t.simple_aspect)
        & (fill[idx] >= t.simple_fill)
        & (np.maximum(bw[idx], bh[idx]) * s <= t.simple_max_diameters * r_hi + 2 * s)
    )
    cand_u = ce[idx, 0] * s
    cand_v = ce[idx, 1] * s
    cand_r = np.maximum(np.sqrt(area[idx] / math.pi), 0.5 * np.maximum(bw[idx], bh[idx])) * s
    u_all, v_all, r_all = [cand_u[simple]], [cand_v[simple]], [cand_r[simple]]
    wide = (np.minimum(bw, bh) + 1) * s > 2.0 * peak_px
    for rows, strong_only in ((idx[~simple], False), (oversize, True)):
        rows = rows[wide[rows]]
        if rows.size:
            pieces = split_regions(view, cal, p, st[rows], s, r_lo, strong_only=strong_only)
            u_all.append(pieces.u)
            v_all.append(pieces.v)
            r_all.append(pieces.r)
    cands = Candidates(u=np.concatenate(u_all), v=np.concatenate(v_all), r=np.concatenate(r_all))
    markers = refine_candidates(view, cal, p, cands)
    # A disc-like region that gave no ball may be a ball merged with a patch of ground of its
    # hue into a round region (unseen seed 624 at 1920x1080, yellow): split like the others,
    # when it can hold a ball and such a ground (a disc of split_strong_min_r x the least radius).
    # (Its strong part alone is not enough: the whole region's pieces find 8 more of the
    # simulator's 640x480 orbit balls, 2154 -> 2162 of 2245.)
    big = area[idx] >= math.pi * (t.split_strong_min_r * r_lo / s) ** 2
    empty = [i for i in idx[simple & big] if not any(_in_box(m, st[i], s) for m in markers)]
    if empty:
        pieces = split_regions(view, cal, p, st[empty], s, r_lo)
        markers = dedupe(markers + refine_candidates(view, cal, p, pieces), t.dedupe_rel)
    return markers


def _one_row_idle(t: DetectorTuning, s: int, a_min: float, peak_px: float) -> bool:
    """Whether a region one sample tall (or wide) can give no candidate, so that the coarse
    mask may leave out the lone runs of its odd rows (``view_mask``'s ``skip_lone``, ~0.7x
    its time at 4000x3000): such a region of L samples is disc-like only if 1 / L reaches
    ``simple_aspect``, with L at least the area gate ``a_min``, and too thin to split while
    2 s does not exceed twice the least peak distance ``peak_px`` (true with the default
    tuning but for the strides of a few least radii: 8.0-8.3 px gives s = 5 > 4.8)."""
    return t.simple_aspect > 1.0 / max(1, math.ceil(a_min)) and s <= peak_px


def _in_box(m: Marker, row: NDArray[np.float64], s: int) -> bool:
    """Whether a marker's centre lies in a region's box (stats row x, y, w, h in subsampled
    pixels, stride ``s``)."""
    x, y, w, h = row[:4] * s
    return bool(x - s <= m.u <= x + w + s and y - s <= m.v <= y + h + s)


def region_stats(
    mask: NDArray[Any], min_area: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stats (x, y, w, h, area) and centroids of the 8-connected regions of a sparse mask.

    The same rows as ``cv2.connectedComponentsWithStats`` gives (ordered by each region's first
    pixel in raster order) for the regions whose bounding box holds at least ``min_area`` pixels (the others cannot
    pass the area gate): outer borders from ``cv2.findContours`` (several times cheaper on a
    mostly empty mask than labelling it) give each region's box, and labelling only that box
    gives its exact area and centroid.
    """
    contours, hier = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    rows: list[tuple[int, int, list[float], list[float]]] = []
    if hier is None:
        return np.empty((0, 5)), np.empty((0, 2))
    for c, hrow in zip(contours, hier[0], strict=True):
        if hrow[3] != -1:  # a hole's border
            continue
        x, y, w, h = cv2.boundingRect(c)
        if w * h < min_area:
            continue
        x0, y0 = int(c[0, 0, 0]), int(c[0, 0, 1])  # topmost, then leftmost pixel of the region
        crop = mask[y : y + h, x : x + w]
        _n, lab, st, ce = cv2.connectedComponentsWithStats(crop, connectivity=8)
        k = int(lab[y0 - y, x0 - x])
        a = float(st[k, cv2.CC_STAT_AREA])
        rows.append((y0, x0, [x, y, w, h, a], [float(ce[k, 0]) + x, float(ce[k, 1]) + y]))
    rows.sort(key=lambda r: (r[0], r[1]))
    if not rows:
        return np.empty((0, 5)), np.empty((0, 2))
    return np.array([r[2] for r in rows], float), np.array([r[3] for r in rows], float)


def split_regions(
    view: ImageView,
    cal: MarkerCalibration,
    p: DetectionParams,
    stats: NDArray[np.float64],
    s: int,
    r_lo: float,
    *,
    strong_only: bool = False,
) -> Candidates:
    """Ball candidates in each region (stats rows x, y, w, h, area in subsampled pixels) from
    the peaks of its full-resolution distance transform; touching balls give one each. With
    ``strong_only`` only the region's strong-chroma part is searched (:func:`_strong_part`)."""
    t = p.tuning
    us: list[float] = []
    vs: list[float] = []
    rs: list[float] = []
    pad = 2 * s + 2
    # a region that can hold a ball and a ground of its hue: a disc of twice the least radius
    strong_min_area = math.pi * (t.split_strong_min_r * r_lo / s) ** 2
    peak_at = _peak_settings(p, r_lo)
    for x, y, w, h, area in stats:
        x0 = max(0, int(x * s) - pad)
        y0 = max(0, int(y * s) - pad)
        x1 = min(view.width, int((x + w) * s) + pad)
        y1 = min(view.height, int((y + h) * s) + pad)
        m = close_fill(view_mask(view, cal, (x0, y0, x1, y1)), t.split_close_px)
        pieces = [] if strong_only else _window_pieces(m, p, peak_at)
        strong = (
            _strong_part(view, cal, p, m, (x0, y0, x1, y1)) if area >= strong_min_area else None
        )
        if strong is not None:
            strong = close_fill(strong, t.split_close_px)
            # a piece as wide as the largest ball or wider (its radius was capped), or one whose
            # disc is mostly weak chroma, is ground of the marker's hue, which hides no ball it
            # covers (a shaded yellow ball beside sunlit yellowish ground, unseen seed 601)
            balls = [
                q
                for q in pieces
                if q[2] < p.max_radius_px and _disc_share(strong, q) >= t.split_strong_piece
            ]
            pieces += [
                q
                for q in _window_pieces(strong, p, peak_at)
                if all(
                    math.hypot(q[0] - fx, q[1] - fy) > t.split_separation * max(q[2], fr)
                    for fx, fy, fr in balls
                )
            ]
        for cx, cy, rr in pieces:
            us.append(cx + x0)
            vs.append(cy + y0)
            rs.append(rr)
    return Candidates(u=np.asarray(us, float), v=np.asarray(vs, float), r=np.asarray(rs, float))


def _peak_settings(p: DetectionParams, r_lo: float) -> tuple[float, float, int]:
    """(floor, thr, k2) of :func:`_window_pieces`: the least distance of a ball's peak to the
    background, the same in the precision the float32 distances are compared with, and the
    width of the local-maximum window."""
    t = p.tuning
    floor = max(t.split_peak_min_px, t.split_peak_r * r_lo)
    # numpy compares a float32 array with a Python float in float32 (NEP 50), with a numpy
    # float64 in float64: the peak test (``dt >= floor``) it replaces did either
    thr = float(np.asarray(floor, np.result_type(np.float32, floor)))
    return floor, thr, max(3, round(t.split_window_r * r_lo) * 2 + 1)


def _window_pieces(
    m: NDArray[Any], p: DetectionParams, peak_at: tuple[float, float, int]
) -> list[tuple[float, float, float]]:
    """The ball-sized pieces (centre, inscribed radius; window pixels) of a window's closed and
    filled mask, from the peaks of its distance transform (``dt_peaks``), largest first."""
    t = p.tuning
    floor, thr, k = peak_at
    dt = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    centre, at = dt_peaks(dt, floor, thr, np.float32(1e-3), k)
    # largest first: numpy's order of the same float32 values as before (equal ones included)
    order = np.argsort(-at) if at.shape[0] > 1 else range(at.shape[0])
    found: list[tuple[float, float, float]] = []
    for j in order:
        cx, cy = float(centre[j, 0]), float(centre[j, 1])
        # A window without a background pixel (a frame-filling patch of marker colour) has
        # a distance transform of FLT_MAX everywhere; no marker is larger than the largest.
        rr = min(float(at[j]), p.max_radius_px)
        if all(
            math.hypot(cx - fx, cy - fy) > t.split_separation * max(rr, fr) for fx, fy, fr in found
        ):
            found.append((cx, cy, rr))
    return _separate_pieces(found, t.split_overlap, t.split_dominant)


def _strong_part(
    view: ImageView,
    cal: MarkerCalibration,
    p: DetectionParams,
    m: NDArray[Any],
    box: tuple[int, int, int, int],
) -> NDArray[Any] | None:
    """The part of a window's mask whose chroma per unit brightness (that of
    :func:`~orbitscan.core.markers.coverage.relative_chroma`) is at least
    ``split_strong_chroma`` of the region's high one (its 99th percentile), when that leaves
    out a good part of it; else None (the compiled
    :func:`~orbitscan.core.markers.kernels.strong.strong_part`).

    A ground near the marker's hue (yellow balls on dry grass) passes the hue test and merges
    with the balls on it into one region whose distance-transform peaks lie in the ground;
    the balls keep their own, stronger chroma. Per unit brightness, so that a ball in a shadow
    beside sunlit ground keeps it too (its plain chroma had fallen to the ground's: unseen
    seeds 601 and 614 at 1920x1080, yellow).
    """
    t = p.tuning
    found, strong = strong_part(
        view.array, np.asarray(view.rgb_index, np.intp), float(view.scale), box[0], box[1],
        np.ascontiguousarray(m), contiguous_f64(cal.chroma_direction), float(t.corner_dark),
        float(t.split_strong_chroma), float(t.split_strong_share),
    )  # fmt: skip
    return strong if found else None


def _disc_share(mask: NDArray[Any], piece: tuple[float, float, float]) -> float:
    """The share of a piece's disc (centre, radius; window pixels) that is set in ``mask``."""
    cx, cy, rr = piece
    h, w = mask.shape
    x0, x1 = max(0, math.floor(cx - rr)), min(w, math.ceil(cx + rr) + 1)
    y0, y1 = max(0, math.floor(cy - rr)), min(h, math.ceil(cy + rr) + 1)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    disc = np.hypot(xx - cx, yy - cy) <= rr
    n = int(np.count_nonzero(disc))
    return float(np.count_nonzero(mask[y0:y1, x0:x1][disc])) / n if n else 0.0


def _separate_pieces(
    found: list[tuple[float, float, float]], overlap: float, dominant: float
) -> list[tuple[float, float, float]]:
    """The pieces (centre, inscribed radius) of one region that can be balls on their own.

    Touching balls are discs that barely overlap: their centres are ~r1 + r2 apart (measured on
    touching pairs: >= 0.93 (r1 + r2)). Pieces nearer than ``overlap`` (r1 + r2) are parts of one
    elongated or lobed shape (a capsule's distance transform is a ridge of peaks along its axis,
    ~0.4 (r1 + r2) apart): both go, unless one is ``dominant`` times the other's radius (a ball
    with a small blob against it), when only the smaller goes.
    """
    drop = [False] * len(found)
    for i, (xi, yi, ri) in enumerate(found):
        for j in range(i + 1, len(found)):
            xj, yj, rj = found[j]
            if math.hypot(xi - xj, yi - yj) >= overlap * (ri + rj):
                continue
            if ri >= dominant * rj:
                drop[j] = True
            elif rj >= dominant * ri:
                drop[i] = True
            else:
                drop[i] = drop[j] = True
    return [piece for piece, gone in zip(found, drop, strict=True) if not gone]

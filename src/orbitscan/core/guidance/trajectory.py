"""The metric estimator: heading error and distance to the marker trajectory from one frame.

Every marker centre is cast onto the ground plane with the known camera height, gimbal pitch and
intrinsics (:func:`~orbitscan.core.guidance.geometry.ground_points`); a local circle fitted to
the near markers gives the heading error (rad, same sign as the paper's alpha) and the horizontal
distance (m) to the trajectory along the camera axis, with one-sigma uncertainties. One false
marker is rejected by leave-one-out on the fit residual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.frames import wrap_angle
from orbitscan.core.guidance.circle import convex_hull_order, fit_circle
from orbitscan.core.guidance.geometry import (
    ViewGeometry,
    as_marker_uv,
    ground_points,
    moved_points,
)
from orbitscan.core.guidance.results import EstimationFailure, TrajectoryEstimate

__all__ = ["GuidanceParams", "estimate_trajectory"]

_EPS: Final = 1e-9


@dataclass(frozen=True, kw_only=True, slots=True)
class GuidanceParams:
    """Tuning of the geometric estimator."""

    pixel_sigma_px: float = 0.5  # centroid noise of the marker detector (notes/markers.md)
    local_markers: int = 2  # hull neighbours used on each side of the near edge
    residual_tol_m: float = 0.08  # circle-fit RMS above this triggers outlier rejection
    residual_tol_frac: float = 0.02  # ... or this fraction of the mean marker range
    outlier_floor_m: float = 0.015  # below this RMS a fit is never questioned
    outlier_ratio: float = 0.3  # drop a marker when that cuts the fit RMS to this fraction
    max_range_m: float = 60.0  # ground points farther than this are not markers of ours
    min_radius_m: float = 0.5  # a fitted trajectory curvature radius below this is rejected
    anchor_near_pair: bool = True  # local arc through the two balls straddling the axis
    # leave-one-out never drops a ball the fit without it would enclose (see _inside)
    keep_inside: bool = True
    # the servo steers on the marker map's curve (core/markermap), not on one frame's balls
    marker_map: bool = True

    def __post_init__(self) -> None:
        if not self.pixel_sigma_px > 0:
            raise ValueError(f"pixel_sigma_px must be > 0, got {self.pixel_sigma_px}")
        if not 1 <= self.local_markers <= 6:
            raise ValueError(f"local_markers must be in 1..6, got {self.local_markers}")
        if not self.residual_tol_m > 0 or not self.residual_tol_frac >= 0:
            raise ValueError("residual_tol_m must be > 0 and residual_tol_frac >= 0")
        if not self.max_range_m > 0 or not self.min_radius_m > 0:
            raise ValueError("max_range_m and min_radius_m must be > 0")


@dataclass(frozen=True, slots=True)
class _Local:
    heading_error: float
    distance_m: float
    curvature: float
    residual: float
    used: tuple[int, ...]
    model: str


def _local_model(
    p: NDArray[np.float64], candidates: list[int], params: GuidanceParams
) -> _Local | EstimationFailure:
    """Near edge on the hull of the candidate ground points, then a local circle or chord."""
    pts = p[candidates]
    hull = convex_hull_order(pts)
    if len(hull) < 2:
        return EstimationFailure(reason="fewer than 2 usable markers on the ground")
    # the hull edge crossing the forward axis (y = 0) nearest to the camera
    best: tuple[int, int] | None = None
    best_x = math.inf
    n = len(hull)
    for k in range(n if n > 2 else 1):
        a, b = hull[k], hull[(k + 1) % n]
        ya, yb = pts[a, 1], pts[b, 1]
        if (ya > 0) == (yb > 0) or abs(yb - ya) < _EPS:
            continue
        x = pts[a, 0] + (0.0 - ya) * (pts[b, 0] - pts[a, 0]) / (yb - ya)
        if 0 < x < best_x:
            best_x, best = x, (k, (k + 1) % n)
    if best is None:
        left = int(np.sum(pts[:, 1] > 0))
        side = "right" if left == len(pts) else "left" if left == 0 else "near"
        return EstimationFailure(
            reason=f"no marker segment crosses the camera axis ({side} side empty)"
        )
    ka, kb = best
    m = params.local_markers
    if n > 2:
        # hull neighbours on both sides of the near edge, not wrapping onto the far side
        chosen = [hull[ka], hull[kb]]
        for s in range(1, m):
            for c in (hull[(ka - s) % n], hull[(kb + s) % n]):
                if c not in chosen:
                    chosen.append(c)
    else:
        chosen = [hull[ka], hull[kb]]
    used = tuple(candidates[c] for c in chosen)
    a_pt, b_pt = pts[hull[ka]], pts[hull[kb]]
    if len(chosen) >= 3:
        centre, radius, residual = fit_circle(pts[chosen])
        half = 0.5 * float(np.linalg.norm(b_pt - a_pt))
        if params.anchor_near_pair and radius > half and centre[0] > 0:
            # keep the fitted curvature but pass the arc exactly through the two balls that
            # straddle the axis: on an ellipse the least-squares circle drifts off them
            mid = 0.5 * (a_pt + b_pt)
            chord = b_pt - a_pt
            n_far = np.array([chord[1], -chord[0]]) / (2.0 * half)
            if n_far @ (centre - mid) < 0:
                n_far = -n_far
            centre = mid + n_far * math.sqrt(radius**2 - half**2)
        if radius >= params.min_radius_m and centre[0] > 0 and radius > abs(centre[1]):
            x = centre[0] - math.sqrt(radius**2 - centre[1] ** 2)
            normal = centre - np.array([x, 0.0])
            return _Local(
                heading_error=math.atan2(normal[1], normal[0]),
                distance_m=float(x),
                curvature=1.0 / radius,
                residual=residual,
                used=used,
                model="circle",
            )
    d = b_pt - a_pt
    normal = np.array([d[1], -d[0]])
    if normal[0] < 0:
        normal = -normal
    return _Local(
        heading_error=math.atan2(normal[1], normal[0]),
        distance_m=float(best_x),
        curvature=0.0,
        residual=0.0,
        used=used,
        model="chord",
    )


def estimate_trajectory(
    markers_uv: ArrayLike,
    geometry: ViewGeometry,
    *,
    target_distance_m: float | None = None,
    params: GuidanceParams | None = None,
    motion: tuple[float, float, float] | None = None,
) -> TrajectoryEstimate | EstimationFailure:
    """Heading error and distance to the marker trajectory from one frame (metric estimator).

    Parameters
    ----------
    markers_uv : (N, 2) array, pixels
        Detected marker centres (u right, v down) in the image described by ``geometry``.
    geometry : ViewGeometry
        Intrinsics of that image, camera height above ground, gimbal pitch, marker radius.
    target_distance_m : float, optional
        The distance to hold (recorded at the start pose); gives ``distance_error_m``.
    params : GuidanceParams, optional
    motion : (forward m, left m, yaw rad), optional
        How the camera moved since the image was taken (the vehicle's own odometry, in the
        image's heading frame; yaw counter-clockwise): the estimate is then of the pose after
        that motion, not of the pose in the image. An analysis that takes seconds (the paper's
        tablet, ~3 s) otherwise corrects where the drone was, not where it is.

    Returns
    -------
    TrajectoryEstimate or EstimationFailure

    Examples
    --------
    A ring of radius 4 m, camera 3 m outside it at 2.5 m height, facing the centre:

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> from orbitscan.core.frames import world_from_camera, transform_points
    >>> k = CameraIntrinsics(fx=400, fy=400, cx=319.5, cy=239.5, width_px=640, height_px=480)
    >>> ring = np.array([[4 * math.cos(a), 4 * math.sin(a), 0.0] for a in np.radians(np.arange(0, 360, 30))])
    >>> pose = world_from_camera([0, -7, 2.5], math.pi / 2, -0.6)
    >>> pc = transform_points(np.linalg.inv(pose), ring)
    >>> uv = k.project(pc)
    >>> uv = uv[k.in_image(uv)]
    >>> est = estimate_trajectory(uv, ViewGeometry(intrinsics=k, height_m=2.5, gimbal_pitch=-0.6))
    >>> round(est.distance_m, 3), round(abs(est.heading_error), 6), est.model
    (3.0, 0.0, 'circle')
    """
    params = params or GuidanceParams()
    uv = as_marker_uv(markers_uv)
    if len(uv) < 2:
        return EstimationFailure(reason=f"{len(uv)} marker(s) visible, need at least 2")
    p = moved_points(ground_points(uv, geometry), motion)
    ok = np.isfinite(p).all(axis=1) & (np.linalg.norm(p, axis=1) <= params.max_range_m)
    candidates = [int(i) for i in np.flatnonzero(ok)]
    if len(candidates) < 2:
        return EstimationFailure(
            reason=f"{len(candidates)} marker(s) on the ground within {params.max_range_m} m, need 2"
        )
    tol = max(
        params.residual_tol_m,
        params.residual_tol_frac * float(np.mean(np.linalg.norm(p[candidates], axis=1))),
    )
    chosen, rejected = _leave_one_out(p, candidates, tol, params)
    if isinstance(chosen, EstimationFailure):
        return chosen
    h_sigma, d_sigma = _uncertainty(uv, p, chosen, geometry, params, motion)
    target = float("nan") if target_distance_m is None else float(target_distance_m)
    return TrajectoryEstimate(
        heading_error=chosen.heading_error,
        distance_m=chosen.distance_m,
        distance_error_m=chosen.distance_m - target,
        heading_sigma=h_sigma,
        distance_sigma_m=d_sigma,
        curvature_per_m=chosen.curvature,
        n_used=len(chosen.used),
        model=chosen.model,
        rejected=rejected,
        residual_m=chosen.residual,
        points_in_heading=p,
    )


def _leave_one_out(
    p: NDArray[np.float64], candidates: list[int], tol: float, params: GuidanceParams
) -> tuple[_Local | EstimationFailure, tuple[int, ...]]:
    """The local model over all candidates, or over all but the one false marker whose removal
    leaves a consistent fit within ``tol`` (m); with the rejected index."""
    base = _local_model(p, candidates, params)
    chosen = base
    rejected: tuple[int, ...] = ()
    if len(candidates) >= 4:
        # leave-one-out: a false marker on the hull bends the local circle; dropping it leaves
        # a consistent fit over at least four markers
        best: _Local | None = None
        best_k = -1
        for k in candidates:
            trial = _local_model(p, [c for c in candidates if c != k], params)
            if (
                isinstance(trial, _Local)
                and trial.model == "circle"
                and len(trial.used) >= 4
                and (best is None or trial.residual < best.residual)
                and not (params.keep_inside and _inside(p[k], trial, tol))
            ):
                best, best_k = trial, k
        if best is not None and best.residual <= tol:
            base_res = math.inf if isinstance(base, EstimationFailure) else base.residual
            if base_res > tol or (
                base_res > params.outlier_floor_m
                and best.residual < params.outlier_ratio * base_res
            ):
                chosen, rejected = best, (best_k,)
    return chosen, rejected


def _uncertainty(
    uv: NDArray[np.float64],
    p: NDArray[np.float64],
    chosen: _Local,
    geometry: ViewGeometry,
    params: GuidanceParams,
    motion: tuple[float, float, float] | None,
) -> tuple[float, float]:
    """One-sigma heading (rad) and distance (m) of the chosen model: the pixel noise
    propagated, plus what its fit residual or the chord model leaves unexplained."""
    h_sigma, d_sigma = _propagate(uv, chosen, geometry, params, motion)
    # an unexplained fit residual adds to the uncertainty
    if chosen.model == "circle" and len(chosen.used) > 3:
        d_sigma = math.hypot(d_sigma, chosen.residual)
        span = float(np.ptp(p[list(chosen.used), 1])) + _EPS
        h_sigma = math.hypot(h_sigma, 2.0 * chosen.residual / span)
    if chosen.model == "chord":
        # the chord's slope differs from the tangent at the crossing by up to half the chord angle
        d_sigma = math.hypot(d_sigma, 0.05 * chosen.distance_m)
    return h_sigma, d_sigma


def _inside(q: NDArray[np.float64], local: _Local, tol: float) -> bool:
    """Whether ground point ``q`` lies inside the local circle by more than ``tol`` (m).

    A false marker that bends the near edge lies between the camera and the trajectory, outside
    its circle; a true ball dropped because a neighbour was missed (the fit without it is
    smoother) lies inside the trial circle, which then bulges past it towards the camera.
    """
    if local.model != "circle" or not local.curvature > 0:
        return False
    r = 1.0 / local.curvature
    he = local.heading_error
    centre = np.array([local.distance_m + r * math.cos(he), r * math.sin(he)])
    return bool(np.linalg.norm(q - centre) < r - tol)


def _propagate(
    uv: NDArray[np.float64],
    local: _Local,
    geometry: ViewGeometry,
    params: GuidanceParams,
    motion: tuple[float, float, float] | None = None,
) -> tuple[float, float]:
    """One-sigma heading and distance uncertainty from pixel noise, by finite differences."""
    used = list(local.used)
    base_uv = uv[used]
    s = params.pixel_sigma_px
    var_h = 0.0
    var_d = 0.0
    for r in range(len(used)):
        for c in range(2):
            q = base_uv.copy()
            q[r, c] += s
            pts = moved_points(ground_points(q, geometry), motion)
            trial = _local_model(pts, list(range(len(used))), params)
            if isinstance(trial, _Local) and trial.model == local.model:
                var_h += wrap_angle(trial.heading_error - local.heading_error) ** 2
                var_d += (trial.distance_m - local.distance_m) ** 2
    return math.sqrt(var_h), math.sqrt(var_d)

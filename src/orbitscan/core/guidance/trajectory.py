"""Where the drone stands relative to the marker trajectory: alpha, y_T and metric estimates.

Three estimators of the seed paper's navigation quantities (Mentasti & Pedersini 2019, §3.3-3.4):

- :func:`estimate_alpha`: the slope of the imaged near trajectory segment (the paper's attitude
  measure); ``alpha > 0`` means the line rises from left to right and the drone must rotate
  counter-clockwise.
- :func:`estimate_yt`: the image row where that segment crosses the vertical mid-line.
- :func:`estimate_trajectory` (the default): every marker centre is cast onto the ground plane
  with the known camera height, gimbal pitch and intrinsics; a local circle fitted to the near
  markers gives the heading error (rad, same sign as alpha) and the horizontal distance (m) to
  the trajectory along the camera axis, with one-sigma uncertainties. One false marker is
  rejected by leave-one-out on the fit residual.

The *heading frame* used for ground points is the camera's horizontal frame: origin on the ground
below the camera, x forward (the horizontal projection of the optical axis), y left.

Each estimator returns a falsy :class:`EstimationFailure` with the reason when it cannot answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera

__all__ = [
    "AlphaEstimate",
    "EstimationFailure",
    "GuidanceParams",
    "TrajectoryEstimate",
    "ViewGeometry",
    "YtEstimate",
    "alpha_gain",
    "distance_gain_m_per_px",
    "estimate_alpha",
    "estimate_trajectory",
    "estimate_yt",
    "fit_circle",
    "ground_points",
    "tangent_alpha",
    "tangent_yt",
    "yaw_correction",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class EstimationFailure:
    """An estimate that could not be made; falsy, carries the reason."""

    reason: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True, kw_only=True, slots=True)
class ViewGeometry:
    """What is known about the camera when a frame is analysed.

    ``height_m`` is the camera centre above the ground plane; marker centres lie at
    ``marker_radius_m`` above it (balls resting on the ground). ``gimbal_pitch`` < 0 looks down.
    """

    intrinsics: CameraIntrinsics
    height_m: float
    gimbal_pitch: float
    marker_radius_m: float = 0.0

    def __post_init__(self) -> None:
        if not self.height_m > self.marker_radius_m:
            raise ValueError(
                f"height_m must exceed marker_radius_m ({self.marker_radius_m}), got {self.height_m}"
            )
        if not -math.pi / 2 <= self.gimbal_pitch < 0.0:
            raise ValueError(
                f"gimbal_pitch must be in [-pi/2, 0) rad (looking down), got {self.gimbal_pitch}"
            )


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

    def __post_init__(self) -> None:
        if not self.pixel_sigma_px > 0:
            raise ValueError(f"pixel_sigma_px must be > 0, got {self.pixel_sigma_px}")
        if not 1 <= self.local_markers <= 6:
            raise ValueError(f"local_markers must be in 1..6, got {self.local_markers}")
        if not self.residual_tol_m > 0 or not self.residual_tol_frac >= 0:
            raise ValueError("residual_tol_m must be > 0 and residual_tol_frac >= 0")
        if not self.max_range_m > 0 or not self.min_radius_m > 0:
            raise ValueError("max_range_m and min_radius_m must be > 0")


@dataclass(frozen=True, kw_only=True, slots=True)
class AlphaEstimate:
    """The paper's attitude measure from the near segment (rad; > 0: rotate counter-clockwise)."""

    alpha: float
    left_uv: tuple[float, float]
    right_uv: tuple[float, float]

    def __bool__(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True, slots=True)
class YtEstimate:
    """Row (px, v down) where the near segment crosses the vertical mid-line."""

    y_t: float
    left_uv: tuple[float, float]
    right_uv: tuple[float, float]

    def __bool__(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True, slots=True)
class TrajectoryEstimate:
    """Metric pose of the camera relative to the marker trajectory.

    ``heading_error`` (rad) is the rotation, counter-clockwise positive, that turns the camera
    axis onto the inward normal of the trajectory where the axis crosses it (same sign as the
    paper's alpha). ``distance_m`` is the horizontal distance along the axis to that crossing;
    ``distance_error_m = distance_m - target`` when a target was given (NaN otherwise).
    ``curvature_per_m`` is 1/R of the trajectory there (> 0 when it bends away from the camera
    around the object; 0 for the two-marker chord model).
    """

    heading_error: float
    distance_m: float
    distance_error_m: float
    heading_sigma: float
    distance_sigma_m: float
    curvature_per_m: float
    n_used: int
    model: str  # "circle" or "chord"
    rejected: tuple[int, ...] = ()
    residual_m: float = 0.0
    points_in_heading: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 2)))

    def __bool__(self) -> bool:
        return True

    @property
    def path_radius_m(self) -> float:
        """Radius of the camera's path around the trajectory's local centre (m): 1 / curvature
        plus the distance, the centre's distance ahead along the axis; inf for the chord."""
        curvature = self.curvature_per_m
        return (1.0 / curvature if curvature > 0 else math.inf) + self.distance_m


_EPS: Final = 1e-9


def _as_uv(uv: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(uv, dtype=float)
    if arr.size == 0:
        return np.empty((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"marker centres must have shape (N, 2) pixels, got {arr.shape}")
    return arr


def _near_pair(uv: NDArray[np.float64], cx: float) -> tuple[int, int] | EstimationFailure:
    """The left/right pair whose segment crosses u = cx lowest in the image (the near edge)."""
    left = np.flatnonzero(uv[:, 0] < cx)
    right = np.flatnonzero(uv[:, 0] >= cx)
    if len(uv) < 2:
        return EstimationFailure(reason=f"{len(uv)} marker(s) visible, need at least 2")
    if len(left) == 0 or len(right) == 0:
        side = "left" if len(left) == 0 else "right"
        return EstimationFailure(reason=f"no marker on the {side} of the mid-line")
    best: tuple[int, int] | None = None
    best_v = -math.inf
    for i in left:
        for j in right:
            du = uv[j, 0] - uv[i, 0]
            if du < _EPS:
                continue
            v = uv[i, 1] + (cx - uv[i, 0]) * (uv[j, 1] - uv[i, 1]) / du
            if v > best_v:
                best_v, best = v, (int(i), int(j))
    if best is None:
        return EstimationFailure(reason="markers on both sides coincide with the mid-line")
    return best


def estimate_alpha(
    markers_uv: ArrayLike, intrinsics: CameraIntrinsics
) -> AlphaEstimate | EstimationFailure:
    """The paper's alpha (§3.3): slope of the near segment crossing the vertical mid-line.

    Parameters
    ----------
    markers_uv : (N, 2) array, pixels
        Marker centres (u right, v down).
    intrinsics : CameraIntrinsics
        Gives the mid-line ``u = cx``.

    Returns
    -------
    AlphaEstimate or EstimationFailure
        ``alpha`` in radians, positive when the segment rises from left to right (rotate
        counter-clockwise), negative when it falls.

    Examples
    --------
    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(fx=500, fy=500, cx=319.5, cy=239.5, width_px=640, height_px=480)
    >>> est = estimate_alpha([[100, 400], [500, 360]], k)  # rises to the right
    >>> round(math.degrees(est.alpha), 2)
    5.71
    >>> bool(estimate_alpha([[100, 400]], k))
    False
    """
    uv = _as_uv(markers_uv)
    pair = _near_pair(uv, intrinsics.cx)
    if isinstance(pair, EstimationFailure):
        return pair
    i, j = pair
    alpha = math.atan2(uv[i, 1] - uv[j, 1], uv[j, 0] - uv[i, 0])
    return AlphaEstimate(
        alpha=alpha,
        left_uv=(float(uv[i, 0]), float(uv[i, 1])),
        right_uv=(float(uv[j, 0]), float(uv[j, 1])),
    )


def estimate_yt(
    markers_uv: ArrayLike, intrinsics: CameraIntrinsics
) -> YtEstimate | EstimationFailure:
    """The paper's y_T (§3.4): row where the near segment crosses the vertical mid-line.

    Rows grow downwards (OpenCV), so a larger ``y_t`` means the trajectory is nearer.

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(fx=500, fy=500, cx=319.5, cy=239.5, width_px=640, height_px=480)
    >>> estimate_yt([[119.5, 400], [519.5, 360]], k).y_t
    380.0
    """
    uv = _as_uv(markers_uv)
    pair = _near_pair(uv, intrinsics.cx)
    if isinstance(pair, EstimationFailure):
        return pair
    i, j = pair
    t = (intrinsics.cx - uv[i, 0]) / (uv[j, 0] - uv[i, 0])
    y_t = float(uv[i, 1] + t * (uv[j, 1] - uv[i, 1]))
    return YtEstimate(
        y_t=y_t,
        left_uv=(float(uv[i, 0]), float(uv[i, 1])),
        right_uv=(float(uv[j, 0]), float(uv[j, 1])),
    )


def yaw_correction(alpha: float, *, alpha_min: float, k_p: float) -> float:
    """The paper's law (2): psi = k_P * alpha when |alpha| > alpha_min, else 0 (rad, CCW > 0).

    >>> round(yaw_correction(math.radians(5), alpha_min=math.radians(2), k_p=0.8), 4)
    0.0698
    >>> yaw_correction(math.radians(1), alpha_min=math.radians(2), k_p=0.8)
    0.0
    """
    return k_p * alpha if abs(alpha) > alpha_min else 0.0


def distance_gain_m_per_px(geometry: ViewGeometry, y_t: float) -> float:
    """dD/dy_T: metres of horizontal distance per pixel row at row ``y_t`` (the paper's k_S).

    The paper found k_S ~ 2 cm/px for its drone and camera; this is the same quantity from the
    geometry D = h / tan(theta + phi), so it scales with height, pitch and focal length.
    """
    k = geometry.intrinsics
    h = geometry.height_m - geometry.marker_radius_m
    phi = math.atan2(y_t - k.cy, k.fy)  # below the optical axis
    depression = -geometry.gimbal_pitch + phi
    if depression <= 1e-3:
        raise ValueError(f"row {y_t:.1f} px looks at or above the horizon; no distance gain")
    dphi_dv = k.fy / (k.fy**2 + (y_t - k.cy) ** 2)
    return h / math.sin(depression) ** 2 * dphi_dv


def ground_points(markers_uv: ArrayLike, geometry: ViewGeometry) -> NDArray[np.float64]:
    """Cast marker centres onto the plane of marker centres, in the heading frame.

    Parameters
    ----------
    markers_uv : (N, 2) array, pixels
    geometry : ViewGeometry

    Returns
    -------
    (N, 2) array, metres
        x forward, y left of the point below the camera; rows whose ray does not reach the
        plane (at or above the horizon) are NaN.
    """
    uv = _as_uv(markers_uv)
    if len(uv) == 0:
        return np.empty((0, 2))
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    rays = geometry.intrinsics.ray(uv) @ pose[:3, :3].T
    dz = geometry.marker_radius_m - geometry.height_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = dz / rays[:, 2]
    pts = rays[:, :2] * t[:, None]
    pts[~(rays[:, 2] < -1e-6)] = np.nan
    return pts


def fit_circle(points: ArrayLike) -> tuple[NDArray[np.float64], float, float]:
    """Least-squares circle through 2D points (N >= 3): (centre, radius, RMS residual).

    Algebraic (Kasa) fit refined by a few Gauss-Newton steps on the geometric distance.

    >>> t = np.linspace(0, 1, 5)
    >>> c, r, res = fit_circle(np.c_[2 + 3 * np.cos(t), -1 + 3 * np.sin(t)])
    >>> np.round(c, 6).tolist(), round(r, 6), res < 1e-9
    ([2.0, -1.0], 3.0, True)
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        raise ValueError(f"a circle needs at least 3 points, got {len(p)}")
    mean = p.mean(axis=0)
    q = p - mean
    a = np.c_[2 * q, np.ones(len(q))]
    b = (q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 0.0))
    for _ in range(5):
        d = q - c
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist < _EPS, _EPS, dist)
        res = dist - r
        jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c = c + step[:2]
        r = r + step[2]
    res = np.linalg.norm(q - c, axis=1) - r
    return c + mean, abs(float(r)), float(np.sqrt(np.mean(res**2)))


def _convex_hull_order(p: NDArray[np.float64]) -> list[int]:
    """Indices of the convex hull of 2D points, counter-clockwise (monotone chain)."""
    idx = sorted(range(len(p)), key=lambda k: (p[k, 0], p[k, 1]))
    if len(idx) <= 2:
        return idx

    def cross(o: int, a: int, b: int) -> float:
        return float(
            (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])
        )

    lower: list[int] = []
    for k in idx:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], k) <= 0:
            lower.pop()
        lower.append(k)
    upper: list[int] = []
    for k in reversed(idx):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], k) <= 0:
            upper.pop()
        upper.append(k)
    return lower[:-1] + upper[:-1]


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
    hull = _convex_hull_order(pts)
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
    uv = _as_uv(markers_uv)
    if len(uv) < 2:
        return EstimationFailure(reason=f"{len(uv)} marker(s) visible, need at least 2")
    p = _moved(ground_points(uv, geometry), motion)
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
    if isinstance(chosen, EstimationFailure):
        return chosen
    h_sigma, d_sigma = _propagate(uv, chosen, geometry, params, motion)
    # an unexplained fit residual adds to the uncertainty
    if chosen.model == "circle" and len(chosen.used) > 3:
        d_sigma = math.hypot(d_sigma, chosen.residual)
        span = float(np.ptp(p[list(chosen.used), 1])) + _EPS
        h_sigma = math.hypot(h_sigma, 2.0 * chosen.residual / span)
    if chosen.model == "chord":
        # the chord's slope differs from the tangent at the crossing by up to half the chord angle
        d_sigma = math.hypot(d_sigma, 0.05 * chosen.distance_m)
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


def _moved(
    p: NDArray[np.float64], motion: tuple[float, float, float] | None
) -> NDArray[np.float64]:
    """Ground points of the heading frame seen from the pose after ``motion`` (see
    :func:`estimate_trajectory`): shifted by the displacement, then turned by minus the yaw."""
    if motion is None:
        return p
    dx, dy, dyaw = motion
    c, s = math.cos(dyaw), math.sin(dyaw)
    q = p - np.array([dx, dy])
    return np.c_[c * q[:, 0] + s * q[:, 1], -s * q[:, 0] + c * q[:, 1]]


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
            pts = _moved(ground_points(q, geometry), motion)
            trial = _local_model(pts, list(range(len(used))), params)
            if isinstance(trial, _Local) and trial.model == local.model:
                var_h += _wrap(trial.heading_error - local.heading_error) ** 2
                var_d += (trial.distance_m - local.distance_m) ** 2
    return math.sqrt(var_h), math.sqrt(var_d)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def tangent_alpha(est: TrajectoryEstimate, geometry: ViewGeometry, step_m: float = 0.2) -> float:
    """The paper's alpha measured on the smooth trajectory: the image slope of its tangent.

    §3.3 defines alpha as the angle of the tangent to the imaged trajectory where it crosses the
    mid-line, and approximates it by the segment between two markers. With sparse markers that
    segment turns by the full polygon angle at each marker, so the stop-and-go loop flips
    between two segments there; projecting the tangent of the local circle of
    :func:`estimate_trajectory` into the image keeps the paper's sign and scale without it.
    """
    he = est.heading_error
    p = np.array([est.distance_m, 0.0])
    t_left = np.array([-math.sin(he), math.cos(he)])
    pts = np.array([p + step_m * t_left, p - step_m * t_left])
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    world = np.c_[pts, np.full(2, geometry.marker_radius_m)]
    inv = np.linalg.inv(pose)
    cam = world @ inv[:3, :3].T + inv[:3, 3]
    uv = geometry.intrinsics.project(cam)
    (ul, vl), (ur, vr) = uv
    return math.atan2(vl - vr, ur - ul)


def alpha_gain(geometry: ViewGeometry, distance_m: float, probe: float = 0.02) -> float:
    """d(alpha)/d(heading error) for a straight trajectory at ``distance_m``: how much the image
    slope exaggerates (> 1) or understates (< 1) a yaw error in this view geometry."""
    est = TrajectoryEstimate(
        heading_error=probe,
        distance_m=distance_m,
        distance_error_m=0.0,
        heading_sigma=0.0,
        distance_sigma_m=0.0,
        curvature_per_m=0.0,
        n_used=2,
        model="chord",
    )
    return tangent_alpha(est, geometry) / probe


def tangent_yt(est: TrajectoryEstimate, geometry: ViewGeometry) -> float:
    """The paper's y_T on the smooth trajectory: image row (px) of the axis crossing P_T."""
    pose = world_from_camera([0.0, 0.0, geometry.height_m], 0.0, geometry.gimbal_pitch)
    inv = np.linalg.inv(pose)
    p = np.array([est.distance_m, 0.0, geometry.marker_radius_m])
    cam = inv[:3, :3] @ p + inv[:3, 3]
    return float(geometry.intrinsics.project(cam.reshape(1, 3))[0, 1])

"""Layout advice for the ground balls of a marker orbit: how many, how big, where.

The drone flies the orbit that :func:`orbitscan.core.planning.orbit.plan_orbit` plans around
the object's footprint at the standoff, at one height, yawed at the object, with the gimbal at
the given pitch. The balls lie on the ground curve that the image row ``aim_row_fraction`` down
the frame (centre column) sweeps along that orbit, kept outside the footprint, at equal arc
length. Their count is the smallest that keeps ``min_visible + spare`` whole balls in every view
(the seed asks for at least two); their diameter the smallest, rounded up to
``diameter_step_m``, that keeps the farthest ball in any view at ``reliable_min_px`` or more,
and it must leave the nearest at most ``max_radius_fraction`` of the frame's short side (a ball
that large would be cut by the frame in the views where it nears an edge). Everything is
checked by projecting every ball into every view with the camera model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera
from orbitscan.core.markers.params import check_range
from orbitscan.core.planning.orbit import OrbitParams, plan_orbit

F64 = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerLayoutParams:
    """What the advice aims at. Angles in radians; ``gimbal_pitch`` negative looks down."""

    height_m: float
    gimbal_pitch: float
    min_visible: int = 2  # the seed's rule of thumb: at least two balls in every view
    spare: int = 1  # balls in view beyond min_visible, so one hidden ball costs no view
    reliable_min_px: float = 3.0  # markers.ReferenceSizing: smallest radius found reliably
    max_radius_fraction: float = 0.05  # of the frame's short side, for the nearest ball
    aim_row_fraction: float = 0.7  # balls where this row (from the top) meets the ground
    diameter_step_m: float = 0.01  # diameters are rounded up to whole centimetres
    max_balls: int = 200

    def __post_init__(self) -> None:
        check_range("height_m", self.height_m, 0.1, 500.0)
        check_range("gimbal_pitch", self.gimbal_pitch, -math.pi / 2, 0.0)
        for name, lo, hi in (("min_visible", 1, 20), ("spare", 0, 20), ("max_balls", 3, 2000)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
        check_range("reliable_min_px", self.reliable_min_px, 1.0, 100.0)
        check_range("max_radius_fraction", self.max_radius_fraction, 0.001, 0.5)
        check_range("aim_row_fraction", self.aim_row_fraction, 0.0, 1.0)
        check_range("diameter_step_m", self.diameter_step_m, 1e-4, 1.0)


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerLayout:
    """The advice. ``balls_xy`` (N, 2) ENU metres on the ground; ``views_xyz`` (K, 3) and
    ``views_yaw`` (K,) the orbit's camera positions and yaws; ``visible`` (K,) whole balls in
    each view; ``radius_px`` the (smallest, largest) image radius of a ball in view;
    ``diameter_range_m`` the diameters that keep the farthest ball at ``reliable_min_px`` and
    the nearest under the frame cap. ``feasible`` False with ``reason`` when no count or size
    meets them (the layout is then the best found)."""

    count: int
    diameter_m: float
    balls_xy: F64
    ring_length_m: float
    spacing_m: float
    views_xyz: F64
    views_yaw: F64
    visible: NDArray[np.int64]
    required: int
    radius_px: tuple[float, float]
    diameter_range_m: tuple[float, float]
    feasible: bool
    reason: str = ""

    @property
    def min_visible(self) -> int:
        return int(self.visible.min()) if self.visible.size else 0

    @property
    def margin(self) -> int:
        """Balls in the worst view beyond the seed's two (``min_visible`` of the params)."""
        return self.min_visible - self.required


def plan_marker_layout(
    camera: CameraIntrinsics,
    orbit: OrbitParams,
    params: MarkerLayoutParams,
    *,
    footprint: F64 | Polygon | None = None,
) -> MarkerLayout:
    """The balls' count, diameter and ground positions for an orbit (see the module's text).

    ``orbit`` gives the object (circle, ellipse or ``footprint`` polygon, ENU metres) and the
    standoff (its ``altitude_m`` and levels are replaced by ``params.height_m`` and one level).
    Raises ``ValueError`` when the aim row does not meet the ground.
    """
    route = plan_orbit(
        camera,
        _one_level(orbit, params.height_m),
        footprint=footprint,
    ).route
    photos = [w for w in route.waypoints if w.take_photo and w.yaw is not None]
    views = np.array([w.position_in_world for w in photos], float)
    yaws = np.array([w.yaw for w in photos], float)
    if len(views) < 3:
        raise ValueError("the orbit has fewer than 3 shots; give a smaller angle step")
    poses = [world_from_camera(p, y, params.gimbal_pitch) for p, y in zip(views, yaws, strict=True)]
    curve = _aim_curve(camera, poses, params, orbit, footprint)
    obstacle = _object_shape(orbit, footprint)
    f = 0.5 * (camera.fx + camera.fy)
    cap_px = params.max_radius_fraction * min(camera.width_px, camera.height_px)
    radius_m = max(0.01, params.reliable_min_px * _mean_distance(poses, curve) / f)
    required = params.min_visible + params.spare
    count, balls, visible, dist = 0, curve[:0], np.zeros(len(views), np.int64), np.zeros(0)
    for _ in range(3):  # the size moves the frame margin a little: settle both
        count, balls, visible, dist = _fewest_balls(
            camera, poses, curve, radius_m, required, params, obstacle
        )
        if dist.size == 0:
            break
        d_far, d_near = float(dist.max()), float(dist.min())
        r_lo = _ball_radius_for_px(params.reliable_min_px, d_far, f)
        step = params.diameter_step_m
        new_r = math.ceil(2.0 * r_lo / step - 1e-9) * step / 2.0
        if abs(new_r - radius_m) < 1e-9:
            break
        radius_m = new_r
    visible, dist = _visibility(camera, poses, balls, radius_m, obstacle)  # at the final size
    if dist.size:
        d_far, d_near = float(dist.max()), float(dist.min())
        r_lo = _ball_radius_for_px(params.reliable_min_px, d_far, f)
        r_hi = _ball_radius_for_px(cap_px, d_near, f)
        px = (float(_px_of_ball(radius_m, d_far, f)), float(_px_of_ball(radius_m, d_near, f)))
    else:
        r_lo = r_hi = float("nan")
        px = (float("nan"), float("nan"))
    reason = ""
    if int(visible.min()) < required:
        reason = (
            f"at most {int(visible.min())} balls fit in the worst view with {count} on the ring "
            f"(needed {required}); lower the gimbal pitch or fly higher"
        )
    elif not r_lo <= r_hi:
        reason = (
            f"a ball large enough for the farthest view ({2 * r_lo:.3f} m) is over the frame cap "
            f"in the nearest ({2 * r_hi:.3f} m); fly higher or tilt the gimbal down"
        )
    length = _closed_length(curve)
    return MarkerLayout(
        count=count,
        diameter_m=2.0 * radius_m,
        balls_xy=balls,
        ring_length_m=length,
        spacing_m=length / max(count, 1),
        views_xyz=views,
        views_yaw=yaws,
        visible=visible,
        required=params.min_visible,
        radius_px=px,
        diameter_range_m=(2.0 * r_lo, 2.0 * r_hi),
        feasible=not reason,
        reason=reason,
    )


def visible_balls(
    camera: CameraIntrinsics,
    world_from_cam: F64,
    balls_xy: F64,
    radius_m: float,
    obstacle: Polygon | None = None,
) -> tuple[NDArray[np.bool_], F64]:
    """Which balls (N, 2 ground positions, radius ``radius_m``) a view sees whole, and their
    distances (m) from the camera: in front of it, their image disc inside the frame, and the
    line of sight clear of ``obstacle`` (the object's footprint, taken as tall)."""
    inside, dist = _visible_in_views(
        camera, np.asarray(world_from_cam, float)[None], balls_xy, radius_m, obstacle
    )
    return inside[0], dist[0]


def _visible_in_views(
    camera: CameraIntrinsics,
    poses: F64,
    balls_xy: F64,
    radius_m: float,
    obstacle: Polygon | None,
) -> tuple[NDArray[np.bool_], F64]:
    """:func:`visible_balls` for K views at once: ``poses`` (K, 4, 4) world_from_camera;
    returns whole-in-view (K, N) and distances (K, N), m."""
    k_views, n = len(poses), len(balls_xy)
    centres = np.c_[balls_xy, np.full(n, radius_m)]
    cam_from_world = np.linalg.inv(poses)
    p_cam = np.einsum("kij,nj->kni", cam_from_world[:, :3, :3], centres)
    p_cam += cam_from_world[:, None, :3, 3]
    dist = np.linalg.norm(p_cam, axis=2)
    uv = camera.project(p_cam.reshape(-1, 3)).reshape(k_views, n, 2)
    f = 0.5 * (camera.fx + camera.fy)
    margin = _px_of_ball(radius_m, dist, f)
    with np.errstate(invalid="ignore"):
        inside = (
            (p_cam[:, :, 2] > radius_m)
            & np.isfinite(uv).all(axis=2)
            & (uv[:, :, 0] >= -0.5 + margin)
            & (uv[:, :, 0] <= camera.width_px - 0.5 - margin)
            & (uv[:, :, 1] >= -0.5 + margin)
            & (uv[:, :, 1] <= camera.height_px - 0.5 - margin)
        )
    if obstacle is not None and inside.any():
        kk, ii = np.nonzero(inside)
        sights = shapely.linestrings(np.stack([poses[kk, :2, 3], balls_xy[ii]], axis=1))
        shapely.prepare(obstacle)
        inside[kk, ii] = ~shapely.intersects(obstacle, sights)
    return inside, dist


def _one_level(orbit: OrbitParams, height_m: float) -> OrbitParams:
    """The orbit at one height (the markers' ring is flown once, level)."""
    return replace(orbit, altitude_m=height_m, levels=1, top_cap=False, min_altitude_m=0.1)


def _aim_curve(
    camera: CameraIntrinsics,
    poses: list[F64],
    params: MarkerLayoutParams,
    orbit: OrbitParams,
    footprint: F64 | Polygon | None,
) -> F64:
    """Where the aim row's centre ray meets the ground in each view (K, 2), kept outside the
    object's footprint (moved back towards the drone when it falls on the object)."""
    v = params.aim_row_fraction * (camera.height_px - 1)
    ray_cam = camera.ray(np.array([[camera.cx, v]]))[0]
    obj = _object_shape(orbit, footprint)
    pts = []
    for pose in poses:
        d = pose[:3, :3] @ ray_cam
        c = pose[:3, 3]
        if d[2] >= -1e-6:
            raise ValueError(
                "the image row where balls would lie sees no ground at this gimbal pitch; "
                "accepted: a pitch looking down (e.g. -30 deg or lower)"
            )
        q = c + d * (-c[2] / d[2])
        xy = q[:2]
        if obj is not None and obj.buffer(0.05).contains(Point(xy)):
            # back along the ground towards the drone until clear of the object
            for t in np.linspace(0.0, 1.0, 41):
                p = xy + t * (c[:2] - xy)
                if not obj.buffer(0.05).contains(Point(p)):
                    xy = p
                    break
        pts.append(xy)
    return np.asarray(pts, float)


def _object_shape(orbit: OrbitParams, footprint: F64 | Polygon | None) -> Polygon | None:
    if footprint is not None:
        return footprint if isinstance(footprint, Polygon) else Polygon(np.asarray(footprint))
    a = orbit.object_radius_m
    if not a > 0:
        return None
    b = orbit.object_semi_minor_m if orbit.object_semi_minor_m is not None else a
    t = np.linspace(0, 2 * math.pi, 180, endpoint=False)
    x, y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(orbit.rotation_rad), math.sin(orbit.rotation_rad)
    cx, cy = orbit.center_xy
    return Polygon(np.c_[cx + c * x - s * y, cy + s * x + c * y])


def _fewest_balls(
    camera: CameraIntrinsics,
    poses: list[F64],
    curve: F64,
    radius_m: float,
    required: int,
    params: MarkerLayoutParams,
    obstacle: Polygon | None,
) -> tuple[int, F64, NDArray[np.int64], F64]:
    """The fewest balls at equal arc length on the curve that every view sees ``required`` of:
    (count, positions, whole balls per view, distances of the balls in view); when no count up
    to ``max_balls`` does, the fewest that reach the best worst view.

    Every count is tried in turn, but a count is first checked in the views that were worst for
    the counts before it: one of them short of what would change the answer rules the count out
    without projecting into the other views (the answer is the same as checking them all)."""
    stack = np.asarray(poses, float)
    worst_first = np.arange(len(stack))
    best: tuple[int, F64, NDArray[np.int64], F64] | None = None
    for n in range(3, params.max_balls + 1):
        balls = _along(curve, n)
        if best is not None:
            bar = int(best[2].min()) + 1  # the count matters only if its worst view reaches this
            few = worst_first[:_FIRST_VIEWS]
            seen, _ = _visibility(camera, stack[few], balls, radius_m, obstacle)
            if seen.min() < bar:
                short = few[int(np.argmin(seen))]
                worst_first = np.r_[short, worst_first[worst_first != short]]
                continue
        visible, d = _visibility(camera, stack, balls, radius_m, obstacle)
        worst_first = np.argsort(visible, kind="stable")
        if best is None or visible.min() > best[2].min():
            best = (n, balls, visible, d)
        if visible.min() >= required:
            return n, balls, visible, d
    assert best is not None
    return best


_FIRST_VIEWS = 4  # views checked first for each count (the worst so far)


def _visibility(
    camera: CameraIntrinsics,
    poses: list[F64] | F64,
    balls: F64,
    radius_m: float,
    obstacle: Polygon | None,
) -> tuple[NDArray[np.int64], F64]:
    """Whole balls in each view (K,) and the distances of every ball in view (all views)."""
    if len(poses) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    inside, dist = _visible_in_views(camera, np.asarray(poses, float), balls, radius_m, obstacle)
    return inside.sum(axis=1).astype(np.int64), dist[inside]


def _along(curve: F64, n: int) -> F64:
    """``n`` points at equal arc length on the closed polyline ``curve`` (K, 2)."""
    closed = np.vstack([curve, curve[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = (np.arange(n) + 0.5) / n * cum[-1]
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[k]) / np.maximum(seg[k], 1e-12)
    return closed[k] * (1 - t)[:, None] + closed[k + 1] * t[:, None]  # type: ignore[no-any-return]


def _closed_length(curve: F64) -> float:
    return float(np.linalg.norm(np.diff(np.vstack([curve, curve[:1]]), axis=0), axis=1).sum())


def _mean_distance(poses: list[F64], curve: F64) -> float:
    return float(
        np.mean(
            [np.linalg.norm(p[:3, 3] - np.r_[q, 0.0]) for p, q in zip(poses, curve, strict=True)]
        )
    )


def _px_of_ball(radius_m: float, dist: F64 | float, f: float) -> F64:
    """Image radius (px) of a ball of ``radius_m`` whose centre is ``dist`` from the camera."""
    d = np.maximum(np.asarray(dist, float), radius_m * 1.0001)
    return f * radius_m / np.sqrt(d * d - radius_m * radius_m)  # type: ignore[no-any-return]


def _ball_radius_for_px(r_px: float, dist: float, f: float) -> float:
    """The ball radius (m) that images at ``r_px`` from ``dist`` (the inverse of _px_of_ball)."""
    return r_px * dist / math.sqrt(f * f + r_px * r_px)

"""Photogrammetry formulas: GSD and distance, footprints, overlaps, flight heights, blur limits and
the best shooting angle (seed 003 tasks 1 and 2, QGroundControl's CameraCalc)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics, CameraSpec
from orbitscan.core.frames import transform_points, world_from_camera

__all__ = [
    "AngleParams",
    "CameraCalc",
    "Footprint",
    "HeightParams",
    "HeightRange",
    "ShootingAngle",
    "best_shooting_angle",
    "camera_calc",
    "distance_from_gsd",
    "footprint_at",
    "ground_footprint",
    "gsd_from_distance",
    "height_fixed",
    "height_sloped",
    "height_surround",
    "line_spacing_m",
    "max_speed_for_blur",
    "max_speed_for_interval",
    "orbit_shots_for_side_overlap",
    "plan_height_range",
    "trigger_distance_m",
]


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value}")


def _check_at_least_zero(name: str, value: float) -> None:
    # `not (v >= 0)` so that NaN is refused too (a `v < 0` test lets it through)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value}")


def _check_overlap(name: str, value: float) -> None:
    if not 0.0 <= value < 1.0:
        raise ValueError(f"{name} must be a fraction in [0, 1) (e.g. 0.7 for 70 %), got {value}")


# --- GSD and distance ---------------------------------------------------------------------------
def distance_from_gsd(camera: CameraIntrinsics, gsd_m: float) -> float:
    """Object distance D (m) at which one pixel covers ``gsd_m`` metres.

    Seed 003 eq. (4-1), D = GSD n / (2 tan(FOV/2)) over the long (horizontal) side, which is
    GSD * fx and equals QGroundControl's D = GSD imW f / Sw.

    >>> from orbitscan.io.cameras import find_camera
    >>> round(distance_from_gsd(find_camera("phantom4").intrinsics, 0.004273), 1)
    10.0
    """
    _check_positive("gsd_m", gsd_m)
    return gsd_m * camera.width_px / (2.0 * math.tan(camera.hfov / 2.0))


def gsd_from_distance(camera: CameraIntrinsics, distance_m: float) -> float:
    """Ground sample distance (m/px) at object distance ``distance_m`` (inverse of
    :func:`distance_from_gsd`)."""
    _check_positive("distance_m", distance_m)
    return distance_m * 2.0 * math.tan(camera.hfov / 2.0) / camera.width_px


@dataclass(frozen=True, kw_only=True, slots=True)
class Footprint:
    """Area one image covers on a plane facing the camera at ``distance_m``: ``width_m`` along
    the image rows (u), ``height_m`` along the columns (v)."""

    distance_m: float
    width_m: float
    height_m: float


def footprint_at(camera: CameraIntrinsics, distance_m: float) -> Footprint:
    """Image footprint on a plane perpendicular to the optical axis at ``distance_m``."""
    _check_positive("distance_m", distance_m)
    return Footprint(
        distance_m=distance_m,
        width_m=2.0 * distance_m * math.tan(camera.hfov / 2.0),
        height_m=2.0 * distance_m * math.tan(camera.vfov / 2.0),
    )


def trigger_distance_m(footprint_front_m: float, front_overlap: float) -> float:
    """Distance between photos along a line for a front overlap fraction."""
    _check_positive("footprint_front_m", footprint_front_m)
    _check_overlap("front_overlap", front_overlap)
    return footprint_front_m * (1.0 - front_overlap)


def line_spacing_m(footprint_side_m: float, side_overlap: float) -> float:
    """Distance between adjacent survey lines (or orbit shots) for a side overlap fraction."""
    _check_positive("footprint_side_m", footprint_side_m)
    _check_overlap("side_overlap", side_overlap)
    return footprint_side_m * (1.0 - side_overlap)


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraCalc:
    """QGroundControl's survey camera numbers (landscape: image width across the lines)."""

    gsd_m: float
    distance_m: float
    image_footprint_side_m: float
    image_footprint_front_m: float
    adjusted_footprint_side_m: float  # = line spacing
    adjusted_footprint_front_m: float  # = trigger distance


def orbit_shots_for_side_overlap(
    camera: CameraIntrinsics, standoff_m: float, orbit_radius_m: float, side_overlap: float
) -> int:
    """Photos per round of an orbit so that neighbours overlap ``side_overlap`` sideways.

    The overlap is taken on the footprint ``standoff_m`` deep along the optical axis (the caller
    picks the nearest surface it must cover): the shots are one :func:`line_spacing_m` of that
    footprint's width apart along the orbit's circumference ``2 pi orbit_radius_m``.

    >>> cam = CameraIntrinsics.from_sensor(
    ...     sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=4000, height_px=3000
    ... )
    >>> orbit_shots_for_side_overlap(cam, 2.0, 4.5, 0.8)
    42
    """
    _check_positive("standoff_m", standoff_m)
    _check_positive("orbit_radius_m", orbit_radius_m)
    spacing = line_spacing_m(footprint_at(camera, standoff_m).width_m, side_overlap)
    return math.ceil(2.0 * math.pi * orbit_radius_m / spacing - 1e-9)


def camera_calc(
    spec: CameraSpec,
    gsd_m: float,
    *,
    front_overlap: float = 0.7,
    side_overlap: float = 0.7,
    landscape: bool = True,
) -> CameraCalc:
    """The numbers QGroundControl's survey editor shows for a camera and a target GSD.

    Computed in QGroundControl's order (its CameraCalc): distance from the sensor width, footprints
    as pixel count times GSD, adjusted footprints as footprint times (1 - overlap).

    >>> from orbitscan.io.cameras import find_camera
    >>> c = camera_calc(find_camera("sony_qx1"), 0.25)
    >>> c.distance_m, round(c.adjusted_footprint_side_m, 6), round(c.adjusted_footprint_front_m, 6)
    (940.6896551724138, 409.2, 272.4)
    """
    _check_positive("gsd_m", gsd_m)
    _check_overlap("front_overlap", front_overlap)
    _check_overlap("side_overlap", side_overlap)
    gsd_cm = gsd_m * 100.0
    distance = (spec.width_px * gsd_cm * spec.focal_mm) / (spec.sensor_width_mm * 100.0)
    across, along = (
        (spec.width_px, spec.height_px) if landscape else (spec.height_px, spec.width_px)
    )
    side = across * gsd_cm / 100.0
    front = along * gsd_cm / 100.0
    return CameraCalc(
        gsd_m=gsd_m,
        distance_m=distance,
        image_footprint_side_m=side,
        image_footprint_front_m=front,
        adjusted_footprint_side_m=side * ((100.0 - side_overlap * 100.0) / 100.0),
        adjusted_footprint_front_m=front * ((100.0 - front_overlap * 100.0) / 100.0),
    )


# --- flight heights (seed 003, eqs. 4-2 to 4-4) --------------------------------------------------
def height_fixed(distance_m: float) -> float:
    """Fixed-height route over flat ground: f = D (eq. 4-2)."""
    _check_positive("distance_m", distance_m)
    return distance_m


def height_sloped(distance_m: float, horizontal_m: float, slope_rad: float) -> float:
    """Height above take-off over ground rising at ``slope_rad``, ``horizontal_m`` from take-off,
    camera looking perpendicular to the slope: f = L tan(a) + D cos(a) (eq. 4-3).

    >>> round(height_sloped(10.0, 20.0, math.radians(10.0)), 4)  # 20 tan 10° + 10 cos 10°
    13.3746
    """
    _check_positive("distance_m", distance_m)
    _check_finite("horizontal_m", horizontal_m)
    if not -math.pi / 2 < slope_rad < math.pi / 2:
        raise ValueError(f"slope_rad must be in (-pi/2, pi/2), got {slope_rad}")
    return horizontal_m * math.tan(slope_rad) + distance_m * math.cos(slope_rad)


def height_surround(distance_m: float, depression_rad: float) -> float:
    """Height of a surround (orbit) route looking down at ``depression_rad`` below the horizon
    at a target distance D: f = D sin(pitch) (eq. 4-4)."""
    _check_positive("distance_m", distance_m)
    if not 0.0 <= depression_rad <= math.pi / 2:
        raise ValueError(
            f"depression_rad must be in [0, pi/2] (0 level, pi/2 nadir), got {depression_rad}"
        )
    return distance_m * math.sin(depression_rad)


RouteKind = Literal["fixed", "sloped", "surround"]


@dataclass(frozen=True, kw_only=True, slots=True)
class HeightParams:
    """Inputs of the height range: a GSD bound pair, legal and obstacle limits, and the route."""

    gsd_max_m: float  # coarsest acceptable GSD: the user's requirement
    gsd_min_m: float | None = None  # finest useful GSD; None = half of gsd_max_m
    ceiling_m: float = 120.0  # EU/US open-category limit above ground
    obstacle_height_m: float = 0.0
    clearance_m: float = 5.0  # margin above the tallest obstacle
    min_height_m: float = 2.0  # stay clear of the ground effect and people
    terrain_relief_m: float = 0.0  # ground may lie this much below take-off (seed 003 §4.1)
    route: RouteKind = "fixed"
    slope_rad: float = 0.0  # sloped route only
    horizontal_m: float = 0.0  # sloped route only: distance from take-off (L)
    depression_rad: float = math.radians(45.0)  # surround route only

    def __post_init__(self) -> None:
        _check_positive("gsd_max_m", self.gsd_max_m)
        if self.gsd_min_m is not None:
            _check_positive("gsd_min_m", self.gsd_min_m)
            if self.gsd_min_m > self.gsd_max_m:
                raise ValueError(
                    f"gsd_min_m ({self.gsd_min_m}) must be <= gsd_max_m ({self.gsd_max_m})"
                )
        _check_positive("ceiling_m", self.ceiling_m)
        for name in ("obstacle_height_m", "clearance_m", "min_height_m", "terrain_relief_m"):
            _check_at_least_zero(name, getattr(self, name))
        for name in ("slope_rad", "horizontal_m", "depression_rad"):
            _check_finite(name, getattr(self, name))
        if self.route not in ("fixed", "sloped", "surround"):
            raise ValueError(f"route must be fixed, sloped or surround, got {self.route!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class HeightRange:
    """The heights [low_m, high_m] above take-off that meet every constraint, the best one and
    why. Falsy (``ok`` False) when the constraints cannot all hold; ``reason`` then says which."""

    ok: bool
    low_m: float
    high_m: float
    best_m: float
    reason: str
    distance_m: float  # object distance for gsd_max_m
    limits: dict[str, float] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.ok


def plan_height_range(camera: CameraIntrinsics, params: HeightParams) -> HeightRange:
    """Height range [f1, f2] for a GSD bound pair, the legal ceiling and obstacle clearance
    (seed 003 task 1), and the best height within it.

    The GSD bounds give object distances D1 (finest) and D2 (coarsest); the route formula maps
    them to heights; terrain relief lowers the top so the GSD still holds over ground that far
    below take-off. f1 = max(route(D1), obstacle + clearance, min height); f2 = min(route(D2) -
    relief, ceiling). The best height is the highest inside the range: it meets the required GSD
    with the widest footprint, so the fewest photos, the shortest flight and the most clearance.

    >>> from orbitscan.io.cameras import find_camera
    >>> r = plan_height_range(find_camera("phantom4").intrinsics, HeightParams(gsd_max_m=0.004273))
    >>> bool(r), round(r.best_m, 1)
    (True, 10.0)
    """
    gsd_min = params.gsd_min_m if params.gsd_min_m is not None else params.gsd_max_m / 2.0
    d_low = distance_from_gsd(camera, gsd_min)
    d_high = distance_from_gsd(camera, params.gsd_max_m)

    def route_height(d: float) -> float:
        if params.route == "sloped":
            return height_sloped(d, params.horizontal_m, params.slope_rad)
        if params.route == "surround":
            return height_surround(d, params.depression_rad)
        return height_fixed(d)

    limits = {
        "gsd_min_height_m": route_height(d_low),
        "gsd_max_height_m": route_height(d_high) - params.terrain_relief_m,
        "ceiling_m": params.ceiling_m,
        "obstacle_m": params.obstacle_height_m + params.clearance_m,
        "min_height_m": params.min_height_m,
    }
    lows = {k: limits[k] for k in ("gsd_min_height_m", "obstacle_m", "min_height_m")}
    highs = {k: limits[k] for k in ("gsd_max_height_m", "ceiling_m")}
    low_key = max(lows, key=lambda k: lows[k])
    high_key = min(highs, key=lambda k: highs[k])
    low, high = lows[low_key], highs[high_key]
    names = {
        "gsd_min_height_m": f"finest useful GSD {gsd_min * 1000:.3g} mm/px",
        "gsd_max_height_m": f"required GSD {params.gsd_max_m * 1000:.4g} mm/px",
        "ceiling_m": f"legal ceiling {params.ceiling_m:g} m",
        "obstacle_m": f"obstacle {params.obstacle_height_m:g} m + clearance {params.clearance_m:g} m",
        "min_height_m": f"minimum height {params.min_height_m:g} m",
    }
    if low > high:
        return HeightRange(
            ok=False,
            low_m=low,
            high_m=high,
            best_m=math.nan,
            reason=(
                f"empty height range: {names[low_key]} needs >= {low:.2f} m but "
                f"{names[high_key]} allows <= {high:.2f} m; accepted: a coarser GSD, a higher "
                "ceiling or a lower obstacle"
            ),
            distance_m=d_high,
            limits=limits,
        )
    reason = f"highest height meeting the {names[high_key]}"
    if high_key == "gsd_max_height_m":
        reason += ": widest footprint, fewest photos, shortest flight, most clearance"
    else:
        reason += f" (the required GSD alone would allow {limits['gsd_max_height_m']:.2f} m)"
    return HeightRange(
        ok=True,
        low_m=low,
        high_m=high,
        best_m=high,
        reason=reason,
        distance_m=d_high,
        limits=limits,
    )


# --- speed limits --------------------------------------------------------------------------------
def max_speed_for_blur(gsd_m: float, exposure_s: float, blur_px: float = 1.0) -> float:
    """Highest ground speed (m/s) that smears the image by at most ``blur_px`` pixels during an
    exposure of ``exposure_s`` at ground sample distance ``gsd_m``: v = b GSD / t.

    >>> max_speed_for_blur(0.01, 1 / 1000, 0.5)  # 1 cm/px, 1/1000 s, half a pixel
    5.0
    """
    _check_positive("gsd_m", gsd_m)
    _check_positive("exposure_s", exposure_s)
    _check_positive("blur_px", blur_px)
    return blur_px * gsd_m / exposure_s


def max_speed_for_interval(spacing_m: float, min_interval_s: float) -> float:
    """Highest speed (m/s) at which a camera that needs ``min_interval_s`` between photos can take
    one every ``spacing_m`` metres."""
    _check_positive("spacing_m", spacing_m)
    _check_positive("min_interval_s", min_interval_s)
    return spacing_m / min_interval_s


# --- ground footprints of tilted shots -----------------------------------------------------------
def ground_footprint(
    camera: CameraIntrinsics,
    world_from_cam: NDArray[np.float64],
    *,
    ground_z_m: float = 0.0,
    max_range_m: float = 1000.0,
) -> NDArray[np.float64]:
    """Polygon (4, 3) where the image corners' rays meet the plane z = ``ground_z_m``.

    Rays that miss the plane (pointing at or above the horizon) or travel further than
    ``max_range_m`` are cut at ``max_range_m``, so a shallow view gives a truncated wedge.
    """
    w, h = camera.width_px, camera.height_px
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    rays = camera.ray(corners) @ np.asarray(world_from_cam)[:3, :3].T
    origin = np.asarray(world_from_cam)[:3, 3]
    out = np.empty((4, 3))
    for i, d in enumerate(rays):
        t = max_range_m
        if d[2] < -1e-9:
            t = min((ground_z_m - origin[2]) / d[2], max_range_m)
        out[i] = origin + max(t, 0.0) * d
    return out


# --- best shooting angle (seed 003 task 2) -------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class AngleParams:
    """Fixed height and speed, a ground target region ahead of the drone, and the blur bound.

    The drone flies east (+x) at ``height_m``; the target region spans ``near_m``..``far_m`` ahead
    (negative = behind) and ``width_m`` across the track, on flat ground.
    """

    height_m: float
    speed_m_s: float
    exposure_s: float = 1.0 / 500.0
    blur_px: float = 1.0
    near_m: float = 0.0
    far_m: float = 30.0
    width_m: float = 10.0
    margin_px: float = 0.0
    pitch_min_rad: float = -math.pi / 2  # nadir
    pitch_max_rad: float = math.radians(-5.0)
    step_rad: float = math.radians(0.5)
    samples: int = 9  # samples per side of the target region
    max_pitches: int = 20_000  # work cap of the sweep (about 1 ms per pitch)
    max_samples: int = 200  # work cap per pitch (samples squared points)

    def __post_init__(self) -> None:
        _check_positive("height_m", self.height_m)
        _check_positive("exposure_s", self.exposure_s)
        _check_positive("blur_px", self.blur_px)
        _check_positive("step_rad", self.step_rad)
        for name in ("speed_m_s", "width_m", "margin_px"):
            _check_at_least_zero(name, getattr(self, name))
        _check_finite("near_m", self.near_m)
        _check_finite("far_m", self.far_m)
        if not self.far_m > self.near_m:
            raise ValueError(f"far_m ({self.far_m}) must be > near_m ({self.near_m})")
        if not -math.pi / 2 <= self.pitch_min_rad < self.pitch_max_rad < 0:
            raise ValueError("need -pi/2 <= pitch_min_rad < pitch_max_rad < 0 (looking down)")
        if not 2 <= self.samples <= self.max_samples:
            raise ValueError(f"samples must be from 2 to {self.max_samples}, got {self.samples}")
        sweep = (self.pitch_max_rad - self.pitch_min_rad) / self.step_rad
        if not sweep <= self.max_pitches:
            raise ValueError(
                f"the pitch sweep would need about {sweep:.3g} pitches, more than the limit of "
                f"{self.max_pitches}; accepted: a larger step_rad"
            )


@dataclass(frozen=True, kw_only=True, slots=True)
class ShootingAngle:
    """Best gimbal pitch and the objective curve. Falsy when no pitch keeps the whole region in
    frame under the blur bound. ``worst_gsd_m[i]`` is the coarsest GSD over the region at
    ``pitches_rad[i]`` (inf where infeasible)."""

    ok: bool
    reason: str
    pitch_rad: float
    gsd_min_m: float
    gsd_max_m: float
    blur_px: float
    feasible_min_rad: float
    feasible_max_rad: float
    pitches_rad: NDArray[np.float64]
    worst_gsd_m: NDArray[np.float64]
    in_frame: NDArray[np.bool_]
    blur_ok: NDArray[np.bool_]

    def __bool__(self) -> bool:
        return self.ok


def _region_metrics(
    camera: CameraIntrinsics, params: AngleParams, pitch: float
) -> tuple[bool, float, float, float]:
    """(in_frame, gsd_min, gsd_max, blur_px) for the target region at one gimbal pitch."""
    xs = np.linspace(params.near_m, params.far_m, params.samples)
    ys = np.linspace(-params.width_m / 2.0, params.width_m / 2.0, params.samples)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    cam_from_world = np.linalg.inv(world_from_camera((0.0, 0.0, params.height_m), 0.0, pitch))
    eps = 1e-3

    def project(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return camera.project(transform_points(cam_from_world, p))

    uv = project(pts)
    inside = bool(np.all(camera.in_image(uv, params.margin_px)))
    du_dx = (project(pts + np.array([eps, 0.0, 0.0])) - uv) / eps
    du_dy = (project(pts + np.array([0.0, eps, 0.0])) - uv) / eps
    jac = np.stack([du_dx, du_dy], axis=2)  # (N, 2 pixel, 2 ground)
    if not np.all(np.isfinite(jac)):
        return False, math.inf, math.inf, math.inf
    sv = np.linalg.svd(jac, compute_uv=False)  # pixels per metre along the best/worst ground axis
    with np.errstate(divide="ignore"):  # a degenerate view (0 px/m) is an infinite GSD
        gsd_worst = 1.0 / sv[:, 1]
        gsd_best = 1.0 / sv[:, 0]
    # Flying +x moves the image of a ground point like moving the point by -x.
    blur = np.linalg.norm(du_dx, axis=1) * params.speed_m_s * params.exposure_s
    return inside, float(gsd_best.min()), float(gsd_worst.max()), float(blur.max())


def best_shooting_angle(camera: CameraIntrinsics, params: AngleParams) -> ShootingAngle:
    """Gimbal pitch that minimises the coarsest GSD over the target region (obliquity stretches
    the GSD across the image) while keeping the region in frame and the motion blur under the
    bound (seed 003 task 2). The pitch is swept in ``step_rad`` steps; the curve is returned so a
    plotter can draw the objective against the angle.

    >>> from orbitscan.io.cameras import find_camera
    >>> cam = find_camera("phantom4").intrinsics
    >>> r = best_shooting_angle(cam, AngleParams(height_m=20, speed_m_s=3, near_m=-5, far_m=5))
    >>> bool(r), round(math.degrees(r.pitch_rad))  # a region right below: look straight down
    (True, -90)
    """
    n = math.floor((params.pitch_max_rad - params.pitch_min_rad) / params.step_rad + 1e-9) + 1
    pitches = (params.pitch_min_rad + params.step_rad * np.arange(n)).astype(np.float64)
    worst = np.full(n, math.inf)
    in_frame = np.zeros(n, dtype=bool)
    blur_ok = np.zeros(n, dtype=bool)
    details: list[tuple[bool, float, float, float]] = []
    for i, p in enumerate(pitches):
        m = _region_metrics(camera, params, float(p))
        details.append(m)
        in_frame[i] = m[0]
        blur_ok[i] = m[3] <= params.blur_px
        if in_frame[i] and blur_ok[i]:
            worst[i] = m[2]
    feasible = np.isfinite(worst)
    if not feasible.any():
        why = "the region never fits in the frame" if not in_frame.any() else "blur too high"
        return ShootingAngle(
            ok=False,
            reason=f"no feasible pitch: {why}; accepted: fly higher, slower, a shorter exposure "
            "or a smaller region",
            pitch_rad=math.nan,
            gsd_min_m=math.nan,
            gsd_max_m=math.nan,
            blur_px=math.nan,
            feasible_min_rad=math.nan,
            feasible_max_rad=math.nan,
            pitches_rad=pitches,
            worst_gsd_m=worst,
            in_frame=in_frame,
            blur_ok=blur_ok,
        )
    i_best = int(np.argmin(worst))
    _, gmin, gmax, blur = details[i_best]
    fp = pitches[feasible]
    return ShootingAngle(
        ok=True,
        reason="finest worst-case GSD over the region with it fully in frame and blur "
        f"<= {params.blur_px:g} px",
        pitch_rad=float(pitches[i_best]),
        gsd_min_m=gmin,
        gsd_max_m=gmax,
        blur_px=blur,
        feasible_min_rad=float(fp.min()),
        feasible_max_rad=float(fp.max()),
        pitches_rad=pitches,
        worst_gsd_m=worst,
        in_frame=in_frame,
        blur_ok=blur_ok,
    )

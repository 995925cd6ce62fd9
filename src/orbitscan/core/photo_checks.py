"""Photo checks in flight: the figures of one still (sharpness, predicted blur, exposure, framing,
overlap with the previous photo) and the verdict on them, judged against the photos before it.

Pure functions: the runner measures a photo with :func:`measure_photo`, keeps a
:class:`CheckHistory` of the good photos so far and asks :func:`judge_photo` what to do
(``"keep"``, ``"reshoot"`` or ``"mark"``). Images are ``uint8`` (H, W, 3) RGB or (H, W) grey.
Where each threshold comes from: docs/mission.md ("Photo checks"), measured on fault-free flights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera

__all__ = [
    "CheckHistory",
    "PhotoCheckParams",
    "PhotoFigures",
    "PhotoVerdict",
    "Verdict",
    "exposure_figures",
    "image_sharpness",
    "judge_photo",
    "measure_photo",
    "overlap_from_poses",
    "predicted_blur_px",
    "remember_good",
]

Verdict = Literal["keep", "reshoot", "mark"]


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotoCheckParams:
    """Thresholds of the photo checks (fractions, full-resolution pixels, counts)."""

    # sharpness below this fraction of the running median of the previous good photos fails;
    # fault-free flights stay above 0.8 of it, a 5 px motion blur falls to ~0.3 (docs/mission.md)
    min_sharpness_ratio: float = 0.6
    reference_photos: int = 5  # the running median is over this many previous good photos
    # predicted image motion of the aimed point during the exposure, in pixels of the camera's
    # full still (the servo plans for 0.5 px; 3x that is a gust or a stick at the shutter)
    max_blur_px: float = 1.5
    dark_level: int = 8  # a pixel at or below this grey value is clipped dark
    bright_level: int = 250  # ... at or above this, clipped bright
    max_clipped_dark: float = 0.05  # share of the pixels clipped dark
    max_clipped_bright: float = 0.05  # ... and bright
    # mean grey level within these factors of the running median of the good photos
    # (auto exposure keeps neighbours within ~10 %; a dark or overexposed still is far off)
    min_brightness_ratio: float = 0.6
    max_brightness_ratio: float = 1.6
    min_markers: int = 3  # balls in the last analysed frame before the shot
    # the guidance's heading error at the shot within this fraction of half the still's
    # horizontal field of view: the object is in frame
    object_fov_frac: float = 0.5
    min_overlap: float = 0.3  # with the previous good photo, from the poses
    max_reshoots: int = 2  # per shot, then the photo is marked and the sector stays missing
    # a re-shot photo (the vehicle stopped) whose sharpness is within this fraction of the
    # failed one's is sharp: the view's texture, not blur, made it score low (the tower's cap
    # level: one view scored 0.57 three times running)
    same_view_sharpness: float = 0.1

    def __post_init__(self) -> None:
        for name in ("min_sharpness_ratio", "max_clipped_dark", "max_clipped_bright",
                     "min_overlap", "object_fov_frac"):  # fmt: skip
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        if not self.max_blur_px > 0:
            raise ValueError(f"max_blur_px must be > 0 px, got {self.max_blur_px}")
        if not 0 < self.min_brightness_ratio <= 1 <= self.max_brightness_ratio:
            raise ValueError("min_brightness_ratio must be in (0, 1] and max_brightness_ratio >= 1")
        if not 0 <= self.dark_level < self.bright_level <= 255:
            raise ValueError("need 0 <= dark_level < bright_level <= 255")
        if not 1 <= self.reference_photos <= 100:
            raise ValueError(f"reference_photos must be in 1..100, got {self.reference_photos}")
        if not 0 <= self.same_view_sharpness < 1:
            raise ValueError(
                f"same_view_sharpness must be in [0, 1), got {self.same_view_sharpness}"
            )
        if not 0 <= self.min_markers <= 100 or not 0 <= self.max_reshoots <= 10:
            raise ValueError("min_markers must be in 0..100 and max_reshoots in 0..10")


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotoFigures:
    """What is measured on one photo (see :func:`measure_photo`)."""

    sharpness: float  # gradient energy over grey variance (1/px^2), see image_sharpness
    brightness: float  # mean grey level (0-255)
    clipped_dark: float  # share of pixels at or below dark_level
    clipped_bright: float  # ... at or above bright_level
    blur_px: float  # predicted from the motion at the shutter (full-still pixels); NaN unknown
    markers: int  # balls in the last analysed frame
    object_offset: float  # |heading error| of the guidance at the shot (rad); NaN unknown
    overlap: float  # with the previous good photo (0-1); NaN for the first


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotoVerdict:
    """The verdict on one photo: what to do, why, and the figures judged."""

    action: Verdict
    reasons: tuple[str, ...]
    figures: PhotoFigures
    sharpness_ratio: float  # sharpness / running median of the good photos (NaN: none yet)
    brightness_ratio: float

    def __bool__(self) -> bool:
        return self.action == "keep"


@dataclass(frozen=True, kw_only=True, slots=True)
class CheckHistory:
    """The good photos' figures the next photo is compared with (newest last)."""

    sharpness: tuple[float, ...] = ()
    brightness: tuple[float, ...] = ()
    world_from_camera: NDArray[np.float64] | None = field(default=None, compare=False)


def _grey(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    img = np.asarray(image)
    if img.ndim == 3:
        return img.astype(np.float32).mean(axis=2)
    if img.ndim == 2:
        return img.astype(np.float32)
    raise ValueError(f"image must be (H, W) or (H, W, 3), got shape {img.shape}")


def image_sharpness(image: NDArray[np.uint8]) -> float:
    """Directional gradient energy over the grey variance: the least of mean(dI^2) along the
    rows, the columns and the two diagonals, over var(I) (1/px^2).

    Motion blur smears along one direction and leaves the gradients across it: the least of
    the four directions falls with it whichever way the camera moved (the sum of all of them
    halves at most). Dividing by the variance takes out the scene's contrast (a dark facade and
    a bright one of the same sharpness score alike); blur lowers the gradients but hardly the
    variance. Still texture-dependent (fine texture scores higher), which is why the verdict
    compares it with the previous photos of the same orbit. 0 for a flat image.

    >>> rng = np.random.default_rng(0)
    >>> sharp = (rng.random((64, 64)) * 255).astype(np.uint8)
    >>> blurred = ((sharp[:, :-1].astype(int) + sharp[:, 1:]) // 2).astype(np.uint8)
    >>> image_sharpness(blurred) < image_sharpness(sharp)
    True
    """
    g = _grey(image)
    if g.shape[0] < 2 or g.shape[1] < 2:
        return 0.0
    var = float(g.var())
    if var <= 1e-6:
        return 0.0
    energies = [
        float(np.mean(np.square(g[:, 1:] - g[:, :-1]))),
        float(np.mean(np.square(g[1:, :] - g[:-1, :]))),
        # a diagonal step is sqrt(2) px long: halve its squared difference
        0.5 * float(np.mean(np.square(g[1:, 1:] - g[:-1, :-1]))),
        0.5 * float(np.mean(np.square(g[1:, :-1] - g[:-1, 1:]))),
    ]
    return min(energies) / var


def exposure_figures(
    image: NDArray[np.uint8], params: PhotoCheckParams = PhotoCheckParams()
) -> tuple[float, float, float]:
    """(share clipped dark, share clipped bright, mean grey level 0-255) of an image."""
    g = _grey(image)
    if g.size == 0:
        return 0.0, 0.0, float("nan")
    dark = float(np.mean(g <= params.dark_level))
    bright = float(np.mean(g >= params.bright_level))
    return dark, bright, float(g.mean())


def predicted_blur_px(
    position_in_world: ArrayLike,
    velocity_in_world: ArrayLike,
    yaw: float,
    yaw_rate: float,
    gimbal_pitch: float,
    *,
    exposure_s: float,
    distance_m: float,
    camera: CameraIntrinsics,
) -> float:
    """Image motion (px of ``camera``) during the exposure of the point ``distance_m`` ahead on
    the optical axis, from the velocity (ENU m/s) and yaw rate (rad/s, CCW) at the shutter.

    On an orbit the translation and the turn move the aimed point in opposite directions, so
    the two are composed (the pose at the shutter and after the exposure), not added.

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(width_px=4000, height_px=3000, fx=2340.0, fy=2340.0, cx=2000.0,
    ...                      cy=1500.0)
    >>> round(predicted_blur_px((0, 0, 5), (0, 1, 0), 0.0, 0.0, 0.0, exposure_s=0.002,
    ...                         distance_m=10.0, camera=k), 3)  # 2 mm sideways at 10 m
    0.468
    >>> round(predicted_blur_px((0, 0, 5), (0, -1, 0), 0.0, 0.1, 0.0, exposure_s=0.002,
    ...                         distance_m=10.0, camera=k), 3)  # on the orbit: the turn cancels it
    0.0
    """
    if not (math.isfinite(distance_m) and distance_m > 0 and exposure_s >= 0):
        return float("nan")
    p0 = np.asarray(position_in_world, float).reshape(3)
    v = np.asarray(velocity_in_world, float).reshape(3)
    if not (np.isfinite(p0).all() and np.isfinite(v).all() and math.isfinite(yaw_rate)):
        return float("nan")
    start = world_from_camera(p0, yaw, gimbal_pitch)
    end = world_from_camera(p0 + v * exposure_s, yaw + yaw_rate * exposure_s, gimbal_pitch)
    aimed = transform_points(start, np.array([[0.0, 0.0, distance_m]]))
    uv0 = camera.project(transform_points(np.linalg.inv(start), aimed))[0]
    uv1 = camera.project(transform_points(np.linalg.inv(end), aimed))[0]
    return float(np.hypot(*(uv1 - uv0)))


def overlap_from_poses(
    world_from_prev: NDArray[np.float64],
    world_from_cur: NDArray[np.float64],
    camera: CameraIntrinsics,
    distance_m: float,
) -> float:
    """Image overlap (0-1) of two photos on a surface ``distance_m`` ahead of the previous one,
    from their poses: the previous image's centre point moved into the current image, the
    overlap of two equal rectangles shifted by that much.

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(width_px=400, height_px=300, fx=200.0, fy=200.0, cx=200.0, cy=150.0)
    >>> a = world_from_camera((0, 0, 5), 0.0, 0.0)
    >>> round(overlap_from_poses(a, world_from_camera((0, 1, 5), 0.0, 0.0), k, 10.0), 2)
    0.95
    """
    if not (math.isfinite(distance_m) and distance_m > 0):
        return float("nan")
    aimed = transform_points(world_from_prev, np.array([[0.0, 0.0, distance_m]]))
    in_cur = transform_points(np.linalg.inv(world_from_cur), aimed)
    if not in_cur[0, 2] > 0:
        return 0.0
    uv = camera.project(in_cur)[0]
    du = abs(float(uv[0]) - camera.cx) / camera.width_px
    dv = abs(float(uv[1]) - camera.cy) / camera.height_px
    return max(0.0, 1.0 - du) * max(0.0, 1.0 - dv)


def measure_photo(
    image: NDArray[np.uint8],
    *,
    blur_px: float,
    markers: int,
    object_offset: float,
    overlap: float,
    params: PhotoCheckParams = PhotoCheckParams(),
) -> PhotoFigures:
    """The figures of one photo: the image's own (sharpness, exposure) plus what the caller
    computed from the motion, the last frame and the poses."""
    dark, bright, mean = exposure_figures(image, params)
    return PhotoFigures(
        sharpness=image_sharpness(image),
        brightness=mean,
        clipped_dark=dark,
        clipped_bright=bright,
        blur_px=blur_px,
        markers=markers,
        object_offset=object_offset,
        overlap=overlap,
    )


def _ratio(value: float, history: tuple[float, ...]) -> float:
    if not history:
        return float("nan")
    ref = float(np.median(history))
    return value / ref if ref > 0 else float("nan")


def judge_photo(
    figures: PhotoFigures,
    history: CheckHistory,
    *,
    camera: CameraIntrinsics,
    reshoots: int = 0,
    failed: PhotoFigures | None = None,
    params: PhotoCheckParams = PhotoCheckParams(),
) -> PhotoVerdict:
    """The verdict on a photo: ``keep``, ``reshoot`` (a shot again at once can fix it: blur,
    exposure) or ``mark`` (it cannot, or ``reshoots`` already reached ``params.max_reshoots``:
    the photo is put aside and its sector stays missing for the coverage round).

    A low overlap or the object or markers out of frame are recorded but a new shot from the
    same place cannot help: a sharp photo with only those is kept with the reason noted.
    ``failed`` is the figures of the photo this one re-shoots: when the sharpness is the same
    (within ``same_view_sharpness``) after the vehicle stopped, the view's texture explains it
    and the sharpness does not fail again.

    >>> from orbitscan.core.camera import CameraIntrinsics
    >>> k = CameraIntrinsics(width_px=400, height_px=300, fx=200.0, fy=200.0, cx=200.0, cy=150.0)
    >>> f = PhotoFigures(sharpness=0.2, brightness=120.0, clipped_dark=0.0, clipped_bright=0.0,
    ...                  blur_px=0.4, markers=5, object_offset=0.01, overlap=0.8)
    >>> h = CheckHistory(sharpness=(1.0, 1.1, 0.9), brightness=(118.0, 121.0, 119.0))
    >>> v = judge_photo(f, h, camera=k)
    >>> v.action, v.reasons
    ('reshoot', ('sharpness 0.20 of the previous photos',))
    """
    p = params
    sharp_ratio = _ratio(figures.sharpness, history.sharpness[-p.reference_photos :])
    bright_ratio = _ratio(figures.brightness, history.brightness[-p.reference_photos :])
    fixable: list[str] = []
    same_view = failed is not None and abs(figures.sharpness - failed.sharpness) <= (
        p.same_view_sharpness * max(failed.sharpness, 1e-12)
    )
    noted: list[str] = []
    if math.isfinite(sharp_ratio) and sharp_ratio < p.min_sharpness_ratio:
        if same_view:
            noted.append(f"sharpness {sharp_ratio:.2f} of the previous photos, as re-shot")
        else:
            fixable.append(f"sharpness {sharp_ratio:.2f} of the previous photos")
    if math.isfinite(figures.blur_px) and figures.blur_px > p.max_blur_px:
        fixable.append(f"predicted blur {figures.blur_px:.2f} px")
    if figures.clipped_dark > p.max_clipped_dark:
        fixable.append(f"{100 * figures.clipped_dark:.0f} % of pixels clipped dark")
    if figures.clipped_bright > p.max_clipped_bright:
        fixable.append(f"{100 * figures.clipped_bright:.0f} % of pixels clipped bright")
    if math.isfinite(bright_ratio) and not (
        p.min_brightness_ratio <= bright_ratio <= p.max_brightness_ratio
    ):
        fixable.append(f"brightness {bright_ratio:.2f} of the previous photos")
    if figures.markers < p.min_markers:
        noted.append(f"{figures.markers} markers in the last frame")
    if math.isfinite(figures.object_offset) and figures.object_offset > (
        p.object_fov_frac * camera.hfov / 2.0
    ):
        noted.append(f"object {math.degrees(figures.object_offset):.1f} deg off the axis")
    if math.isfinite(figures.overlap) and figures.overlap < p.min_overlap:
        noted.append(f"overlap {figures.overlap:.2f} with the previous photo")
    action: Verdict = "keep"
    if fixable:
        action = "reshoot" if reshoots < p.max_reshoots else "mark"
    return PhotoVerdict(
        action=action,
        reasons=tuple(fixable + noted),
        figures=figures,
        sharpness_ratio=sharp_ratio,
        brightness_ratio=bright_ratio,
    )


def remember_good(
    history: CheckHistory,
    figures: PhotoFigures,
    world_from_cam: NDArray[np.float64] | None,
    params: PhotoCheckParams = PhotoCheckParams(),
) -> CheckHistory:
    """The history with a kept photo added (only its last ``reference_photos`` are held)."""
    n = params.reference_photos
    return replace(
        history,
        sharpness=(*history.sharpness, figures.sharpness)[-n:],
        brightness=(*history.brightness, figures.brightness)[-n:],
        world_from_camera=world_from_cam,
    )

"""The simulated camera: stills and video frames with photometric realism and ground truth.

A rendered image goes through, in this order: motion blur (a line kernel along the image motion
during the exposure), auto exposure (gain towards a target mean brightness, so a backlit scene
comes out dark), sun glare when the sun is in or near the field of view, vignetting, sensor noise
(shot + read noise, in linear light), and JPEG compression.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = [
    "PhotometricParams",
    "apply_photometrics",
    "blur_displacement_px",
    "motion_blur",
    "normal_bank",
    "skip_photometrics",
]

_SRGB_TO_LIN = ((np.arange(256) / 255.0) ** 2.2).astype(np.float32)


@dataclass(frozen=True, kw_only=True, slots=True)
class PhotometricParams:
    """What the camera does to a perfect render. ``enabled=False`` returns the render as is."""

    enabled: bool = True
    read_noise: float = 0.004  # std in linear units of full scale
    shot_noise: float = 0.0015  # variance per unit of linear signal
    vignetting: float = 0.25  # brightness lost at the image corners
    auto_exposure: bool = True
    target_mean: float = 0.16  # mean linear luminance auto exposure aims at (~0.43 in sRGB)
    max_gain: float = 2.5
    min_gain: float = 0.4
    glare: bool = True
    jpeg_quality_still: int = 92
    jpeg_quality_video: int = 80

    def __post_init__(self) -> None:
        if not 0.0 <= self.vignetting < 1.0:
            raise ValueError(f"vignetting must be in [0, 1), got {self.vignetting}")
        if self.read_noise < 0 or self.shot_noise < 0:
            raise ValueError("read_noise and shot_noise must be >= 0")
        if not 0 < self.min_gain <= 1.0 <= self.max_gain:
            raise ValueError("need 0 < min_gain <= 1 <= max_gain")
        for name in ("jpeg_quality_still", "jpeg_quality_video"):
            if not 1 <= getattr(self, name) <= 100:
                raise ValueError(f"{name} must be in [1, 100]")


def blur_displacement_px(
    k: CameraIntrinsics,
    world_from_camera_start: NDArray[np.float64],
    world_from_camera_end: NDArray[np.float64],
    point_in_world: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Image motion (du, dv) in pixels of a world point during the exposure.

    A point outside the view at the start (behind the camera, or far off the image, where the
    lens model's polynomial explodes: a sweeping camera once put 117,000 px here) is replaced by
    the point on the optical axis at the same distance: the blur is then that of the view's
    centre.
    """
    p = np.asarray(point_in_world, float).reshape(1, 3)
    if not _in_view(k, world_from_camera_start, p):
        axis, origin = world_from_camera_start[:3, 2], world_from_camera_start[:3, 3]
        p = (origin + axis * max(float(np.linalg.norm(p[0] - origin)), 1.0)).reshape(1, 3)
    uv = []
    for t in (world_from_camera_start, world_from_camera_end):
        inv = np.linalg.inv(t)
        uv.append(k.project(p @ inv[:3, :3].T + inv[:3, 3])[0])
    d = uv[1] - uv[0]
    return np.where(np.isfinite(d), d, 0.0)


def _in_view(
    k: CameraIntrinsics, world_from_camera: NDArray[np.float64], p: NDArray[np.float64]
) -> bool:
    """Whether world point ``p`` (1, 3) is in front of the camera, within half an image
    beyond each edge (pinhole: the lens model is only valid near the image)."""
    inv = np.linalg.inv(world_from_camera)
    q = (p @ inv[:3, :3].T + inv[:3, 3])[0]
    if q[2] <= 0.1:
        return False
    u, v = k.fx * q[0] / q[2] + k.cx, k.fy * q[1] / q[2] + k.cy
    w, h = k.width_px, k.height_px
    return bool(-0.5 * w <= u <= 1.5 * w and -0.5 * h <= v <= 1.5 * h)


def motion_blur(
    image: NDArray[np.uint8], displacement_px: NDArray[np.float64]
) -> NDArray[np.uint8]:
    """Average the image along a straight motion of ``displacement_px`` (du, dv)."""
    du, dv = float(displacement_px[0]), float(displacement_px[1])
    length = math.hypot(du, dv)
    if not math.isfinite(length) or length < 0.5:
        return image
    longest = float(math.hypot(image.shape[0], image.shape[1]))
    if length > longest:  # a streak past the image's diagonal looks the same: keep the kernel
        du, dv, length = du * longest / length, dv * longest / length, longest  # in memory
    n = math.ceil(length) | 1
    size = n + 2
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    samples = max(2 * n, 8)
    for t in np.linspace(-0.5, 0.5, samples):
        x, y = c + t * du, c + t * dv
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        for xx, yy, w in (
            (x0, y0, (1 - fx) * (1 - fy)),
            (x0 + 1, y0, fx * (1 - fy)),
            (x0, y0 + 1, (1 - fx) * fy),
            (x0 + 1, y0 + 1, fx * fy),
        ):
            if 0 <= xx < size and 0 <= yy < size:
                kernel[yy, xx] += w
    kernel /= kernel.sum()
    out = np.asarray(cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REFLECT), np.uint8)
    return out


_VIGNETTE_CACHE: dict[tuple[int, int, float], NDArray[np.float32]] = {}


def _vignette_srgb(h: int, w: int, strength: float) -> NDArray[np.float32]:
    """Vignetting as a factor on sRGB values (H, W, 3): a cos^4-like fall-off in linear light
    that loses ``strength`` at the corners, raised to 1/2.2."""
    key = (h, w, strength)
    if key not in _VIGNETTE_CACHE:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - (w - 1) / 2) / (w / 2)) ** 2 + ((yy - (h - 1) / 2) / (h / 2)) ** 2
        lin = 1.0 - strength * (r2 / 2.0) ** 1.5
        # made for the three channels once: a repeat per frame cost more than the multiply
        srgb = np.power(lin, 1.0 / 2.2).astype(np.float32)[..., None]
        _VIGNETTE_CACHE[key] = np.ascontiguousarray(np.repeat(srgb, 3, axis=2))
        if len(_VIGNETTE_CACHE) > 6:
            _VIGNETTE_CACHE.pop(next(iter(_VIGNETTE_CACHE)))
    return _VIGNETTE_CACHE[key]


def _noise_sigma_lut(read_noise: float, shot_noise: float) -> NDArray[np.float32]:
    """Noise std in 8-bit sRGB steps for each output value: the linear-light model
    sqrt(read^2 + shot * signal) carried through the 1/2.2 gamma."""
    dn = np.arange(256, dtype=np.float64)
    lin = np.maximum(dn / 255.0, 1e-3) ** 2.2
    sigma_lin = np.sqrt(read_noise**2 + shot_noise * lin)
    slope = 255.0 / 2.2 * lin ** (1.0 / 2.2 - 1.0)  # d(sRGB DN)/d(linear)
    return np.minimum(sigma_lin * slope, 12.0).astype(np.float32)


def _veil(image: NDArray[np.uint8], off_axis: float) -> NDArray[np.uint8]:
    """Veiling glare of a sun near the field of view: contrast drops, colours wash out."""
    strength = 0.35 * math.cos(off_axis * 1.5) ** 2
    out = image.astype(np.float32) * (1.0 - strength) + strength * 235.0
    return np.clip(out, 0, 255).astype(np.uint8)


def _halo(h: int, w: int, sun_uv: tuple[float, float]) -> NDArray[np.float32]:
    """Sun disc and halo (sRGB steps to add, (H, W, 1)); smooth, so made at 1/8 size."""
    sh, sw = max(h // 8, 1), max(w // 8, 1)
    yy, xx = np.mgrid[0:sh, 0:sw].astype(np.float32)
    r = np.hypot((xx + 0.5) * (w / sw) - 0.5 - sun_uv[0], (yy + 0.5) * (h / sh) - 0.5 - sun_uv[1])
    r /= max(h, w)
    halo = 255.0 * (4.0 * np.exp(-r / 0.015) + 0.6 * np.exp(-r / 0.08) + 0.15 * np.exp(-r / 0.3))
    full = cv2.resize(halo.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    return full[..., None]


# The sensor noise of fast frames (``apply_photometrics(noise_bank=True)``) is read from one bank
# of standard normal values made once per process and image size (the same values in every
# process: a seed), at an offset the frame's own random draw picks among this many, instead of
# drawn afresh (cv2.randn on 921,600 values cost 2.5 of the 5 ms of a 640x480 frame's camera
# model). Each frame's noise is still independent normal values at the frame's std; two frames
# share values only shifted to other pixels.
_BANK_OFFSETS = 1 << 21
_BANK_SEED = 20_261_217
_NOISE_BANKS: dict[int, NDArray[np.float32]] = {}


def normal_bank(n: int) -> NDArray[np.float32]:
    """The bank of standard normal values for images of ``n`` values (n + 2**21 of them)."""
    bank = _NOISE_BANKS.get(n)
    if bank is None:
        rng = np.random.default_rng(_BANK_SEED)
        bank = rng.standard_normal(n + _BANK_OFFSETS, dtype=np.float32)
        if len(_NOISE_BANKS) >= 2:  # a campaign worker's frames are one size: keep two
            _NOISE_BANKS.pop(next(iter(_NOISE_BANKS)))
        _NOISE_BANKS[n] = bank
    return bank


def _add_noise(
    exposed: NDArray[np.uint8], sigma: float, draw: int, from_bank: bool
) -> NDArray[np.uint8]:
    """``exposed`` plus normal noise of std ``sigma`` (8-bit steps, per channel), rounded and
    saturated; ``draw`` seeds OpenCV's generator, or picks the bank's offset."""
    if from_bank:
        bank = normal_bank(exposed.size)
        start = draw % (len(bank) - exposed.size + 1)
        noise = bank[start : start + exposed.size].reshape(exposed.shape)
        # saturate(round(value + sigma * z)): the value plus the rounded noise, as below
        return np.asarray(cv2.addWeighted(exposed, 1.0, noise, sigma, 0.0, dtype=cv2.CV_8U))
    steps = np.empty(exposed.shape, np.int16)
    cv2.setRNGSeed(draw)
    cv2.randn(steps, np.zeros(3), np.full(3, sigma))  # per channel: a scalar fills channel 0 only
    return np.asarray(cv2.add(exposed, steps, dtype=cv2.CV_8U), np.uint8)


def skip_photometrics(rng: np.random.Generator, params: PhotometricParams) -> None:
    """Draw from ``rng`` what :func:`apply_photometrics` draws for one image, without an image:
    a still that is not rendered leaves the noise of the frames after it unchanged."""
    if params.enabled:
        rng.integers(0, 2**31 - 1)


def apply_photometrics(
    image: NDArray[np.uint8],
    rng: np.random.Generator,
    params: PhotometricParams,
    *,
    sun_uv: tuple[float, float] | None = None,
    sun_off_axis: float = math.pi,
    still: bool = True,
    noise_bank: bool = False,
) -> tuple[NDArray[np.uint8], bytes, float]:
    """Camera response to a rendered RGB image.

    Works on 8-bit sRGB values: with a 2.2 gamma, a gain g in linear light is a gain
    g^(1/2.2) on sRGB values, so exposure and vignetting are one multiply; the sensor-noise std
    comes from the linear-light model carried through the gamma, at the frame's mean level.

    Parameters
    ----------
    image
        (H, W, 3) RGB uint8 render.
    rng
        Source of the sensor noise (seeds OpenCV's generator, so replays are identical).
    sun_uv
        Where the sun projects in the image (pixels), or None when it is behind the camera.
    sun_off_axis
        Angle (rad) between the optical axis and the direction to the sun (glare strength).
    still
        Selects the JPEG quality (still or video stream).
    noise_bank
        Read the sensor noise from the process's bank of normal values (:func:`normal_bank`)
        instead of drawing it: the same statistics, other values (fast frames).

    Returns
    -------
    image, jpeg, gain
        The decoded JPEG image (what a user's file holds), its bytes, and the exposure gain
        (linear light) that auto exposure chose.
    """
    quality = params.jpeg_quality_still if still else params.jpeg_quality_video
    if not params.enabled:
        ok, buf = cv2.imencode(".jpg", image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
        return image, buf.tobytes() if ok else b"", 1.0
    h, w = image.shape[:2]
    glare = params.glare and sun_off_axis < math.radians(60.0)
    if glare:
        image = _veil(image, sun_off_axis)
    gain = 1.0
    if params.auto_exposure:
        sub = _SRGB_TO_LIN[image[::8, ::8]]
        luma = float(np.mean(sub @ np.array([0.2126, 0.7152, 0.0722], np.float32)))
        gain = min(max(params.target_mean / max(luma, 1e-4), params.min_gain), params.max_gain)
    factor = _vignette_srgb(h, w, params.vignetting)
    exposed = cv2.multiply(image, factor, scale=gain ** (1.0 / 2.2), dtype=cv2.CV_8U)
    # Sensor noise at the std of the frame's mean level (the per-pixel signal dependence costs
    # a full-frame float pass and changes little at these noise levels).
    if glare and sun_uv is not None:
        # the sun itself saturates whatever the exposure
        lit = exposed.astype(np.float32) + _halo(h, w, sun_uv) * np.array(
            [1.0, 0.97, 0.9], np.float32
        )
        exposed = np.clip(lit, 0, 255).astype(np.uint8)
    level = int(np.clip(np.mean(exposed[::8, ::8]), 0, 255))
    sigma = float(_noise_sigma_lut(params.read_noise, params.shot_noise)[level])
    draw = int(rng.integers(0, 2**31 - 1))  # the one draw (skip_photometrics)
    out8 = _add_noise(np.asarray(exposed, np.uint8), sigma, draw, noise_bank)
    # channel swaps by cvtColor: the same bytes as a reversed view, without its strided copy
    bgr8 = cv2.cvtColor(out8, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr8, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 RGB
        return out8, b"", gain
    jpeg = buf.tobytes()
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    assert bgr is not None
    decoded: NDArray[np.uint8] = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.uint8)
    return decoded, jpeg, gain

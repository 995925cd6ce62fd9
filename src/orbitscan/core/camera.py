"""Pinhole camera model with Brown distortion, and camera specs (the database is parsed here, read from disk by io/cameras.py)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CameraIntrinsics",
    "CameraSpec",
    "parse_camera_database",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels plus Brown distortion (OpenCV's k1, k2, p1, p2).

    Pixel coordinates follow OpenCV: u right, v down, origin at the centre of the top-left pixel.
    The optical frame is x right, y down, z forward.

    Examples
    --------
    >>> cam = CameraIntrinsics.from_sensor(
    ...     sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=4000, height_px=3000
    ... )
    >>> round(cam.fx, 1), round(cam.hfov_deg, 1)
    (2340.4, 81.0)
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 pixels, got {getattr(self, name)}")
        for name in ("width_px", "height_px"):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"{name} must be a positive pixel count, got {getattr(self, name)}"
                )

    @classmethod
    def from_sensor(
        cls,
        *,
        sensor_width_mm: float,
        sensor_height_mm: float,
        focal_mm: float,
        width_px: int,
        height_px: int,
        k1: float = 0.0,
        k2: float = 0.0,
        p1: float = 0.0,
        p2: float = 0.0,
    ) -> CameraIntrinsics:
        """Intrinsics from the physical sensor size and focal length; principal point centred."""
        if sensor_width_mm <= 0 or sensor_height_mm <= 0:
            raise ValueError("sensor_width_mm and sensor_height_mm must be > 0")
        if focal_mm <= 0:
            raise ValueError(f"focal_mm must be > 0, got {focal_mm}")
        return cls(
            fx=focal_mm * width_px / sensor_width_mm,
            fy=focal_mm * height_px / sensor_height_mm,
            cx=(width_px - 1) / 2.0,
            cy=(height_px - 1) / 2.0,
            width_px=width_px,
            height_px=height_px,
            k1=k1,
            k2=k2,
            p1=p1,
            p2=p2,
        )

    # --- fields of view -------------------------------------------------------------------
    @property
    def hfov(self) -> float:
        """Horizontal field of view (rad), across the full image width."""
        return 2.0 * math.atan(self.width_px / (2.0 * self.fx))

    @property
    def vfov(self) -> float:
        """Vertical field of view (rad)."""
        return 2.0 * math.atan(self.height_px / (2.0 * self.fy))

    @property
    def dfov(self) -> float:
        """Diagonal field of view (rad)."""
        half_w = self.width_px / (2.0 * self.fx)
        half_h = self.height_px / (2.0 * self.fy)
        return 2.0 * math.atan(math.hypot(half_w, half_h))

    @property
    def hfov_deg(self) -> float:
        return math.degrees(self.hfov)

    @property
    def vfov_deg(self) -> float:
        return math.degrees(self.vfov)

    @property
    def dfov_deg(self) -> float:
        return math.degrees(self.dfov)

    @property
    def has_distortion(self) -> bool:
        return any(c != 0.0 for c in (self.k1, self.k2, self.p1, self.p2))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> NDArray[np.float64]:
        """Distortion coefficients in OpenCV order (k1, k2, p1, p2)."""
        return np.array([self.k1, self.k2, self.p1, self.p2])

    def scaled(self, width_px: int, height_px: int) -> CameraIntrinsics:
        """The same lens at another resolution (e.g. the live video stream of a still camera)."""
        sx = width_px / self.width_px
        sy = height_px / self.height_px
        return replace(
            self,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width_px=width_px,
            height_px=height_px,
        )

    def cropped_to_aspect(self, width_px: int, height_px: int) -> CameraIntrinsics:
        """The live video of this still lens: scaled by width, cropped to the stream's aspect
        (a 16:9 stream of a 4:3 sensor loses the top and bottom), principal point centred.

        The distortion coefficients are dropped: the result is a pinhole model.

        >>> still = CameraIntrinsics(fx=2000.0, fy=2000.0, cx=1999.5, cy=1499.5, width_px=4000,
        ...     height_px=3000)
        >>> v = still.cropped_to_aspect(1280, 720)
        >>> v.fx, v.cx, v.cy
        (640.0, 639.5, 359.5)
        """
        s = width_px / self.width_px
        return CameraIntrinsics(
            fx=self.fx * s,
            fy=self.fy * s,
            cx=(width_px - 1) / 2.0,
            cy=(height_px - 1) / 2.0,
            width_px=width_px,
            height_px=height_px,
        )

    # --- distortion -----------------------------------------------------------------------
    def distort(self, xy_norm: ArrayLike) -> NDArray[np.float64]:
        """Apply Brown distortion to normalised image coordinates, shape (N, 2)."""
        xy = np.asarray(xy_norm, dtype=float).reshape(-1, 2)
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
        xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x)
        yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y
        return np.stack([xd, yd], axis=1)

    def undistort(self, xy_dist: ArrayLike, iterations: int = 20) -> NDArray[np.float64]:
        """Invert :meth:`distort` by fixed-point iteration (exact to ~1e-12 for drone lenses)."""
        xyd = np.asarray(xy_dist, dtype=float).reshape(-1, 2)
        if not self.has_distortion:
            return xyd.copy()
        xy = xyd.copy()
        for _ in range(iterations):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
            dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x)
            dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y
            xy = np.stack([(xyd[:, 0] - dx) / radial, (xyd[:, 1] - dy) / radial], axis=1)
        return xy

    # --- projection -----------------------------------------------------------------------
    def project(self, points_in_camera: ArrayLike) -> NDArray[np.float64]:
        """Project 3D points in the optical frame (N, 3), metres, to pixels (N, 2).

        Points at or behind the camera (z <= 0) give NaN.
        """
        p = np.asarray(points_in_camera, dtype=float).reshape(-1, 3)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[:, :2] / z[:, None]
        xy[z <= 0] = np.nan
        if self.has_distortion:
            xy = self.distort(xy)
        uv = np.empty_like(xy)
        uv[:, 0] = self.fx * xy[:, 0] + self.cx
        uv[:, 1] = self.fy * xy[:, 1] + self.cy
        return uv

    def unproject(self, uv: ArrayLike, depth: ArrayLike) -> NDArray[np.float64]:
        """Pixels (N, 2) and depths along the optical axis (N,) -> points in the optical frame."""
        rays = self.ray(uv)
        d = np.asarray(depth, dtype=float).reshape(-1)
        return rays / rays[:, 2:3] * d[:, None]

    def ray(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Unit viewing rays in the optical frame (N, 3) through pixels (N, 2)."""
        pix = np.asarray(uv, dtype=float).reshape(-1, 2)
        xyd = np.stack([(pix[:, 0] - self.cx) / self.fx, (pix[:, 1] - self.cy) / self.fy], axis=1)
        xy = self.undistort(xyd)
        rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def in_image(self, uv: ArrayLike, margin_px: float = 0.0) -> NDArray[np.bool_]:
        """Whether pixels (N, 2) fall inside the image, at least ``margin_px`` from its edge."""
        pix = np.asarray(uv, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (
                (pix[:, 0] >= -0.5 + margin_px)
                & (pix[:, 0] <= self.width_px - 0.5 - margin_px)
                & (pix[:, 1] >= -0.5 + margin_px)
                & (pix[:, 1] <= self.height_px - 0.5 - margin_px)
            )


_POSITIVE_FIELDS = (
    "sensor_width_mm",
    "sensor_height_mm",
    "focal_mm",
    "width_px",
    "height_px",
    "min_photo_interval_s",
    "shutter_s",
    "fastest_shutter_s",
    "video_width_px",
    "video_height_px",
    "cruise_speed_m_s",
    "max_speed_m_s",
    "battery_min",
    "hover_power_w",
    "battery_wh",
)


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraSpec:
    """A drone camera as sold: sensor, lens, still resolution, and the limits planning needs."""

    key: str
    name: str
    make: str
    model: str
    sensor_width_mm: float
    sensor_height_mm: float
    focal_mm: float
    width_px: int
    height_px: int
    min_photo_interval_s: float = 2.0
    shutter_s: float = 1.0 / 500.0
    fastest_shutter_s: float = 1.0 / 8000.0  # the shortest exposure it offers (Phantom 4)
    video_width_px: int = 1280
    video_height_px: int = 720
    cruise_speed_m_s: float = 8.0
    max_speed_m_s: float = 16.0
    battery_min: float = 25.0
    hover_power_w: float = 150.0
    battery_wh: float = 80.0
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    def __post_init__(self) -> None:
        for name in _POSITIVE_FIELDS:
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):  # NaN fails the first test
                raise ValueError(
                    f"camera {self.key!r}: {name} = {value} must be a finite number > 0"
                )
        for name in ("k1", "k2", "p1", "p2"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"camera {self.key!r}: {name} must be a finite number")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_sensor(
            sensor_width_mm=self.sensor_width_mm,
            sensor_height_mm=self.sensor_height_mm,
            focal_mm=self.focal_mm,
            width_px=self.width_px,
            height_px=self.height_px,
            k1=self.k1,
            k2=self.k2,
            p1=self.p1,
            p2=self.p2,
        )

    @property
    def focal_35mm(self) -> float:
        """35 mm-equivalent focal length (diagonal crop factor)."""
        return (
            self.focal_mm
            * math.hypot(36.0, 24.0)
            / math.hypot(self.sensor_width_mm, self.sensor_height_mm)
        )


_FIELDS = set(CameraSpec.__dataclass_fields__)


def parse_camera_database(text: str, source: str) -> dict[str, CameraSpec]:
    """Cameras of a database in TOML text (tables ``[camera.<key>]``); ``source`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML ({exc})") from exc
    cameras = data.get("camera")
    if not isinstance(cameras, dict):
        raise ValueError(f"{source}: expected tables named [camera.<key>]")
    out: dict[str, CameraSpec] = {}
    for key, entry in cameras.items():
        if not isinstance(entry, dict):
            raise ValueError(f"{source}: [camera.{key}] must be a table")
        unknown = set(entry) - _FIELDS
        if unknown:
            raise ValueError(
                f"{source}: [camera.{key}] has unknown field(s) {sorted(unknown)}; "
                f"accepted: {sorted(_FIELDS - {'key'})}"
            )
        try:
            out[key] = CameraSpec(key=key, **entry)
        except TypeError as exc:
            raise ValueError(f"{source}: [camera.{key}]: {exc}") from exc
    return out

"""Finding the target in a video frame: the result types, the detector interface, and the
classical detector that suits the simulated car (colour segmentation, connected components and
a size gate).

A learned detector (an ONNX model, say) plugs in by implementing :class:`TargetDetector`:
``detect(image, hint=None)`` returning a :class:`TargetDetection` or a falsy
:class:`DetectionFailure` with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ColourDetectorParams",
    "ColourTargetDetector",
    "DetectionFailure",
    "DetectionHint",
    "TargetDetection",
    "TargetDetector",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class TargetDetection:
    """The target in one image: centre (px; u right, v down), box (u0, v0, u1, v1), pixel area
    and a confidence in [0, 1]."""

    u: float
    v: float
    box: tuple[float, float, float, float]
    area_px: float
    score: float

    def __bool__(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True, slots=True)
class DetectionFailure:
    """No target found; ``reason`` says why."""

    reason: str

    def __bool__(self) -> bool:
        return False


@dataclass(frozen=True, kw_only=True, slots=True)
class DetectionHint:
    """What the tracker expects: the predicted centre (px) and the target's expected area (px)."""

    u: float | None = None
    v: float | None = None
    expected_area_px: float | None = None


@runtime_checkable
class TargetDetector(Protocol):
    """Anything that finds the target in an RGB uint8 (H, W, 3) image."""

    def detect(
        self, image: NDArray[np.uint8], hint: DetectionHint | None = None
    ) -> TargetDetection | DetectionFailure: ...


@dataclass(frozen=True, kw_only=True, slots=True)
class ColourDetectorParams:
    """The target's paint in OpenCV's HSV_FULL (hue 0-255) and the size gate."""

    hue: float = 220.0  # magenta paint (RGB 210, 40, 180) reads ~218-222 under sun and haze
    hue_tolerance: float = 16.0
    min_saturation: int = 90
    min_value: int = 50
    min_area_px: int = 6
    area_ratio_range: tuple[float, float] = (0.12, 4.0)  # area / expected area accepted
    max_jump_frac: float = 0.35  # a blob further than this x image width from the hint is refused

    def __post_init__(self) -> None:
        if not (0 <= self.hue < 256 and 0 < self.hue_tolerance < 128):
            raise ValueError("hue must be in [0, 256) and hue_tolerance in (0, 128)")
        if not (0 <= self.min_saturation <= 255 and 0 <= self.min_value <= 255):
            raise ValueError("min_saturation and min_value must be in [0, 255]")
        if self.min_area_px < 1:
            raise ValueError(f"min_area_px must be >= 1, got {self.min_area_px}")
        lo, hi = self.area_ratio_range
        if not 0 < lo < 1 < hi:
            raise ValueError(f"area_ratio_range must be (lo < 1 < hi), got {self.area_ratio_range}")
        if not self.max_jump_frac > 0:
            raise ValueError(f"max_jump_frac must be > 0, got {self.max_jump_frac}")


class ColourTargetDetector:
    """Colour segmentation + connected components + size gate (implements TargetDetector).

    >>> img = np.full((120, 160, 3), (60, 120, 40), np.uint8)
    >>> img[50:60, 70:90] = (210, 40, 180)
    >>> d = ColourTargetDetector().detect(img)
    >>> round(d.u, 1), round(d.v, 1), d.area_px
    (79.5, 54.5, 200.0)
    """

    def __init__(self, params: ColourDetectorParams | None = None) -> None:
        self.params = params or ColourDetectorParams()

    def mask(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """uint8 (H, W) mask, 255 where the pixel has the target's colour."""
        p = self.params
        hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV_FULL)
        dh = np.abs(hsv[..., 0].astype(np.int16) - round(p.hue))
        dh = np.minimum(dh, 256 - dh)
        ok = (
            (dh <= p.hue_tolerance)
            & (hsv[..., 1] >= p.min_saturation)
            & (hsv[..., 2] >= p.min_value)
        )
        return ok.astype(np.uint8) * 255

    def detect(
        self, image: NDArray[np.uint8], hint: DetectionHint | None = None
    ) -> TargetDetection | DetectionFailure:
        p = self.params
        if image.ndim != 3 or image.shape[2] != 3:
            return DetectionFailure(reason=f"need an (H, W, 3) image, got shape {image.shape}")
        mask = self.mask(image)
        n, _labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return DetectionFailure(reason="no pixel of the target's colour")
        areas = stats[1:, cv2.CC_STAT_AREA].astype(float)
        keep = areas >= p.min_area_px
        if hint is not None and hint.expected_area_px:
            lo, hi = p.area_ratio_range
            keep &= (areas >= lo * hint.expected_area_px) & (areas <= hi * hint.expected_area_px)
        if not keep.any():
            return DetectionFailure(reason=f"{n - 1} colour blob(s), none of the target's size")
        idx = np.nonzero(keep)[0]
        if hint is not None and hint.u is not None and hint.v is not None:
            dist = np.hypot(cents[1 + idx, 0] - hint.u, cents[1 + idx, 1] - hint.v)
            best = int(idx[np.argmin(dist - 1e-3 * areas[idx])])
            if float(np.min(dist)) > p.max_jump_frac * image.shape[1]:
                return DetectionFailure(reason="the nearest blob is far from the prediction")
        else:
            best = int(idx[np.argmax(areas[idx])])
        x, y, w, h, area = (int(s) for s in stats[1 + best])
        # the blob's mean position (pixel centres): the target's centre in the image
        u, v = (float(c) for c in cents[1 + best])
        score = 1.0
        if hint is not None and hint.expected_area_px:
            score = float(math.exp(-abs(math.log(area / hint.expected_area_px))))
        return TargetDetection(
            u=u,
            v=v,
            box=(float(x), float(y), float(x + w), float(y + h)),
            area_px=float(area),
            score=score,
        )

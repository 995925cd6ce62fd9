"""Which ball colour stands out from a site's ground, in the detector's hue/saturation space.

The default marker detector keeps pixels whose OpenCV HSV_FULL hue lies within a tolerance of
the ball's and whose saturation passes a floor (:mod:`orbitscan.core.markers.colour`). A ground
pixel can only be mistaken for a ball if it is saturated enough; among those, the one nearest
the ball's hue decides. The margin of a colour is that nearest hue distance (a low quantile,
so a few stray pixels do not decide), in degrees; the colour with the largest margin wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from orbitscan.core.markers.colour import hsv_full, hsv_of_rgb
from orbitscan.core.markers.params import check_range

#: Ball colours one can buy, 8-bit sRGB.
BALL_COLOURS: dict[str, tuple[int, int, int]] = {
    "red": (205, 32, 28),
    "orange": (235, 120, 22),
    "yellow": (225, 205, 30),
    "green": (40, 170, 60),
    "cyan": (20, 180, 200),
    "blue": (30, 70, 210),
    "magenta": (200, 40, 170),
}


@dataclass(frozen=True, kw_only=True, slots=True)
class ColourChoiceParams:
    """``saturation_rel``: a ground pixel counts when its saturation is at least this times the
    ball's (the calibration's floor is 0.55 of the ball's darker pixels); ``quantile`` of the hue
    distances taken as the margin; ``hue_tol_deg`` the detector's default hue tolerance."""

    saturation_rel: float = 0.5
    value_min: float = 24.0  # darker pixels have no reliable hue (MarkerCalibration.value_min)
    quantile: float = 0.001
    hue_tol_deg: float = 14.0 * 360.0 / 256.0  # MarkerCalibration.hue_tol
    max_pixels: int = 400_000  # the photo is subsampled to about this many pixels

    def __post_init__(self) -> None:
        check_range("saturation_rel", self.saturation_rel, 0.0, 1.0)
        check_range("value_min", self.value_min, 0.0, 254.0)
        check_range("quantile", self.quantile, 0.0, 0.5)
        check_range("hue_tol_deg", self.hue_tol_deg, 0.0, 180.0)
        check_range("max_pixels", self.max_pixels, 100, 1e8)


@dataclass(frozen=True, kw_only=True, slots=True)
class ColourScore:
    """One colour: its hue (deg), the margin (deg) to the nearest saturated ground hue, and the
    share of ground pixels the detector's default hue/saturation test would pass."""

    name: str
    rgb: tuple[int, int, int]
    hue_deg: float
    margin_deg: float
    ground_fraction: float


@dataclass(frozen=True, kw_only=True, slots=True)
class ColourChoice:
    """The best colour and every candidate's score (best first)."""

    best: ColourScore
    scores: tuple[ColourScore, ...]
    hue_tol_deg: float

    @property
    def margin_beyond_tolerance_deg(self) -> float:
        """How far the nearest ground hue stays outside the detector's hue tolerance."""
        return self.best.margin_deg - self.hue_tol_deg


def choose_ball_colour(
    ground_rgb: ArrayLike,
    candidates: dict[str, tuple[int, int, int]] | None = None,
    params: ColourChoiceParams | None = None,
) -> ColourChoice:
    """Score each candidate ball colour against a photo of the ground (H, W, 3) RGB uint8.

    >>> import numpy as np
    >>> grass = np.zeros((40, 40, 3), np.uint8); grass[:] = (70, 120, 45)
    >>> choose_ball_colour(grass).best.name in ("magenta", "red", "blue")
    True
    """
    p = params if params is not None else ColourChoiceParams()
    cands = candidates if candidates is not None else BALL_COLOURS
    if not cands:
        raise ValueError("no candidate colours; accepted: names with 8-bit RGB colours")
    img = np.asarray(ground_rgb)
    if img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
        raise ValueError(f"the ground photo must be RGB uint8 (H, W, 3), got {img.shape}")
    step = max(1, int(np.ceil(np.sqrt(img.shape[0] * img.shape[1] / p.max_pixels))))
    sub = np.ascontiguousarray(img[::step, ::step, :3])
    hsv = hsv_full(sub, swap=False).reshape(-1, 3).astype(float)
    h, s, v = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    scores = []
    for name, rgb in cands.items():
        ch, cs, _cv = hsv_of_rgb(rgb)
        if cs < 40:
            raise ValueError(f"colour {name} {rgb} is too grey for a marker")
        strong = (s >= p.saturation_rel * cs) & (v >= p.value_min)
        dh = np.abs((h[strong] - ch + 128.0) % 256.0 - 128.0) * 360.0 / 256.0
        margin = float(np.quantile(dh, p.quantile)) if dh.size else 180.0
        hit = float((dh <= p.hue_tol_deg).sum()) / max(h.size, 1)
        scores.append(
            ColourScore(
                name=name,
                rgb=tuple(int(c) for c in rgb),  # type: ignore[arg-type]
                hue_deg=ch * 360.0 / 256.0,
                margin_deg=margin,
                ground_fraction=hit,
            )
        )
    scores.sort(key=lambda c: (-c.margin_deg, c.ground_fraction))
    return ColourChoice(best=scores[0], scores=tuple(scores), hue_tol_deg=p.hue_tol_deg)

"""Synthetic frames of balls among marker-coloured distractors, for the detector's precision.

The balls, ground and sun shadows are :func:`orbitscan.sim.synthetic.make_synthetic_frame`'s;
on top of them, in the marker colour, come capsules (a segment's round-ended neighbourhood,
shaded like a cylinder lying on the ground: its ends are half-discs of a ball's size), squares
(rounded corners or sharp), irregular smoothed blobs and specks far smaller than the smallest
ball. About half of the distractors lie inside a shadow patch of their own. Blur, sensor noise
and JPEG come last, as in :mod:`orbitscan.sim.synthetic`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.sim.synthetic import (
    MARKER_COLOURS,
    SyntheticFrame,
    SyntheticParams,
    make_synthetic_frame,
)

__all__ = ["DISTRACTOR_KINDS", "DistractorParams", "make_distractor_frame"]

#: The distractor kinds, in the order they are drawn.
DISTRACTOR_KINDS = ("capsule", "square", "blob", "speck")
_SHADOW = 0.33  # light left in a sun shadow (as in sim/synthetic.py)
_SKY_TINT = np.array([0.92, 1.0, 1.12], np.float32)


@dataclass(frozen=True, kw_only=True, slots=True)
class DistractorParams:
    """What to draw. Radii in pixels; ``speck_rel`` the specks' radius range as fractions of the
    smallest ball radius; ``shade_fraction`` the share of distractors put in a shadow patch."""

    width_px: int = 1920
    height_px: int = 1080
    colour_rgb: tuple[int, int, int] = MARKER_COLOURS["red"]
    radius_px: tuple[float, float] = (7.0, 15.0)
    n_balls: int = 6
    n_shadowed: int = 2
    n_capsules: int = 4
    n_squares: int = 3
    n_blobs: int = 3
    n_specks: int = 16
    speck_rel: tuple[float, float] = (0.12, 0.4)
    shade_fraction: float = 0.5
    blur_sigma_px: float = 0.8
    noise_sigma: float = 2.5
    jpeg_quality: int = 92

    def __post_init__(self) -> None:
        if not 0 < self.radius_px[0] <= self.radius_px[1]:
            raise ValueError("radius_px must be (min, max) with 0 < min <= max")
        if not 0 < self.speck_rel[0] <= self.speck_rel[1] < 1:
            raise ValueError("speck_rel must be (min, max) with 0 < min <= max < 1")
        if not 0.0 <= self.shade_fraction <= 1.0:
            raise ValueError("shade_fraction must lie in [0, 1]")
        if not 0 <= self.jpeg_quality <= 100:
            raise ValueError("jpeg_quality must lie in [0, 100] (0: no JPEG)")


def make_distractor_frame(
    params: DistractorParams | None = None, *, seed: int = 0
) -> SyntheticFrame:
    """Draw one frame: balls with known centres and marker-coloured distractors around them.

    >>> f = make_distractor_frame(DistractorParams(width_px=480, height_px=360,
    ...     radius_px=(8.0, 10.0), n_balls=2, n_specks=3), seed=1)
    >>> f.image.shape, len(f.balls), sorted({k for _u, _v, k in f.distractors})
    ((360, 480, 3), 2, ['blob', 'capsule', 'speck', 'square'])
    """
    p = params if params is not None else DistractorParams()
    base = make_synthetic_frame(
        SyntheticParams(
            width_px=p.width_px,
            height_px=p.height_px,
            colour_rgb=p.colour_rgb,
            n_balls=p.n_balls,
            n_shadowed=p.n_shadowed,
            radius_px=p.radius_px,
            n_distractors=0,
            n_specks=0,
            blur_sigma_px=0.0,
            noise_sigma=0.0,
            jpeg_quality=0,
        ),
        seed=seed,
    )
    rng = np.random.default_rng([seed, 7919])
    img = base.image.astype(np.float32)
    # Balls keep clear of distractors and their shadow patches (cast shadows included).
    placed = [(b.u, b.v, 2.0 * b.radius_px + 4.0) for b in base.balls]
    drawn: list[tuple[float, float, str]] = []
    kinds = (
        ["capsule"] * p.n_capsules
        + ["square"] * p.n_squares
        + ["blob"] * p.n_blobs
        + ["speck"] * p.n_specks
    )
    for kind in kinds:
        r = float(rng.uniform(*p.radius_px))
        if kind == "speck":
            r = float(rng.uniform(*p.speck_rel)) * p.radius_px[0]
        reach = _reach(kind, r)
        spot = _place(rng, placed, reach, p.width_px, p.height_px)
        if spot is None:
            continue
        shaded = kind != "speck" and bool(rng.random() < p.shade_fraction)
        if shaded:
            _shade_patch(img, rng, spot, reach)
        _draw_shape(img, rng, kind, spot, r, p.colour_rgb, _SHADOW if shaded else 1.0)
        drawn.append((spot[0], spot[1], kind))
    out = _optics(img, rng, p)
    return SyntheticFrame(
        image=out, balls=base.balls, distractors=tuple(drawn), colour_rgb=base.colour_rgb
    )


def _reach(kind: str, r: float) -> float:
    """Radius (px) of the disc a distractor of size ``r`` and its shadow patch stay inside."""
    return {"capsule": 5.5 * r, "square": 2.2 * r, "blob": 2.2 * r, "speck": r + 3.0}[kind]


def _place(
    rng: np.random.Generator,
    placed: list[tuple[float, float, float]],
    reach: float,
    w: int,
    h: int,
) -> tuple[float, float] | None:
    for _ in range(300):
        u = float(rng.uniform(reach, w - 1 - reach))
        v = float(rng.uniform(reach, h - 1 - reach))
        if all(math.hypot(u - a, v - b) > reach + c + 4.0 for a, b, c in placed):
            placed.append((u, v, reach))
            return u, v
    return None


def _shade_patch(
    img: NDArray[np.float32], rng: np.random.Generator, spot: tuple[float, float], reach: float
) -> None:
    """A soft sun shadow (bluish skylight) over the disc of radius ``reach`` around ``spot``."""
    h, w = img.shape[:2]
    cu, cv = spot
    x0, x1 = max(0, int(cu - reach - 2)), min(w, int(cu + reach + 3))
    y0, y1 = max(0, int(cv - reach - 2)), min(h, int(cv + reach + 3))
    ang = np.sort(rng.uniform(0, 2 * math.pi, 7))
    rad = rng.uniform(0.85, 1.0, 7) * reach
    pts = np.c_[cu + rad * np.cos(ang) - x0, cv + rad * np.sin(ang) - y0]
    light = np.ones((y1 - y0, x1 - x0), np.float32)
    cv2.fillPoly(light, [np.round(pts * 16).astype(np.int32)], _SHADOW, cv2.LINE_AA, shift=4)
    light = cv2.GaussianBlur(light, (0, 0), max(1.0, 0.05 * reach))
    depth = np.clip((1.0 - light) / (1.0 - _SHADOW), 0.0, 1.0)[..., None]
    img[y0:y1, x0:x1] *= light[..., None] * (1.0 + (_SKY_TINT - 1.0) * depth)


def _draw_shape(
    img: NDArray[np.float32],
    rng: np.random.Generator,
    kind: str,
    spot: tuple[float, float],
    r: float,
    colour: tuple[int, int, int],
    light: float,
) -> None:
    """One marker-coloured shape of size ``r`` at ``spot``, with exact (supersampled) coverage."""
    h, w = img.shape[:2]
    cu, cv = spot
    ext = _reach(kind, r) if kind != "speck" else r + 2.0
    x0, x1 = max(0, int(cu - ext - 2)), min(w, int(cu + ext + 3))
    y0, y1 = max(0, int(cv - ext - 2)), min(h, int(cv + ext + 3))
    ss = 5
    off = (np.arange(ss) + 0.5) / ss - 0.5
    ox, oy = (g.ravel() for g in np.meshgrid(off, off))  # ss*ss sub-pixel offsets
    # (rows, cols, ss*ss) positions relative to the shape's centre, broadcast
    sx = (np.arange(x0, x1, dtype=float)[:, None] + ox[None, :] - cu)[None, :, :]
    sy = (np.arange(y0, y1, dtype=float)[:, None] + oy[None, :] - cv)[:, None, :]
    a = float(rng.uniform(0, math.pi))
    ca, sa = math.cos(a), math.sin(a)
    along = sx * ca + sy * sa  # shape axes
    across = -sx * sa + sy * ca
    shade = np.ones_like(along * across)
    if kind == "capsule":
        end = r * float(rng.uniform(0.8, 1.15))  # its ends are half-balls of a ball's size
        half = end * float(rng.uniform(0.8, 2.0))  # half the straight part
        d = np.hypot(np.maximum(np.abs(along) - half, 0.0), across)
        inside = d <= end
        # a cylinder on the ground: brightest along the lit side of its axis
        tilt = float(rng.uniform(-0.8, 0.8))
        shade = 0.55 + 0.45 * np.clip(1.0 - (across / end - tilt) ** 2 / 2.0, 0.0, 1.0)
    elif kind == "square":
        hs = r * float(rng.uniform(0.8, 1.0))
        corner = hs * float(rng.uniform(0.0, 0.2))  # corners rounded up to 20 %
        qx = np.maximum(np.abs(along) - (hs - corner), 0.0)
        qy = np.maximum(np.abs(across) - (hs - corner), 0.0)
        inside = np.hypot(qx, qy) <= corner
    elif kind == "blob":
        n_h = 5
        phase = rng.uniform(0, 2 * math.pi, n_h)
        amp = rng.uniform(0.12, 0.3, n_h) * np.array([0.0, 1.0, 1.0, 0.7, 0.5])  # lobes 2 to 5
        theta = np.arctan2(across, along)
        edge = r * (1.0 + sum(amp[k] * np.cos((k + 1) * theta + phase[k]) for k in range(n_h)))
        inside = np.hypot(along, across) <= edge
    else:
        inside = np.hypot(along, across) <= r
    cov = (inside * 1.0).mean(axis=2)
    tone = (inside * shade).sum(axis=2) / np.maximum(inside.sum(axis=2), 1)
    bright = light * float(rng.uniform(0.7, 1.05))
    col = np.asarray(colour, np.float32)[None, None, :] * (bright * tone)[..., None]
    patch = img[y0:y1, x0:x1]
    patch[:] = patch * (1.0 - cov[..., None]) + col * cov[..., None]


def _optics(
    img: NDArray[np.float32], rng: np.random.Generator, p: DistractorParams
) -> NDArray[np.uint8]:
    """Blur, sensor noise, 8 bits and JPEG (as :mod:`orbitscan.sim.synthetic` finishes a frame)."""
    blurred: Any = cv2.GaussianBlur(img, (0, 0), p.blur_sigma_px) if p.blur_sigma_px > 0 else img
    if p.noise_sigma > 0:
        blurred = blurred + p.noise_sigma * rng.standard_normal(img.shape, dtype=np.float32)
    out: Any = np.clip(np.rint(blurred), 0, 255).astype(np.uint8)
    if p.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 RGB
            raise RuntimeError("JPEG encoding failed")
        decoded: Any = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        out = decoded[..., ::-1]
    return np.ascontiguousarray(out)

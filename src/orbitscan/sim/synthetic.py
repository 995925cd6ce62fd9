# numpy dtype unions make drawing code noisy for mypy; the arrays here are float32 images.
# mypy: disable-error-code="assignment,no-redef,attr-defined,index"
"""Synthetic marker frames with exact ground truth, for tests and benchmarks (numpy/OpenCV only).

A frame is textured ground, sun shadows, shaded balls with sub-pixel true centres (some inside a
shadow), same-coloured non-round distractors (elongated, square, irregular), specks below the
size limit, then blur, sensor noise and JPEG. The ``backlit`` variant lights the balls from
behind and adds a warm veil and a soft flare. Ball edges are drawn with exact pixel coverage
(supersampled), so the true centre of each ball is the centre of its drawn disc.

Real simulator frames of a scene, with the same kind of truth, are
:func:`orbitscan.vehicles.sim_frames.render_orbit_frames` (they need the simulated vehicle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MARKER_COLOURS",
    "SyntheticBall",
    "SyntheticFrame",
    "SyntheticParams",
    "make_synthetic_frame",
]

_SHADOW_FACTOR = 0.33  # light left in a sun shadow
_SKY_TINT = (0.92, 1.0, 1.12)  # skylight in shadows is bluish
# A drawn ball before its shadow is known: centre u, v, radius (px), in a shadow patch.
_Ball = tuple[float, float, float, bool]

#: Ball colours (8-bit sRGB) used by the tests.
MARKER_COLOURS: dict[str, tuple[int, int, int]] = {
    "red": (205, 32, 28),
    "orange": (235, 120, 22),
    "yellow": (225, 205, 30),
    "blue": (30, 70, 210),
    "magenta": (200, 40, 170),
}


@dataclass(frozen=True, kw_only=True, slots=True)
class SyntheticBall:
    """Ground truth of one drawn ball: centre (px), radius (px), in a shadow, cut by the border."""

    u: float
    v: float
    radius_px: float
    shadowed: bool
    partial: bool


@dataclass(frozen=True, kw_only=True, slots=True)
class SyntheticFrame:
    """An RGB uint8 image (H, W, 3) and its balls; distractors as (u, v, kind) for reference."""

    image: NDArray[np.uint8]
    balls: tuple[SyntheticBall, ...]
    distractors: tuple[tuple[float, float, str], ...]
    colour_rgb: tuple[int, int, int]


@dataclass(frozen=True, kw_only=True, slots=True)
class SyntheticParams:
    """What to draw. Radii in pixels; ``noise_sigma`` in 8-bit units; ``jpeg_quality`` 0 = none."""

    width_px: int = 1920
    height_px: int = 1080
    colour_rgb: tuple[int, int, int] = MARKER_COLOURS["red"]
    n_balls: int = 8
    n_shadowed: int = 3
    radius_px: tuple[float, float] = (10.0, 24.0)
    n_touching_pairs: int = 0
    n_border_balls: int = 0
    n_distractors: int = 6  # cycles elongated, square, irregular
    n_specks: int = 12
    speck_radius_px: tuple[float, float] = (1.0, 2.5)
    blur_sigma_px: float = 0.8
    noise_sigma: float = 2.5
    jpeg_quality: int = 92
    backlit: bool = False
    ball_cast_shadows: bool = True
    specular: bool = True

    def __post_init__(self) -> None:
        if self.width_px < 32 or self.height_px < 32:
            raise ValueError("width_px and height_px must be >= 32")
        if not 0 <= self.n_shadowed <= self.n_balls:
            raise ValueError("n_shadowed must lie in [0, n_balls]")
        if not 0 < self.radius_px[0] <= self.radius_px[1]:
            raise ValueError("radius_px must be (min, max) with 0 < min <= max")
        if not 0 <= self.jpeg_quality <= 100:
            raise ValueError("jpeg_quality must lie in [0, 100] (0: no JPEG)")


def _coverage_disc(
    xs: NDArray[np.float64], ys: NDArray[np.float64], cu: float, cv: float, r: float, ss: int = 6
) -> NDArray[np.float64]:
    """Fraction of each pixel square (centres xs, ys) inside the disc, by ss x ss supersampling."""
    off = (np.arange(ss) + 0.5) / ss - 0.5
    cov = np.zeros(np.broadcast_shapes(xs.shape, ys.shape))
    for oy in off:
        dy2 = (ys + oy - cv) ** 2
        for ox in off:
            cov += ((xs + ox - cu) ** 2 + dy2) <= r * r
    return cov / (ss * ss)


def _ground(rng: np.random.Generator, h: int, w: int, backlit: bool) -> NDArray[np.float32]:
    """Grass/gravel-like ground: low-frequency colour patches plus fine texture, float 0..255."""
    palette = np.array(
        [
            [86, 112, 58],
            [104, 120, 70],
            [120, 118, 104],
            [96, 98, 92],
            [70, 92, 50],
            [132, 128, 112],
        ],
        np.float32,
    )
    cells = (max(2, h // 64), max(2, w // 64))
    idx = rng.integers(0, len(palette), size=cells)
    low = palette[idx]
    low = cv2.resize(low, (w, h), interpolation=cv2.INTER_CUBIC)
    small = rng.normal(0.0, 14.0, size=(max(2, h // 4), max(2, w // 4))).astype(np.float32)
    fine = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    g = low + fine[..., None] * np.array([0.9, 1.0, 0.8], np.float32)
    if backlit:
        g *= 0.8
    return g


class _Layout:
    """Non-overlapping discs for balls, distractors and specks, placed at random."""

    def __init__(self, rng: np.random.Generator, w: int, h: int) -> None:
        self.rng = rng
        self.w = w
        self.h = h
        self.placed: list[tuple[float, float, float]] = []

    def free(self, u: float, v: float, r: float, gap: float) -> bool:
        return all(math.hypot(u - a, v - b) > r + c + gap for a, b, c in self.placed)

    def place(self, r: float, gap: float, margin: float) -> tuple[float, float] | None:
        for _ in range(400):
            u = float(self.rng.uniform(margin, self.w - 1 - margin))
            v = float(self.rng.uniform(margin, self.h - 1 - margin))
            if self.free(u, v, r, gap):
                self.placed.append((u, v, r))
                return u, v
        return None


def make_synthetic_frame(params: SyntheticParams | None = None, *, seed: int = 0) -> SyntheticFrame:
    """Draw one frame with known ball centres.

    >>> f = make_synthetic_frame(SyntheticParams(width_px=320, height_px=240, n_balls=3,
    ...     n_shadowed=1, radius_px=(6.0, 9.0), n_distractors=2, n_specks=2), seed=1)
    >>> f.image.shape, f.image.dtype, len(f.balls)
    ((240, 320, 3), dtype('uint8'), 3)
    """
    p = params if params is not None else SyntheticParams()
    rng = np.random.default_rng(seed)
    h, w = p.height_px, p.width_px
    img: Any = _ground(rng, h, w, p.backlit)
    layout = _Layout(rng, w, h)
    balls, n_free = _place_balls(layout, p)
    sun_el, light = _sun(rng, p.backlit)
    shadow = _shadow_map(rng, p, balls, n_free)
    # Any ball whose disc lies mostly in shadow counts as shadowed (random shadows may cover one).
    truth_shadow = []
    for cu, cv, _rr, sh in balls:
        iu, iv = int(np.clip(round(cu), 0, w - 1)), int(np.clip(round(cv), 0, h - 1))
        truth_shadow.append(sh or bool(shadow[iv, iu] < 0.6))
    if p.ball_cast_shadows:
        _cast_ball_shadows(shadow, balls, truth_shadow, light, sun_el)
    tint = np.array(_SKY_TINT, np.float32)
    # Skylight tint grows with the shadow depth (no hard colour edge at the penumbra).
    depth = np.clip((1.0 - shadow) / (1.0 - _SHADOW_FACTOR), 0.0, 1.0)[..., None]
    shade3 = shadow[..., None] * (1.0 + (tint - 1.0) * depth)
    img *= shade3
    truth = _draw_balls(img, p, balls, truth_shadow, light, tint)
    distractors = _draw_distractors(img, layout, p, shadow)
    distractors += _draw_specks(img, layout, p)
    out = _optics_and_sensor(img, rng, p)
    return SyntheticFrame(
        image=np.ascontiguousarray(out),
        balls=tuple(truth),
        distractors=tuple(distractors),
        colour_rgb=tuple(int(c) for c in p.colour_rgb),  # type: ignore[arg-type]
    )


def make_reference_frame(
    width_px: int, height_px: int, colour_rgb: tuple[int, int, int], radius_px: float
) -> SyntheticFrame:
    """A calibration's reference photo for frames of this size: one ball of ``radius_px``, in
    sun, without distractors or specks (seed 999; the benchmark's and the tests' reference
    taken from the flight's distance, as the README asks).

    >>> f = make_reference_frame(320, 240, (200, 40, 40), 8.0)
    >>> len(f.balls), round(f.balls[0].radius_px, 1), f.distractors
    (1, 8.0, ())
    """
    params = SyntheticParams(
        width_px=width_px, height_px=height_px, colour_rgb=colour_rgb, n_balls=1, n_shadowed=0,
        radius_px=(radius_px, radius_px), n_distractors=0, n_specks=0,
    )  # fmt: skip
    return make_synthetic_frame(params, seed=999)


def _place_balls(layout: _Layout, p: SyntheticParams) -> tuple[list[_Ball], int]:
    """Touching pairs, balls cut by the border, then free balls; and how many free ones."""
    rng = layout.rng
    w, h = layout.w, layout.h
    r_lo, r_hi = p.radius_px
    balls: list[_Ball] = []
    n_free = p.n_balls - 2 * p.n_touching_pairs - p.n_border_balls
    if n_free < 0:
        raise ValueError("n_balls must cover the touching pairs and border balls")
    for _ in range(p.n_touching_pairs):
        r1, r2 = rng.uniform(r_lo, r_hi, size=2)
        spot = layout.place(r1 + r2, 3.0 * r_hi, r1 + r2 + 4)
        if spot is None:
            continue
        layout.placed.pop()
        ang = rng.uniform(0, 2 * math.pi)
        gap = rng.uniform(0.0, 0.6)
        c1 = (spot[0] - r2 * math.cos(ang), spot[1] - r2 * math.sin(ang))
        c2 = (c1[0] + (r1 + r2 + gap) * math.cos(ang), c1[1] + (r1 + r2 + gap) * math.sin(ang))
        for (cu, cv), rr in ((c1, r1), (c2, r2)):
            layout.placed.append((cu, cv, rr))
            balls.append((cu, cv, float(rr), False))
    for _ in range(p.n_border_balls):
        rr = float(rng.uniform(r_lo, r_hi))
        side = int(rng.integers(0, 4))
        depth = float(rng.uniform(-0.4, 0.4)) * rr  # centre within 0.4 r of the border line
        t = float(rng.uniform(3 * rr, (w if side < 2 else h) - 3 * rr))
        cu, cv = {0: (t, depth), 1: (t, h - 1 - depth), 2: (depth, t), 3: (w - 1 - depth, t)}[side]
        if layout.free(cu, cv, rr, 3.0):
            layout.placed.append((cu, cv, rr))
            balls.append((cu, cv, rr, False))
    for _ in range(n_free):
        rr = float(rng.uniform(r_lo, r_hi))
        spot = layout.place(rr, 2.5 * rr + 6, rr + 4)
        if spot is not None:
            balls.append((spot[0], spot[1], rr, False))
    return balls, n_free


def _sun(rng: np.random.Generator, backlit: bool) -> tuple[float, NDArray[np.float64]]:
    """The sun's elevation (rad) and the direction of the light on the balls (x east, y north,
    z towards the camera)."""
    sun_az = float(rng.uniform(0, 2 * math.pi))
    sun_el = math.radians(float(rng.uniform(35, 60)))
    light = np.array(
        [math.cos(sun_az) * math.cos(sun_el), math.sin(sun_az) * math.cos(sun_el), math.sin(sun_el)]
    )
    if backlit:
        # Sun low and in front of the camera: the visible half of each ball is unlit.
        light = np.array([math.cos(sun_az) * 0.95, math.sin(sun_az) * 0.95, -0.31])
    return sun_el, light


def _shadow_map(
    rng: np.random.Generator, p: SyntheticParams, balls: list[_Ball], n_free: int
) -> NDArray[np.float32]:
    """Light left by sun shadows (H, W): patches over the first n_shadowed free balls (marked
    shadowed in ``balls``) and two wider ones elsewhere (buildings, trees), softened."""
    h, w = p.height_px, p.width_px
    shadow = np.ones((h, w), np.float32)
    shadow_idx = list(range(len(balls) - n_free, len(balls)))[: p.n_shadowed]
    for i in shadow_idx:
        cu, cv, rr, _ = balls[i]
        n_v = 7
        ang = np.sort(rng.uniform(0, 2 * math.pi, n_v))
        rad = rng.uniform(2.5, 4.5, n_v) * rr
        pts = np.c_[cu + rad * np.cos(ang), cv + rad * np.sin(ang)]
        cv2.fillPoly(
            shadow, [np.round(pts * 16).astype(np.int32)], _SHADOW_FACTOR, cv2.LINE_AA, shift=4
        )
        balls[i] = (cu, cv, rr, True)
    for _ in range(2):
        cu, cv = rng.uniform(0, w), rng.uniform(0, h)
        ang = np.sort(rng.uniform(0, 2 * math.pi, 6))
        rad = rng.uniform(0.05, 0.15, 6) * min(w, h)
        pts = np.c_[cu + rad * np.cos(ang), cv + rad * np.sin(ang)]
        cv2.fillPoly(
            shadow, [np.round(pts * 16).astype(np.int32)], _SHADOW_FACTOR, cv2.LINE_AA, shift=4
        )
    soft = max(1, round(0.004 * min(w, h)))
    return cv2.GaussianBlur(shadow, (0, 0), soft)  # type: ignore[return-value]


def _cast_ball_shadows(
    shadow: NDArray[np.float32],
    balls: list[_Ball],
    truth_shadow: list[bool],
    light: NDArray[np.float64],
    sun_el: float,
) -> None:
    """Cast shadows of sunlit balls on the ground, away from the sun, drawn into ``shadow``."""
    for (cu, cv, rr, _), sh in zip(balls, truth_shadow, strict=True):
        if sh:
            continue
        off = rr / max(math.tan(sun_el), 0.3)
        centre = (
            cu - light[0] / math.hypot(light[0], light[1]) * off,
            cv - light[1] / math.hypot(light[0], light[1]) * off,
        )
        axes = (rr * 0.95, rr * 0.95 + 0.5 * off)
        angle = math.degrees(math.atan2(light[1], light[0]))
        cv2.ellipse(
            shadow,
            (round(centre[0] * 16), round(centre[1] * 16)),
            (round(axes[1] * 16), round(axes[0] * 16)),
            angle,
            0,
            360,
            _SHADOW_FACTOR + 0.1,
            -1,
            cv2.LINE_AA,
            shift=4,
        )


def _draw_balls(
    img: NDArray[np.float32],
    p: SyntheticParams,
    balls: list[_Ball],
    truth_shadow: list[bool],
    light: NDArray[np.float64],
    tint: NDArray[np.float32],
) -> list[SyntheticBall]:
    """Shaded spheres (sky dome, sun, specular) with exact pixel coverage; their truth."""
    h, w = p.height_px, p.width_px
    colour = np.asarray(p.colour_rgb, np.float32)
    view_dir = np.array([0.0, 0.0, 1.0])  # towards the camera (image z out of the ground)
    half = (light + view_dir) / np.linalg.norm(light + view_dir)
    truth: list[SyntheticBall] = []
    for (cu, cv, rr, _), sh in zip(balls, truth_shadow, strict=True):
        x0, x1 = max(0, math.floor(cu - rr - 2)), min(w, math.ceil(cu + rr + 3))
        y0, y1 = max(0, math.floor(cv - rr - 2)), min(h, math.ceil(cv + rr + 3))
        if x1 <= x0 or y1 <= y0:
            continue
        xs = np.arange(x0, x1, dtype=float)[None, :]
        ys = np.arange(y0, y1, dtype=float)[:, None]
        cov = _coverage_disc(xs, ys, cu, cv, rr)
        nx = (xs - cu) / rr
        ny = -(ys - cv) / rr  # image v down -> ground y up (north)
        nz = np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0.0, 1.0))
        ndl = nx * light[0] + ny * light[1] + nz * light[2]
        sky = 0.55 + 0.45 * nz  # sky dome visibility: darker towards the rim
        amb = 0.32 * sky
        if sh:
            shade = (amb / 0.32 * _SHADOW_FACTOR)[..., None] * tint
            spec = np.zeros_like(nz)
        else:
            shade = (amb + 0.75 * np.clip(ndl, 0.0, None))[..., None] * np.ones(3, np.float32)
            ndh = nx * half[0] + ny * half[1] + nz * half[2]
            spec = 0.35 * np.clip(ndh, 0.0, 1.0) ** 60 if p.specular else np.zeros_like(nz)
            if p.backlit:
                spec = np.zeros_like(nz)
        col = colour * shade + (255.0 * spec)[..., None]
        patch = img[y0:y1, x0:x1]
        patch[:] = patch * (1.0 - cov[..., None]) + col * cov[..., None]
        visible_full = (
            (cu - rr >= -0.5)
            and (cv - rr >= -0.5)
            and (cu + rr <= w - 0.5)
            and (cv + rr <= h - 0.5)
        )
        truth.append(SyntheticBall(u=cu, v=cv, radius_px=rr, shadowed=sh, partial=not visible_full))
    return truth


def _draw_distractors(
    img: NDArray[np.float32], layout: _Layout, p: SyntheticParams, shadow: NDArray[np.float32]
) -> list[tuple[float, float, str]]:
    """Same-coloured non-round shapes (cycling elongated, square, irregular): (u, v, kind)."""
    rng = layout.rng
    h, w = p.height_px, p.width_px
    colour = np.asarray(p.colour_rgb, np.float32)
    r_lo, r_hi = p.radius_px
    kinds = ("elongated", "square", "irregular")
    distractors: list[tuple[float, float, str]] = []
    for k in range(p.n_distractors):
        kind = kinds[k % 3]
        size = float(rng.uniform(r_lo, r_hi))
        spot = layout.place(2.2 * size, 2.0 * size + 6, 2.5 * size + 4)
        if spot is None:
            continue
        cu, cv = spot
        a = rng.uniform(0, math.pi)
        pts: Any
        if kind == "elongated":
            poly = cv2.ellipse2Poly(
                (0, 0), (int(size * 2.0 * 8), int(size * 0.6 * 8)), int(math.degrees(a)), 0, 360, 5
            )
            pts = poly.astype(float) / 8.0
        elif kind == "square":
            hs = size * 0.9
            base = np.array([[-hs, -hs], [hs, -hs], [hs, hs], [-hs, hs]])
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            pts = base @ rot.T
        else:
            n_v = 9
            ang = np.linspace(0, 2 * math.pi, n_v, endpoint=False) + a
            rad = size * rng.uniform(0.45, 1.3, n_v)
            pts = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
        pts = pts + np.array([cu, cv])
        mask = np.zeros((h, w), np.uint8)
        x0, y0 = max(0, int(pts[:, 0].min()) - 2), max(0, int(pts[:, 1].min()) - 2)
        x1, y1 = min(w, int(pts[:, 0].max()) + 3), min(h, int(pts[:, 1].max()) + 3)
        sub = mask[y0:y1, x0:x1]
        cv2.fillPoly(
            sub, [np.round((pts - [x0, y0]) * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4
        )
        cov = sub.astype(np.float32)[..., None] / 255.0
        bright = float(rng.uniform(0.7, 1.05)) * float(
            shadow[int(np.clip(cv, 0, h - 1)), int(np.clip(cu, 0, w - 1))]
        )
        patch = img[y0:y1, x0:x1]
        patch[:] = patch * (1.0 - cov) + colour * bright * cov
        distractors.append((cu, cv, kind))
    return distractors


def _draw_specks(
    img: NDArray[np.float32], layout: _Layout, p: SyntheticParams
) -> list[tuple[float, float, str]]:
    """Marker-coloured discs below the size limit: (u, v, "speck")."""
    rng = layout.rng
    h, w = p.height_px, p.width_px
    colour = np.asarray(p.colour_rgb, np.float32)
    specks: list[tuple[float, float, str]] = []
    for _ in range(p.n_specks):
        rr = float(rng.uniform(*p.speck_radius_px))
        spot = layout.place(rr, 4.0, rr + 2)
        if spot is None:
            continue
        cu, cv = spot
        x0, x1 = max(0, int(cu - rr - 2)), min(w, int(cu + rr + 3))
        y0, y1 = max(0, int(cv - rr - 2)), min(h, int(cv + rr + 3))
        xs = np.arange(x0, x1, dtype=float)[None, :]
        ys = np.arange(y0, y1, dtype=float)[:, None]
        cov = _coverage_disc(xs, ys, cu, cv, rr)[..., None]
        patch = img[y0:y1, x0:x1]
        patch[:] = patch * (1.0 - cov) + colour * 0.9 * cov
        specks.append((cu, cv, "speck"))
    return specks


def _optics_and_sensor(
    img: NDArray[np.float32], rng: np.random.Generator, p: SyntheticParams
) -> NDArray[np.uint8]:
    """Backlight veil and flare, blur, sensor noise, 8 bits and JPEG."""
    h, w = p.height_px, p.width_px
    if p.backlit:
        gy = np.linspace(1.0, 0.0, h, dtype=np.float32)[:, None, None]
        veil = 0.12 * gy
        img = img * (1.0 - veil) + np.array([255, 235, 205], np.float32) * veil
        fu, fv = rng.uniform(0.2, 0.8) * w, rng.uniform(0.05, 0.3) * h
        rad_glow = 0.12 * min(w, h)
        yy, xx = np.ogrid[0:h, 0:w]
        glow = np.exp(-((xx - fu) ** 2 + (yy - fv) ** 2) / (2 * rad_glow * rad_glow)).astype(
            np.float32
        )
        img = img + (0.35 * glow)[..., None] * np.array([255, 190, 120], np.float32)
    if p.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), p.blur_sigma_px)
    if p.noise_sigma > 0:
        img = img + rng.normal(0.0, p.noise_sigma, size=img.shape).astype(np.float32)
    out: Any = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if p.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 RGB
            raise RuntimeError("JPEG encoding failed")
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
    return out  # type: ignore[no-any-return]

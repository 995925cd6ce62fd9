"""The reference photo's ground against the marker's colour test: a gate that shuts it out.

The calibration's colour test (hue window and saturation floor, :mod:`.colour`) is derived from
the ball's pixels alone. Where the ground has the ball's hue (yellow balls on grass in 10 deg
sun: dry patches 0-10 HSV_FULL units from the ball's hue at saturation 90-165, the grass 12-24
units off at up to ~200, the ball ~205-230), that test lets the ground in and the ground merges
with the balls. The photo's other pixels show that
ground: here a gate is chosen from them that keeps the ball's pixels with margin and lets as
little ground through as the ball allows, and the ground's share that still passes is measured.
The other balls in the photo are left out of the ground (round regions of the ball's colour).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markers.ball_colour import BALL_COLOURS, choose_ball_colour
from orbitscan.core.markers.colour import MarkerCalibration, hsv_full
from orbitscan.core.markers.params import check_range


@dataclass(frozen=True, kw_only=True, slots=True)
class GroundTuning:
    """Design constants of :func:`ground_gate` (chosen on the low-sun yellow scenes of
    benchmarks/scenes/lowsun and checked to leave the other marker scenes' gates alone)."""

    # The tightest gate the ball allows: its pixels' hue quantiles 1 % and 99 % widened by
    # hue_margin (HSV_FULL units: in flight the balls read up to ~4 units off the reference
    # photo's), and a saturation floor of saturation_rel times their 5 % quantile (in flight
    # their 1 % quantile fell to 0.88 of the reference's).
    hue_quantile: float = 0.01
    hue_margin: float = 4.0
    saturation_rel: float = 0.75
    # The gate is narrowed only when the default one lets through leak_trigger more of the
    # ground than the tightest one (a share of the ground's pixels; the calm yellow scenes'
    # 0.2-0.8 % cost them no ball and no false one, 10 deg sun's 2-10 % merged the grass with
    # the balls), and then until it lets through at most leak_max more than the tightest.
    leak_trigger: float = 0.01
    leak_max: float = 0.002
    saturation_step: float = 5.0  # saturation floors tried, 0..255
    ring_rel: float = 0.5  # the ball region grown by this times its radius is not ground
    other_ball_min_px: int = 12  # other balls: round regions of the tightest gate this large
    other_ball_roundness: float = 0.5  # ... filling this share of their enclosing circle
    max_side_px: int = 1200  # the photo is measured subsampled to about this on its long side

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("hue_quantile", 0.0, 0.5),
            ("hue_margin", 0.0, 64.0),
            ("saturation_rel", 0.0, 1.0),
            ("leak_trigger", 0.0, 1.0),
            ("leak_max", 0.0, 1.0),
            ("saturation_step", 1.0, 255.0),
            ("ring_rel", 0.0, 10.0),
            ("other_ball_min_px", 1, 1e9),
            ("other_ball_roundness", 0.0, 1.0),
            ("max_side_px", 16, 100000),
        ):
            check_range(name, getattr(self, name), lo, hi)


@dataclass(frozen=True, kw_only=True, slots=True)
class Gate:
    """A colour test: hue deviations ``lo``..``hi`` (HSV_FULL units, in the mask's hue space)
    from the calibration's centre hue, and a saturation floor (0..255)."""

    lo: float
    hi: float
    saturation_min: float


@dataclass(frozen=True, kw_only=True, slots=True)
class GroundFit:
    """The gate chosen against a photo's ground, and how that ground reads against the ball.

    ``n_ground_px``: ground pixels measured (of the subsampled photo; 0: none). ``leak``: the
    share of them the gate passes; ``leak_default``: the share the ball-only gate passed.
    ``margin_deg``: ``orbitscan plan markers --ground``'s margin of the ball's colour (the hue
    distance of the nearest saturated ground, deg); ``best_colour``/``best_margin_deg``: the
    buyable colour farthest from this ground and its margin.
    """

    gate: Gate
    n_ground_px: int
    leak: float
    leak_default: float
    margin_deg: float
    best_colour: str
    best_margin_deg: float


def ground_advice(calibration: MarkerCalibration, leak_max: float | None = None) -> str:
    """One sentence on how the reference photo's ground reads against the ball's colour test,
    or "" when the ground keeps well clear of it (or was not measured, an older file).

    ``leak_max``: the share of the ground the test may pass before the ground counts as not shut
    out (default :attr:`GroundTuning.leak_trigger`, beyond which the calibration narrows the
    test; a share still above it is ground the ball's colour cannot be told from). Starts with
    "warning:" then, with "note:" when saturated ground comes within the test's hue window.
    """
    c = calibration
    limit = GroundTuning().leak_trigger if leak_max is None else leak_max
    if c.n_ground_px <= 0:
        return ""
    window_deg = (abs(c.hue_offset) + c.hue_tol) * 360.0 / 256.0
    other = (
        f"; a colour farther from this ground: {c.best_colour} "
        f"(margin {c.best_colour_margin_deg:.0f} deg, `orbitscan plan markers --ground`)"
        if c.best_colour and c.best_colour_margin_deg > c.ground_margin_deg + 10.0
        else ""
    )
    share = f"{100.0 * c.ground_leak:.2f} % of the reference photo's ground passes"
    near = f"the saturated ground comes within {c.ground_margin_deg:.0f} deg of the ball's hue"
    if c.ground_leak > limit:
        return (
            f"warning: the ground cannot be shut out of the ball's colour test: {share} it "
            f"({near}); expect false balls and lost markers{other}"
        )
    if c.ground_margin_deg < window_deg:
        return f"note: {near}; {share} the ball's colour test{other}"
    return ""


def filled(region_mask: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The region with its holes filled (a highlight inside a ball is not outside it)."""
    outline, _ = cv2.findContours(region_mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = np.zeros_like(region_mask)
    cv2.drawContours(out, outline, -1, 1, -1)
    return out


def roundness(region_mask: NDArray[np.uint8]) -> float:
    """The region's area (holes filled) over its enclosing circle's: 1 a disc."""
    full = filled(region_mask)
    pts = cv2.findNonZero(full)
    if pts is None:
        return 0.0
    _c, r = cv2.minEnclosingCircle(pts)
    return float(full.sum()) / max(math.pi * (r + 0.5) ** 2, 1.0)


def ground_gate(
    rgb8: NDArray[Any],
    ball_mask: NDArray[Any],
    ball_rgb: NDArray[Any],
    *,
    centre_hue: float,
    swap: bool,
    default: Gate,
    value_min: float,
    mean_rgb: tuple[float, float, float],
    tuning: GroundTuning | None = None,
) -> GroundFit:
    """The gate that keeps the ball's pixels and lets the least of the photo's ground through.

    Parameters
    ----------
    rgb8 : (H, W, 3) uint8 RGB reference photo (subsampled to ``max_side_px`` by the caller).
    ball_mask : (H, W) nonzero on the reference ball's region (not ground).
    ball_rgb : (N, 3) RGB pixels of the ball (its eroded region).
    centre_hue : the calibration's hue in the mask's hue space (HSV_FULL units; R/B swapped
        with ``swap``, as :func:`.colour.hsv_full`).
    default : the gate from the ball's pixels alone; every side of the result is at most as
        loose as it, and it is returned unchanged when the ground leaves it little to shut out.
    value_min : the test's value floor (darker pixels never pass).
    mean_rgb : the ball's mean colour, for the colour advice.
    """
    t = tuning if tuning is not None else GroundTuning()
    ball_hsv = hsv_full(np.clip(ball_rgb, 0, 255).astype(np.uint8).reshape(-1, 1, 3), swap)
    ball_hsv = ball_hsv.reshape(-1, 3)
    dh_ball = _deviation(ball_hsv[:, 0], centre_hue)
    tight = Gate(
        lo=max(default.lo, float(np.quantile(dh_ball, t.hue_quantile)) - t.hue_margin),
        hi=min(default.hi, float(np.quantile(dh_ball, 1.0 - t.hue_quantile)) + t.hue_margin),
        saturation_min=max(
            default.saturation_min, t.saturation_rel * float(np.quantile(ball_hsv[:, 1], 0.05))
        ),
    )
    ground = _ground_pixels(rgb8, ball_mask, centre_hue, swap, tight, value_min, t)
    hsv = hsv_full(ground.reshape(-1, 1, 3), swap).reshape(-1, 3) if len(ground) else None
    if hsv is None:
        return GroundFit(
            gate=default,
            n_ground_px=0,
            leak=0.0,
            leak_default=0.0,
            margin_deg=180.0,
            best_colour="",
            best_margin_deg=180.0,
        )
    keep = hsv[:, 2] >= value_min
    leak = _leak_table(_deviation(hsv[keep, 0], centre_hue), hsv[keep, 1], len(hsv))
    leak_default, leak_tight = leak(default), leak(tight)
    gate = default
    if leak_default > leak_tight + t.leak_trigger:
        gate = _widest_gate(default, tight, leak, leak_tight + t.leak_max, t.saturation_step)
    advice = choose_ball_colour(
        ground.reshape(1, -1, 3),
        {"ball": tuple(round(c) for c in mean_rgb), **BALL_COLOURS},  # type: ignore[dict-item]
    )
    own = next(s for s in advice.scores if s.name == "ball")
    best = next(s for s in advice.scores if s.name != "ball")
    return GroundFit(
        gate=gate,
        n_ground_px=len(hsv),
        leak=leak(gate),
        leak_default=leak_default,
        margin_deg=own.margin_deg,
        best_colour=best.name,
        best_margin_deg=best.margin_deg,
    )


def _deviation(hue: NDArray[Any], centre: float) -> NDArray[np.float64]:
    """Hue minus centre, wrapped to -128..128 HSV_FULL units."""
    out: NDArray[np.float64] = (np.asarray(hue, np.float64) - centre + 128.0) % 256.0 - 128.0
    return out


def _ground_pixels(
    rgb8: NDArray[Any],
    ball_mask: NDArray[Any],
    centre_hue: float,
    swap: bool,
    tight: Gate,
    value_min: float,
    t: GroundTuning,
) -> NDArray[np.uint8]:
    """(N, 3) RGB pixels of the photo that are neither the ball with a ring around
    it nor another ball (a round region passing the ``tight`` gate)."""
    sub = np.ascontiguousarray(rgb8[..., :3])
    ball = (np.asarray(ball_mask) > 0).astype(np.uint8)
    area = float(filled(ball).sum()) if ball.any() else 0.0
    ring = max(1, round(t.ring_rel * math.sqrt(area / math.pi)))
    not_ground = cv2.dilate(ball, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring + 1,) * 2))
    hsv = hsv_full(sub, swap)
    dh = _deviation(hsv[..., 0], centre_hue)
    strict = (
        (dh >= tight.lo)
        & (dh <= tight.hi)
        & (hsv[..., 1] >= tight.saturation_min)
        & (hsv[..., 2] >= value_min)
        & (not_ground == 0)
    ).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(strict, connectivity=8)
    others = np.zeros(n, bool)
    for i in range(1, n):
        x, y, bw, bh, a = (int(s) for s in stats[i])
        if a < t.other_ball_min_px:
            continue
        crop = (labels[y : y + bh, x : x + bw] == i).astype(np.uint8)
        others[i] = _disc_share(crop, x, y, labels.shape) >= t.other_ball_roundness
    keep = not_ground == 0
    if others.any():
        keep &= cv2.dilate(others[labels].astype(np.uint8), np.ones((5, 5), np.uint8)) == 0
    out: NDArray[np.uint8] = sub[keep]
    return out


def _disc_share(crop: NDArray[np.uint8], x: int, y: int, shape: tuple[int, ...]) -> float:
    """A region's :func:`roundness`; for one cut by the photo's border, its area over the part
    inside the photo of the circle around its pixels off the border (a ball cut by the frame)."""
    h, w = shape[:2]
    if x > 0 and y > 0 and x + crop.shape[1] < w and y + crop.shape[0] < h:
        return roundness(crop)
    full = filled(crop)
    ys, xs = np.nonzero(full)
    xs, ys = xs + x, ys + y
    off = (xs > 0) & (ys > 0) & (xs < w - 1) & (ys < h - 1)
    if off.sum() < 5:
        return 0.0
    pts = np.stack([xs[off], ys[off]], axis=1).astype(np.float32)
    (cx, cy), r = cv2.minEnclosingCircle(pts)
    disc = np.zeros((h, w), np.uint8)
    cv2.circle(disc, (round(cx), round(cy)), round(r + 0.5), 1, -1)
    return float(full.sum()) / max(float(disc.sum()), 1.0)


def _leak_table(dh: NDArray[np.float64], sat: NDArray[Any], n_all: int) -> Callable[[Gate], float]:
    """The share of ``n_all`` ground pixels (hue deviations ``dh``, saturations ``sat``: those
    bright enough) that a gate passes, read from a summed table of integer hue x saturation."""
    hist, _, _ = np.histogram2d(
        np.rint(dh), np.asarray(sat, np.float64), bins=[np.arange(-128.5, 129.0), np.arange(257)]
    )
    at_least = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1]  # [d, s]: saturation >= s
    prefix = np.vstack([np.zeros((1, 256)), np.cumsum(at_least, axis=0)])

    def leak(g: Gate) -> float:
        i0 = min(max(math.ceil(g.lo) + 128, 0), 257)
        i1 = min(max(math.floor(g.hi) + 129, 0), 257)
        j = min(max(math.ceil(g.saturation_min), 0), 255)
        return float(prefix[i1, j] - prefix[i0, j]) / max(n_all, 1) if i1 > i0 else 0.0

    return leak


def _widest_gate(
    default: Gate, tight: Gate, leak: Callable[[Gate], float], leak_max: float, sat_step: float
) -> Gate:
    """Of the gates between ``tight`` and ``default`` (each side stepped in from the default's in
    whole hue units or ``sat_step`` of saturation, or at the tight one) that pass at most ``leak_max`` of the ground, the one whose narrowest margin
    (each side's share of the way from tight to default) is widest, then the widest in sum;
    ``tight`` when none does."""
    spans = (
        tight.lo - default.lo,
        default.hi - tight.hi,
        tight.saturation_min - default.saturation_min,
    )
    best, best_key = tight, (-1.0, -1.0)
    for lo in (*np.arange(default.lo, tight.lo, 1.0), tight.lo):
        for hi in (*np.arange(default.hi, tight.hi, -1.0), tight.hi):
            for s in (
                *np.arange(default.saturation_min, tight.saturation_min, sat_step),
                tight.saturation_min,
            ):
                g = Gate(lo=float(lo), hi=float(hi), saturation_min=float(s))
                if leak(g) > leak_max:
                    continue
                shares = (
                    (tight.lo - g.lo) / spans[0] if spans[0] > 0 else 1.0,
                    (g.hi - tight.hi) / spans[1] if spans[1] > 0 else 1.0,
                    (tight.saturation_min - g.saturation_min) / spans[2] if spans[2] > 0 else 1.0,
                )
                key = (min(shares), sum(shares))
                if key > best_key:
                    best, best_key = g, key
    return best

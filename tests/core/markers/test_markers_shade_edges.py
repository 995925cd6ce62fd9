"""Balls of the heldout13 and heldout13b distractor frames (1920x1080) the detector missed
before session 14's D16, and its duplicates.

- Shaded balls on or beside sunlit ground (heldout13 seeds 1114, yellow and orange, and 1126,
  yellow): their plain chroma is about the ground's, so it has no step at the rim; the second
  look's edges on the chroma per unit brightness find it.
- A shaded ball whose ground ring is half in a shadow, half sunlit (heldout13b seed 1201,
  yellow): the ring's pooled scatter (two grounds) read it as faint; by sector it is not.
- Flat-lit shapes with corners or a lobe the edge tests let through (heldout13b seeds 1210, a
  yellow square beside its cast shadow, and 1224, a magenta blob at the border): a sphere is
  shaded, they are not.
- Two detections of one ball nearer than its radius are one, the better scored.
"""

from __future__ import annotations

import math

import pytest

from orbitscan.core.markers import (
    Marker,
    MarkerCalibration,
    calibrate_markers,
    detect_markers,
    params_for_image,
)
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.core.markers.refine import dedupe
from orbitscan.sim.distractors import DistractorParams, make_distractor_frame
from orbitscan.sim.synthetic import MARKER_COLOURS, make_reference_frame

W, H, RR = 1920, 1080, (7.0, 15.0)  # the benchmark's 1920x1080 distractor frames


def _calibration(colour: tuple[int, int, int]) -> MarkerCalibration:
    """The benchmark's calibration: a reference photo of one ball at the frames' scale."""
    r_ref = math.sqrt(RR[0] * RR[1])
    ref = make_reference_frame(W, H, colour, r_ref)
    return calibrate_markers(ref.image, point=(ref.balls[0].u, ref.balls[0].v))


@pytest.mark.parametrize(
    ("colour", "seed", "ball_at"),
    [
        ("yellow", 1114, (1797.4, 306.1)),
        ("orange", 1114, (1797.4, 306.1)),
        ("yellow", 1126, (1615.7, 362.3)),
        ("yellow", 1201, (1426.3, 730.6)),
    ],
)
def test_shaded_balls_found(colour: str, seed: int, ball_at: tuple[float, float]) -> None:
    rgb = MARKER_COLOURS[colour]
    cal = _calibration(rgb)
    frame = make_distractor_frame(
        DistractorParams(width_px=W, height_px=H, colour_rgb=rgb, radius_px=RR), seed=seed
    )
    b = min(frame.balls, key=lambda c: math.hypot(c.u - ball_at[0], c.v - ball_at[1]))
    assert b.shadowed
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, W))
    near = [m for m in markers if math.hypot(m.u - b.u, m.v - b.v) < max(3.0, 0.3 * b.radius_px)]
    assert len(near) == 1, [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in markers]
    assert math.hypot(near[0].u - b.u, near[0].v - b.v) < 1.0
    assert abs(near[0].radius_px - b.radius_px) < 1.0
    # every detection is a ball of the frame, and no ball is found twice
    for m in markers:
        assert any(math.hypot(m.u - c.u, m.v - c.v) < 0.3 * c.radius_px for c in frame.balls), m
    assert len(markers) == len({(round(m.u), round(m.v)) for m in markers})


@pytest.mark.parametrize(
    ("colour", "seed", "shape_at"),
    [("yellow", 1210, (1804.9, 288.2)), ("magenta", 1224, (1902.8, 85.8))],
)
def test_flat_shapes_not_taken_for_balls(
    colour: str, seed: int, shape_at: tuple[float, float]
) -> None:
    rgb = MARKER_COLOURS[colour]
    cal = _calibration(rgb)
    frame = make_distractor_frame(
        DistractorParams(width_px=W, height_px=H, colour_rgb=rgb, radius_px=RR), seed=seed
    )
    # the shape is there, and no ball lies by it
    assert any(math.hypot(d[0] - shape_at[0], d[1] - shape_at[1]) < 1.0 for d in frame.distractors)
    assert all(math.hypot(b.u - shape_at[0], b.v - shape_at[1]) > 30.0 for b in frame.balls)
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, W))
    assert all(math.hypot(m.u - shape_at[0], m.v - shape_at[1]) > 10.0 for m in markers)
    # and every ball of the frame is still found
    for b in frame.balls:
        assert any(math.hypot(m.u - b.u, m.v - b.v) < max(3.0, 0.3 * b.radius_px) for m in markers)


def _marker(u: float, v: float, r: float, score: float) -> Marker:
    return Marker(u=u, v=v, radius_px=r, area_px=math.pi * r * r, circularity=0.9, score=score)


def test_dedupe_keeps_the_better_of_one_ball_found_twice() -> None:
    rel = DetectorTuning().dedupe_rel
    # a gust-blurred ball of r 6 found twice, 4 px apart: one detection, the better scored
    out = dedupe([_marker(100.0, 100.0, 6.0, 0.6), _marker(104.0, 100.0, 5.5, 0.8)], rel)
    assert [(m.u, m.score) for m in out] == [(104.0, 0.8)]
    # two touching balls (centres r1 + r2 apart) stay two
    out = dedupe([_marker(100.0, 100.0, 6.0, 0.6), _marker(111.5, 100.0, 5.5, 0.8)], rel)
    assert len(out) == 2

"""Balls of the heldout13 distractor frames (seeds 1100-, 4000x3000, yellow) the detector missed
before session 13's D15: a sunlit ball whose rays stop 10-15 px inside on its shaded side beside
its cast shadow (seed 1100, r 30: pass-1 circularity 0.88-0.89 of its floor, under the old
rescue gate of 0.9) and a shaded ball whose pass-2 rms is 1.256 times its ceiling (seed 1101,
r 18, over the old rescue ceiling of 1.25), both with coverage discs."""

from __future__ import annotations

import math

import pytest

from orbitscan.core.markers import calibrate_markers, detect_markers, params_for_image
from orbitscan.sim.distractors import DistractorParams, make_distractor_frame
from orbitscan.sim.synthetic import MARKER_COLOURS, make_reference_frame

W, H, RR = 4000, 3000, (12.0, 30.0)  # the benchmark's 4000x3000 distractor frames


@pytest.mark.parametrize(("seed", "ball"), [(1100, 3), (1101, 0)])
def test_heldout13_balls_by_their_shadow_found(seed: int, ball: int) -> None:
    colour = MARKER_COLOURS["yellow"]
    r_ref = math.sqrt(RR[0] * RR[1])
    ref = make_reference_frame(W, H, colour, r_ref)
    cal = calibrate_markers(ref.image, point=(ref.balls[0].u, ref.balls[0].v))
    frame = make_distractor_frame(
        DistractorParams(width_px=W, height_px=H, colour_rgb=colour, radius_px=RR), seed=seed
    )
    b = frame.balls[ball]
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, W))
    near = [m for m in markers if math.hypot(m.u - b.u, m.v - b.v) < 3.0]
    assert len(near) == 1, [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in markers]
    assert abs(near[0].radius_px - b.radius_px) < 1.5
    # every detection is a ball of the frame
    for m in markers:
        assert any(math.hypot(m.u - c.u, m.v - c.v) < 0.3 * c.radius_px for c in frame.balls), m

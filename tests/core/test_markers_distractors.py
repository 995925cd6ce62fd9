"""The detector against marker-coloured distractors (capsules, squares, blobs, specks; in sun and
shade), sized from the calibration the way `orbitscan detect` does; and the calibration's
reference ball radius."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.markers import (
    MarkerCalibration,
    ReferenceSizing,
    calibrate_markers,
    detect_markers,
    params_for_image,
)
from orbitscan.io.calibration import load_calibration, save_calibration
from orbitscan.sim.distractors import DistractorParams, make_distractor_frame
from orbitscan.sim.synthetic import MARKER_COLOURS, SyntheticParams, make_synthetic_frame


def _reference(colour, width, height, r):  # type: ignore[no-untyped-def]
    """One ball of radius r in a photo of the frames' size (the reference taken from the flight's
    distance, as the README asks)."""
    ref = make_synthetic_frame(
        SyntheticParams(width_px=width, height_px=height, colour_rgb=colour, n_balls=1,
                        n_shadowed=0, radius_px=(r, r), n_distractors=0, n_specks=0),
        seed=999,
    )  # fmt: skip
    return calibrate_markers(ref.image, point=(ref.balls[0].u, ref.balls[0].v))


def _score(frame, markers):  # type: ignore[no-untyped-def]
    used, errors = set(), []
    for b in frame.balls:
        d = [math.hypot(m.u - b.u, m.v - b.v) for m in markers]
        if d and min(d) < max(3.0, 0.3 * b.radius_px):
            used.add(int(np.argmin(d)))
            errors.append(min(d))
    return errors, [m for i, m in enumerate(markers) if i not in used]


# 960x540 keeps the test fast; the benchmark runs 1920x1080 and 4000x3000 (many seeds).
@pytest.mark.parametrize("colour", sorted(MARKER_COLOURS))
@pytest.mark.parametrize("seed", [11, 12])
def test_distractors_rejected_balls_kept(colour: str, seed: int) -> None:
    rr = (9.0, 18.0)
    cal = _reference(MARKER_COLOURS[colour], 960, 540, math.sqrt(rr[0] * rr[1]))
    frame = make_distractor_frame(
        DistractorParams(width_px=960, height_px=540, colour_rgb=MARKER_COLOURS[colour],
                         radius_px=rr, n_balls=5, n_capsules=4, n_squares=0, n_blobs=2),
        seed=seed,
    )  # fmt: skip
    kinds = {k for _u, _v, k in frame.distractors}
    assert {"capsule", "speck", "blob"} <= kinds
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, 960))
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)  # a shaded magenta ball: rescued
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]
    assert max(errors) < 0.8


def test_capsule_end_is_not_a_ball() -> None:
    """A lone capsule whose round ends are ball-sized: no marker at either end."""
    import cv2

    img = np.full((240, 320, 3), (90, 110, 70), np.uint8)
    cv2.circle(img, (60, 120), 14, (205, 32, 28), -1, cv2.LINE_AA)  # the ball
    cv2.line(img, (150, 120), (230, 150), (205, 32, 28), 28, cv2.LINE_AA)  # round caps, r = 14
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    cal = MarkerCalibration(mean_rgb=(205.0, 32.0, 28.0), std_rgb=(4.0, 4.0, 4.0), hue_full=1.0)
    found = detect_markers(img, cal, params=params_for_image(cal, 320, min_radius_px=6.0))
    assert [(round(m.u), round(m.v)) for m in found] == [(60, 120)]


def test_calibration_records_the_ball_radius(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cal = _reference(MARKER_COLOURS["blue"], 640, 480, 20.0)
    assert cal.ball_radius_px == pytest.approx(20.0, abs=1.0)
    assert (cal.image_width_px, cal.image_height_px) == (640, 480)
    save_calibration(cal, tmp_path / "c.toml")
    back = load_calibration(tmp_path / "c.toml")
    assert back.ball_radius_px == cal.ball_radius_px and back.image_width_px == 640
    # the limits follow the reference, scaled to the frame's width
    p = params_for_image(cal, 1280)
    r = cal.ball_radius_px * 2
    assert p.min_radius_px == pytest.approx(0.5 * r) and p.max_radius_px == pytest.approx(2 * r)
    # an older calibration (no radius) keeps the fixed defaults; flags override
    old = MarkerCalibration(mean_rgb=(30.0, 70.0, 210.0), std_rgb=(1.0, 1.0, 1.0))
    assert params_for_image(old, 1280).min_radius_px == 4.0
    assert params_for_image(cal, 1280, min_radius_px=7.0).min_radius_px == 7.0
    assert params_for_image(cal, 64).min_radius_px == ReferenceSizing().reliable_min_px
    with pytest.raises(ValueError, match="image size"):
        MarkerCalibration(mean_rgb=(30.0, 70.0, 210.0), std_rgb=(1.0, 1.0, 1.0), ball_radius_px=5)


def test_longest_circular_run_matches_a_plain_count() -> None:
    from orbitscan.core.markers.refine import _longest_circular_run

    rng = np.random.default_rng(0)
    for _ in range(300):
        k = int(rng.integers(1, 20))
        hits = rng.random((3, k)) < rng.random()
        want = [
            max(next((r for r in range(k) if not row[(s + r) % k]), k) for s in range(k))
            for row in hits
        ]
        assert _longest_circular_run(hits).tolist() == want


@pytest.mark.parametrize("colour", ["red", "yellow", "blue"])
def test_small_rounded_squares_are_not_balls(colour: str) -> None:
    """Squares of 9-11 px with corners rounded by up to 20 % (1920x1080, the size that passed
    the edge tests): only the balls are reported, their coverage has no 4th harmonic."""
    rr = (7.0, 15.0)
    cal = _reference(MARKER_COLOURS[colour], 1920, 1080, math.sqrt(rr[0] * rr[1]))
    frame = make_distractor_frame(
        DistractorParams(width_px=1920, height_px=1080, colour_rgb=MARKER_COLOURS[colour],
                         radius_px=(9.0, 11.0), n_balls=6, n_capsules=0, n_squares=8,
                         n_blobs=0, n_specks=0),
        seed=5,
    )  # fmt: skip
    assert sum(k == "square" for _u, _v, k in frame.distractors) >= 6
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, 1920))
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), colour
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]


def test_corner_harmonic_of_a_disc_and_a_square() -> None:
    import cv2

    from orbitscan.core.markers.params import DetectorTuning
    from orbitscan.core.markers.refine import _corner_harmonic
    from orbitscan.core.markers.view import as_view

    img = np.full((120, 240, 3), (90, 110, 70), np.uint8)
    cv2.circle(img, (60, 60), 10, (205, 32, 28), -1, cv2.LINE_AA)
    cv2.rectangle(img, (170, 50), (190, 70), (205, 32, 28), -1, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    cal = MarkerCalibration(mean_rgb=(205.0, 32.0, 28.0), std_rgb=(4.0, 4.0, 4.0), hue_full=1.0)
    a4 = _corner_harmonic(
        as_view(img, "rgb"), cal, DetectorTuning(),
        np.array([60.0, 180.0, 5.0]), np.array([60.0, 60.0, 60.0]), np.array([10.0, 11.0, 10.0]),
    )  # fmt: skip
    t = DetectorTuning()
    assert a4[0] < 0.5 * t.max_corner_a4 < 1.5 * t.max_corner_a4 < a4[1]  # a sharp square: 0.39
    assert a4[2] == 0.0  # cut by the border: left to the edge tests


def test_calibration_does_not_leak_into_a_ground_of_the_marker_hue() -> None:
    """A bright yellow ball touching dark olive ground (hue and saturation of the marker, value
    above 0.25 of the ball's highlight): the region is the ball, not the ball and the ground."""
    import cv2

    img = np.full((240, 400, 3), (60, 90, 40), np.uint8)  # grass
    cv2.rectangle(img, (100, 110), (390, 130), (100, 95, 30), -1)  # dry olive strip to the ball
    cv2.circle(img, (100, 120), 30, (254, 250, 46), -1, cv2.LINE_AA)
    cal = calibrate_markers(img, point=(100, 120))
    assert cal.ball_radius_px == pytest.approx(30.0, abs=1.5)
    assert cal.mean_rgb[0] > 240 and max(cal.std_rgb) < 15


@pytest.mark.parametrize(
    ("colour", "seed"),
    [("magenta", 0), ("orange", 100), ("yellow", 101), ("orange", 209), ("yellow", 214)],
)
def test_shaded_balls_and_balls_on_their_hue_are_found(colour: str, seed: int) -> None:
    """Frames whose balls the edge tests lost (1920x1080): a shaded ball against its own cast
    shadow, its edge rays on that side stopped at the shading's fall (circularity 0.76-0.84
    under floors 0.82-0.85, or the loose first-pass floor), rescued by its coverage's disc; a
    yellow ball merged with a yellowish ground into one region, split on its strong chroma.
    Every ball found, nothing else."""
    rr = (7.0, 15.0)
    cal = _reference(MARKER_COLOURS[colour], 1920, 1080, math.sqrt(rr[0] * rr[1]))
    frame = make_distractor_frame(
        DistractorParams(width_px=1920, height_px=1080, colour_rgb=MARKER_COLOURS[colour],
                         radius_px=rr),
        seed=seed,
    )  # fmt: skip
    markers = detect_markers(frame.image, cal, params=params_for_image(cal, 1920))
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]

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
from orbitscan.core.markers.coverage import concavity_depth, sector_floor
from orbitscan.core.markers.params import DetectorTuning
from orbitscan.io.calibration import load_calibration, save_calibration
from orbitscan.sim.distractors import DistractorParams, make_distractor_frame
from orbitscan.sim.synthetic import MARKER_COLOURS, make_reference_frame


def _reference(colour, width, height, r):  # type: ignore[no-untyped-def]
    """One ball of radius r in a photo of the frames' size (the reference taken from the flight's
    distance, as the README asks)."""
    ref = make_reference_frame(width, height, colour, r)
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
    from orbitscan.core.markers.shape_tests import longest_circular_run

    rng = np.random.default_rng(0)
    for _ in range(300):
        k = int(rng.integers(1, 20))
        hits = rng.random((3, k)) < rng.random()
        want = [
            max(next((r for r in range(k) if not row[(s + r) % k]), k) for s in range(k))
            for row in hits
        ]
        assert longest_circular_run(hits).tolist() == want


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


def test_coverage_shape_of_a_disc_a_square_and_ellipses() -> None:
    import cv2

    from orbitscan.core.markers.coverage import coverage_shape, perspective_a2
    from orbitscan.core.markers.params import DetectorTuning
    from orbitscan.core.markers.view import as_view

    img = np.full((480, 640, 3), (90, 110, 70), np.uint8)
    red = (205, 32, 28)
    cv2.circle(img, (320, 240), 10, red, -1, cv2.LINE_AA)
    cv2.rectangle(img, (170, 230), (190, 250), red, -1, cv2.LINE_AA)
    # two ellipses in the top left corner: stretched along the direction from the image centre
    # (as perspective stretches a sphere's image) and across it
    d = math.degrees(math.atan2(60 - 239.5, 70 - 319.5))
    cv2.ellipse(img, (70, 60), (11, 10), d, 0, 360, red, -1, cv2.LINE_AA)
    cv2.ellipse(img, (150, 60), (11, 10), d + 90, 0, 360, red, -1, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    cal = MarkerCalibration(mean_rgb=(205.0, 32.0, 28.0), std_rgb=(4.0, 4.0, 4.0), hue_full=1.0)
    t = DetectorTuning()
    shape = coverage_shape(
        as_view(img, "rgb"), cal, t,
        np.array([320.0, 180.0, 70.0, 150.0, 5.0]), np.array([240.0, 240.0, 60.0, 60.0, 240.0]),
        np.array([10.0, 11.0, 11.0, 11.0, 10.0]),
    )  # fmt: skip
    assert shape.a4[0] < 0.5 * t.max_corner_a4 < 1.5 * t.max_corner_a4 < shape.a4[1]  # 0.39
    assert shape.a4_near[0] < 0.5 * t.corner_near_max < 2 * t.corner_near_max < shape.a4_near[1]
    # an 11:10 ellipse reads a 2nd harmonic of ~0.1: along the perspective's stretch in that
    # corner it is allowed (up to 0.136 there), across it not
    assert perspective_a2(math.atan(math.hypot(250, 180) / (0.45 * 800)), 0.01) > 0.12
    assert shape.a2_extra[2] < 0.03 < 0.07 < shape.a2_extra[3]
    assert shape.a2_extra[0] < 0.05 and shape.noise[0] < 0.1
    assert shape.a4[4] == shape.a4_near[4] == 0.0  # cut by the border: left to the edge tests


def _detected_at_1920(colour_rgb, seed: int):  # type: ignore[no-untyped-def]
    """A 1920x1080 distractor frame of balls r 7-15 px and the default detector's markers on it,
    calibrated on a reference ball of the frame's geometric mean radius."""
    rr = (7.0, 15.0)
    cal = _reference(colour_rgb, 1920, 1080, math.sqrt(rr[0] * rr[1]))
    frame = make_distractor_frame(
        DistractorParams(width_px=1920, height_px=1080, colour_rgb=colour_rgb, radius_px=rr),
        seed=seed,
    )
    return frame, detect_markers(frame.image, cal, params=params_for_image(cal, 1920))


# Fresh distractor frames (seeds 200-215, 1920x1080) whose shapes passed every other test
# before the coverage's shape tests: rounded squares (yellow 205, magenta 215), a capsule end
# (orange 203), a lobed blob (blue 210), a speck on a yellowish ground (yellow 211), and a
# ball merged with such a ground (yellow 204, region too large for balls alone).
@pytest.mark.parametrize(
    ("colour", "seed"),
    [("yellow", 205), ("magenta", 215), ("orange", 203), ("blue", 210), ("yellow", 211),
     ("yellow", 204)],
)  # fmt: skip
def test_fresh_distractors_rejected_balls_kept(colour: str, seed: int) -> None:
    frame, markers = _detected_at_1920(MARKER_COLOURS[colour], seed)
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]


# Yellow balls on yellowish ground at 1920x1080 (fresh seeds, issue 14): the coarse region took
# in ground (313: pass 1 biased 8 px, pass 2 fitted again from its own circle; 320: a region
# piece wider than the largest ball hid the ball's strong-chroma piece); 317: a ball in a
# shadow with edges on 26 of 48 rays, rescued by its coverage. All missed before session 10;
# found within the benchmark's match (3 px) but not well centred: 2.7 and 1.7 px off (313, 317:
# the edge fit, the coverage moment refused), 0.3 px (320).
@pytest.mark.parametrize(
    ("seed", "u", "v"), [(313, 996.0, 74.2), (320, 1001.4, 930.8), (317, 619.2, 149.7)]
)
def test_yellow_balls_merged_with_yellowish_ground_are_found(seed: int, u: float, v: float) -> None:
    frame, markers = _detected_at_1920(MARKER_COLOURS["yellow"], seed)
    ball = min(frame.balls, key=lambda b: math.hypot(b.u - u, b.v - v))
    assert math.hypot(ball.u - u, ball.v - v) < 1.0
    d = min(math.hypot(m.u - ball.u, m.v - ball.v) for m in markers)
    assert d < 3.0, f"seed {seed}: nearest detection {d:.1f} px from the ball"


# Frames of the seeds nobody had tuned on before session 11 (600-631 at 1920x1080), each with a
# ball missed or a false ball before it: shaded yellow balls beside sunlit yellowish ground (601,
# 614: the strong-chroma part of the region had been taken on plain chroma, which the shadow
# brings down to the ground's), a yellow ball merged with such ground into a round region that
# was not split (624), an orange ball in a shadow 5 px from the border whose coverage window the
# border cut (607), and a blue square in a shadow patch whose rim was fitted as a circle around
# it (626, its coverage fills 0.49 of the disc). (Yellow 613, found with the calibration of
# b26b3a2, was missed again with the ground-fitted one: its region is now a disc, whose fit fails
# the edge's square test, 0.80 px against 0.70; rescued by its coverage since session 13, below.)
@pytest.mark.parametrize(
    ("colour", "seed"),
    [("yellow", 601), ("yellow", 614), ("yellow", 624), ("orange", 607), ("blue", 626)],
)  # fmt: skip
def test_shaded_balls_beside_sunlit_ground_found_thin_fits_dropped(colour: str, seed: int) -> None:
    frame, markers = _detected_at_1920(MARKER_COLOURS[colour], seed)
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]
    assert max(errors) < 2.0


# Frames of the seeds nobody had tuned on before session 12 (900-931 at 1920x1080; and 321 of
# 300-331), each with one false ball before it: flat yellow squares of r 7.5-7.9 in shadow
# patches (917, 923, 321: corners in both the edge and the coverage, within the noise of small
# balls each, and lit flat where a sphere is shaded), a circle fitted half over a blob and half
# over grass (910: 0.69 of its disc the marker's colour), and a blue capsule end whose other end
# had made it a "touching ball" (914: a rounded end is no ball to touch).
@pytest.mark.parametrize(
    ("colour", "seed"),
    [("yellow", 917), ("yellow", 923), ("yellow", 321), ("yellow", 910), ("blue", 914)],
)  # fmt: skip
def test_flat_squares_patchy_fits_and_capsule_ends_beside_ends_dropped(
    colour: str, seed: int
) -> None:
    frame, markers = _detected_at_1920(MARKER_COLOURS[colour], seed)
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]


def test_shading_range_tells_a_sphere_from_a_flat_disc() -> None:
    """A flat disc reads ~0, a sphere lit by the sun or by the sky alone (darker to its rim)
    far more; the disc colour share is 1 inside a disc of the marker's colour, ~half on a disc
    half over the ground."""
    from orbitscan.core.markers.params import DetectorTuning
    from orbitscan.core.markers.shape_tests import disc_colour_share, shading_range
    from orbitscan.core.markers.view import as_view

    rgb = np.array([220.0, 40.0, 30.0])
    yy, xx = np.mgrid[0:60, 0:200]
    img = np.full((60, 200, 3), (90.0, 110.0, 70.0))
    for cx, kind in ((30, "flat"), (100, "sun"), (170, "sky")):
        x, y = (xx - cx) / 12.0, (yy - 30) / 12.0
        inside = x * x + y * y <= 1.0
        nz = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, 1.0))
        shade = {"flat": np.ones_like(nz), "sun": 0.3 + 0.7 * np.clip(0.6 * x + 0.8 * nz, 0, 1),
                 "sky": 0.55 + 0.45 * nz}[kind]  # fmt: skip
        img[inside] = (rgb * shade[..., None])[inside]
    view = as_view(np.clip(np.rint(img), 0, 255).astype(np.uint8), "rgb")
    u, v, r = np.array([30.0, 100.0, 170.0]), np.full(3, 30.0), np.full(3, 12.0)
    flat, sun, sky = shading_range(view, u, v, r, 0.75)
    assert flat < 0.02 and sky > 0.12 and sun > 0.5
    cal = MarkerCalibration(mean_rgb=(220.0, 40.0, 30.0), std_rgb=(4.0, 4.0, 4.0), hue_full=4.0)
    t = DetectorTuning()
    share = disc_colour_share(view, cal, t, np.array([30.0, 30.0]), np.array([30.0, 42.0]), r[:2])
    assert share[0] == 1.0 and 0.3 < share[1] < 0.7


def test_coverage_median_is_numpys() -> None:
    from orbitscan.core.markers.coverage import _median

    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 50, 51):
        a = rng.normal(size=n)
        assert _median(a) == float(np.median(a))
    assert math.isnan(_median(np.empty(0)))


# Frames of the seeds nobody had tuned on before session 13, each with a false ball or a miss
# before it: notched or lobed blobs of the marker colour whose circle passed every other test
# (latest 1017 blue and magenta, new 928 yellow in a shadow patch, unseen 608 yellow: a
# sector of the circle's ring 0.07-0.33 of the median sector's coverage, balls >= 0.66), and
# a shaded yellow ball beside its cast shadow 47 px from the top (unseen 613: its edge's 4th
# harmonic 0.80 px against a ceiling of 0.70, rescued by its coverage, a disc).
@pytest.mark.parametrize(
    ("colour", "seed"),
    [("blue", 1017), ("magenta", 1017), ("yellow", 928), ("yellow", 608), ("yellow", 613)],
)  # fmt: skip
def test_notched_blobs_dropped_shaded_ball_by_its_shadow_found(colour: str, seed: int) -> None:
    frame, markers = _detected_at_1920(MARKER_COLOURS[colour], seed)
    errors, false = _score(frame, markers)
    assert len(errors) == len(frame.balls), (colour, seed)
    assert false == [], [(round(m.u), round(m.v), round(m.radius_px, 1)) for m in false]


def test_sector_floor_of_a_disc_and_a_notched_disc() -> None:
    yy, xx = np.mgrid[-20:21, -20:21].astype(float)
    disc = (np.hypot(xx, yy) <= 10.0).astype(float)
    notched = disc.copy()
    notched[(np.abs(np.arctan2(yy, xx) - 1.0) < 0.35) & (np.hypot(xx, yy) > 4.0)] = 0.0
    assert sector_floor(disc, xx, yy, 5.0, 9.0, 16) > 0.95
    assert sector_floor(notched, xx, yy, 5.0, 9.0, 16) < 0.3
    assert sector_floor(np.zeros_like(disc), xx, yy, 5.0, 9.0, 16) == 1.0  # nothing to judge


def test_concavity_depth_of_a_notched_disc_not_of_a_cut_one() -> None:
    yy, xx = np.mgrid[-20:21, -20:21].astype(float)
    disc = (np.hypot(xx, yy) <= 10.0).astype(float)
    notched = disc.copy()
    notched[(np.abs(np.arctan2(yy, xx) - 1.0) < 0.35) & (np.hypot(xx, yy) > 4.0)] = 0.0
    cut = disc * (xx > -5.0)  # a ball behind an object's straight edge: still convex
    t = DetectorTuning()
    assert concavity_depth(disc, 10.0, t) < 0.03
    assert concavity_depth(cut, 10.0, t) < 0.03
    assert concavity_depth(notched, 10.0, t) > 0.3
    assert concavity_depth(np.zeros_like(disc), 10.0, t) == 0.0

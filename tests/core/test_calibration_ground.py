"""The marker calibration against the reference photo's ground (core/markers/ground.py): a ground
of the ball's hue is shut out of the colour test, other colours keep the ball-only test."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from orbitscan.core.markers import CalibrationTuning, MarkerCalibration, calibrate_markers
from orbitscan.core.markers.calibration_table import calibration_from_table, calibration_to_table
from orbitscan.core.markers.colour import marker_mask
from orbitscan.core.markers.ground import GroundTuning, ground_advice

H, W = 480, 640
BALL_UV, BALL_R = (320.0, 250.0), 60.0
# the calibration as it was before it looked at the ground: the ball's pixels alone
BALL_ONLY = CalibrationTuning(
    min_roundness=0.5, grow_saturation_retry=(), ground=GroundTuning(leak_trigger=1.0)
)


def _hsv_image(hue: np.ndarray, sat: np.ndarray, val: np.ndarray) -> np.ndarray:
    hsv = np.stack([np.mod(hue, 256), sat, val], axis=-1)
    hsv = np.clip(np.rint(hsv), 0, 255).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB_FULL)


def _blobs(rng: np.random.Generator, share: float, scale: float) -> np.ndarray:
    """A boolean field of irregular patches covering about ``share`` of the photo."""
    noise = cv2.GaussianBlur(rng.normal(size=(H, W)), (0, 0), scale)
    return noise > np.quantile(noise, 1.0 - share)


def _grass(rng: np.random.Generator, hue: float = 60.0) -> tuple[np.ndarray, ...]:
    """Grass as the simulator's reads in low sun: hue 60 +- 4 (HSV_FULL, ~85 deg: 20 units from
    a yellow ball's), saturation 160 +- 20, value ~90."""
    return (
        hue + 4.0 * rng.standard_normal((H, W)),
        160.0 + 20.0 * rng.standard_normal((H, W)),
        90.0 + 15.0 * rng.standard_normal((H, W)),
    )


def _draw_ball(
    hue: np.ndarray,
    sat: np.ndarray,
    val: np.ndarray,
    rng: np.random.Generator,
    centre: tuple[float, float],
    r: float,
    ball_hue: float,
) -> np.ndarray:
    """A shaded ball (value falling from 250 to 140 across it, hue and saturation kept);
    returns its disc."""
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    disc = np.hypot(xx - centre[0], yy - centre[1]) <= r
    shade = np.clip((xx - centre[0]) / r, -1.0, 1.0)
    hue[disc] = ball_hue + 1.0 * rng.standard_normal(int(disc.sum()))
    sat[disc] = 215.0 + 4.0 * rng.standard_normal(int(disc.sum()))
    val[disc] = (195.0 - 55.0 * shade)[disc]
    return disc


def _yellow_on_dry_grass(seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A yellow ball (hue 40) on grass with dry patches 5 units from its hue, saturation ~120
    (10 % of the photo), as the simulator's yellow balls on grass in 10 deg sun. Returns the
    photo, the ball's disc and the dry patches."""
    rng = np.random.default_rng(seed)
    hue, sat, val = _grass(rng)
    dry = _blobs(rng, 0.10, 9.0)
    n = int(dry.sum())
    hue[dry] = 45.0 + 1.5 * rng.standard_normal(n)
    sat[dry] = 120.0 + 8.0 * rng.standard_normal(n)
    val[dry] = 110.0 + 10.0 * rng.standard_normal(n)
    disc = _draw_ball(hue, sat, val, rng, BALL_UV, BALL_R, 40.0)
    return _hsv_image(hue, sat, val), disc, dry & ~disc


def _core(disc: np.ndarray) -> np.ndarray:
    return cv2.erode(disc.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0


def test_a_ground_of_the_balls_hue_is_shut_out() -> None:
    photo, disc, dry = _yellow_on_dry_grass()
    before = calibrate_markers(photo, point=BALL_UV, tuning=BALL_ONLY)
    cal = calibrate_markers(photo, point=BALL_UV)
    passes = marker_mask(photo, cal) > 0
    # the ball-only test passes most of the dry grass: it merges with the balls
    assert (marker_mask(photo, before) > 0)[dry].mean() > 0.5
    assert passes[dry].mean() < 0.01
    assert passes[_core(disc)].mean() > 0.99
    # the saturation floor rose above the dry grass, the window's top end below the grass
    assert cal.saturation_min > before.saturation_min + 20.0
    assert cal.hue_centre + cal.hue_tol < before.hue_full + before.hue_tol
    assert cal.n_ground_px > 0 and cal.ground_leak <= GroundTuning().leak_max
    assert cal.ground_margin_deg < 20.0
    advice = ground_advice(cal)
    assert advice.startswith("note:") and cal.best_colour in advice


def _red_balls_on_grass(seed: int = 5) -> tuple[np.ndarray, list[np.ndarray]]:
    """A red ball on the same dry grass, with three more red balls in view (one cut by the
    photo's border): those are balls, not ground."""
    rng = np.random.default_rng(seed)
    hue, sat, val = _grass(rng)
    dry = _blobs(rng, 0.10, 9.0)
    hue[dry] = 45.0 + 1.5 * rng.standard_normal(int(dry.sum()))
    sat[dry] = 120.0 + 8.0 * rng.standard_normal(int(dry.sum()))
    discs = [
        _draw_ball(hue, sat, val, rng, centre, r, 254.0)
        for centre, r in ((BALL_UV, BALL_R), ((90.0, 80.0), 25.0), ((520.0, 70.0), 18.0))
    ]
    discs.append(_draw_ball(hue, sat, val, rng, (8.0, 300.0), 30.0, 254.0))
    return _hsv_image(hue, sat, val), discs


def test_a_red_ball_on_grass_keeps_the_ball_only_calibration() -> None:
    photo, discs = _red_balls_on_grass()
    before = calibrate_markers(photo, point=BALL_UV, tuning=BALL_ONLY)
    cal = calibrate_markers(photo, point=BALL_UV)
    assert cal.hue_tol == before.hue_tol
    assert cal.saturation_min == before.saturation_min
    assert cal.hue_offset == 0.0 and cal.hue_centre == before.hue_full
    assert cal.mean_rgb == before.mean_rgb
    # the ground was measured, and the other balls (one cut by the border) are not ground
    assert cal.n_ground_px > 0.5 * H * W
    assert cal.ground_leak < 1e-3
    assert cal.ground_margin_deg > 40.0
    assert ground_advice(cal) == ""
    passes = marker_mask(photo, cal) > 0
    for d in discs:
        assert passes[_core(d)].mean() > 0.99


def test_a_ground_of_the_balls_very_colour_cannot_be_shut_out() -> None:
    rng = np.random.default_rng(7)
    hue, sat, val = _grass(rng)
    stripes = (np.mgrid[0:H, 0:W][1] // 6) % 8 == 0  # long stripes of the ball's colour
    hue[stripes], sat[stripes] = 40.0, 215.0
    _draw_ball(hue, sat, val, rng, BALL_UV, BALL_R, 40.0)
    cal = calibrate_markers(_hsv_image(hue, sat, val), point=BALL_UV)
    assert cal.ground_leak > GroundTuning().leak_trigger
    advice = ground_advice(cal)
    assert advice.startswith("warning:") and "cannot be shut out" in advice


def test_a_ball_beside_ground_as_dark_and_of_its_hue_is_not_grown_into_it() -> None:
    # Lit from behind in low sun the ball reads as dark as the tan ground at its foot (hue 4
    # units off, saturation 120: above half the ball's 215); the region grew into the ground.
    rng = np.random.default_rng(11)
    hue, sat, val = _grass(rng)
    yy = np.mgrid[0:H, 0:W][0]
    tan = yy > BALL_UV[1] + 0.5 * BALL_R
    hue[tan], sat[tan], val[tan] = 44.0, 120.0, 150.0
    _draw_ball(hue, sat, val, rng, BALL_UV, BALL_R, 40.0)
    photo = _hsv_image(hue, sat, val)
    assert calibrate_markers(photo, point=BALL_UV, tuning=BALL_ONLY).ball_radius_px > 1.5 * BALL_R
    cal = calibrate_markers(photo, point=BALL_UV)
    assert cal.ball_radius_px == pytest.approx(BALL_R, rel=0.05)
    assert (marker_mask(photo, cal) > 0)[tan].mean() < 0.05


def test_the_mask_follows_the_hue_offset() -> None:
    def passes(cal: MarkerCalibration, hue: float) -> bool:
        rgb = _hsv_image(np.full((1, 1), hue), np.full((1, 1), 220.0), np.full((1, 1), 200.0))
        return bool(marker_mask(rgb, cal)[0, 0])

    base = MarkerCalibration(mean_rgb=(40.0, 60.0, 200.0), std_rgb=(1.0, 1.0, 1.0), hue_full=160.0)
    moved = dataclasses.replace(base, hue_tol=5.0, hue_offset=10.0)
    assert moved.hue_centre == 170.0
    assert passes(moved, 168.0) and not passes(moved, 160.0) and not passes(moved, 177.0)
    # a hue near the wrap is tested R/B-swapped, which mirrors hues: the offset still moves
    # the window the same way in plain hue
    yellow = MarkerCalibration(
        mean_rgb=(230.0, 200.0, 30.0), std_rgb=(1.0, 1.0, 1.0), hue_full=40.0, hue_tol=5.0
    )
    shifted = dataclasses.replace(yellow, hue_offset=-6.0)
    assert passes(yellow, 42.0) and not passes(shifted, 42.0)
    assert passes(shifted, 33.0) and not passes(yellow, 33.0)
    with pytest.raises(ValueError, match="hue_offset"):
        dataclasses.replace(yellow, hue_offset=90.0)


def test_the_ground_fields_round_trip_and_older_tables_load() -> None:
    photo, _disc, _dry = _yellow_on_dry_grass()
    cal = calibrate_markers(photo, point=BALL_UV)
    back = calibration_from_table(calibration_to_table(cal), "test")
    for name in ("hue_offset", "n_ground_px", "ground_leak", "best_colour", "hue_tol"):
        assert getattr(back, name) == getattr(cal, name)
    older = calibration_to_table(cal)
    for name in ("hue_offset", "n_ground_px", "ground_leak", "ground_margin_deg", "best_colour"):
        older.pop(name)
    old = calibration_from_table(older, "an older file")
    assert old.hue_offset == 0.0 and old.n_ground_px == 0 and ground_advice(old) == ""
    with pytest.raises(ValueError, match="ground_leak"):
        calibration_from_table({**calibration_to_table(cal), "ground_leak": 2.0}, "bad")


def test_ground_tuning_validation() -> None:
    with pytest.raises(ValueError, match="leak_max"):
        GroundTuning(leak_max=-0.1)
    with pytest.raises(ValueError, match="hue_margin"):
        GroundTuning(hue_margin=100.0)

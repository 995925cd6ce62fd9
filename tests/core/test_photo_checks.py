"""Photo checks, the coverage map and the mission's coverage round, on images and poses built
with known answers (degraded here: blurred, darkened, clipped)."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.coverage import coverage_map, next_missing, sector_of, sectors_covered
from orbitscan.core.frames import world_from_camera
from orbitscan.core.mission import Capture, MissionParams, initial_state, step
from orbitscan.core.mission.params import CoverageParams, FramingParams
from orbitscan.core.mission.shoot import (
    coverage_pending,
    level_params,
    photo_kept,
    photo_pitch,
    round_missing,
)
from orbitscan.core.photo_checks import (
    CheckHistory,
    PhotoCheckParams,
    image_sharpness,
    judge_photo,
    measure_photo,
    overlap_from_poses,
    predicted_blur_px,
    remember_good,
)

K = CameraIntrinsics.from_sensor(
    sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=320, height_px=240
)


def facade(seed: int, cell: int) -> np.ndarray:
    """A textured RGB image: random blocks of ``cell`` px (coarse or fine texture), smoothed a
    little like a rendered photo."""
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    small = rng.integers(40, 220, size=(h // cell + 1, w // cell + 1, 3)).astype(np.uint8)
    img = cv2.resize(small, (w // cell * cell + cell, h // cell * cell + cell),
                     interpolation=cv2.INTER_NEAREST)[:h, :w]  # fmt: skip
    return cv2.GaussianBlur(img, (3, 3), 0.6)


def motion_blur(img: np.ndarray, px: int) -> np.ndarray:
    kernel = np.zeros((1, px), np.float32)
    kernel[0, :] = 1.0 / px
    return cv2.filter2D(img, -1, kernel)


def figures(img: np.ndarray, **kw):
    args = dict(blur_px=0.3, markers=6, object_offset=0.0, overlap=0.85)
    args.update(kw)
    return measure_photo(img, **args)


def orbit_history(n: int = 5) -> CheckHistory:
    h = CheckHistory()
    for k in range(n):
        h = remember_good(h, figures(facade(k, 6)), None)
    return h


def test_a_blurred_photo_fails_against_its_neighbours_and_texture_does_not_fool_it():
    history = orbit_history()
    # the next view's texture differs (a new seed) but it is sharp: kept
    sharp = judge_photo(figures(facade(11, 6)), history, camera=K)
    assert sharp.action == "keep" and 0.8 < sharp.sharpness_ratio < 1.25
    # the same view with 6 px of motion blur: shot again, with its figures
    blurred = judge_photo(figures(motion_blur(facade(11, 6), 6)), history, camera=K)
    assert blurred.action == "reshoot" and blurred.sharpness_ratio < 0.6
    assert any("sharpness" in r for r in blurred.reasons)
    # a coarser texture is less sharp by the raw measure than a fine one, which is why the
    # verdict is relative: the same coarse photo after coarse neighbours passes
    assert image_sharpness(facade(3, 12)) < image_sharpness(facade(3, 6))
    coarse = CheckHistory()
    for k in range(5):
        coarse = remember_good(coarse, figures(facade(20 + k, 12)), None)
    assert judge_photo(figures(facade(30, 12)), coarse, camera=K).action == "keep"
    assert (
        judge_photo(figures(motion_blur(facade(30, 12), 8)), coarse, camera=K).action == "reshoot"
    )


def test_exposure_dark_bright_and_clipped():
    history = orbit_history()
    dark = (facade(12, 6).astype(np.float32) * 0.12).astype(np.uint8)
    v = judge_photo(figures(dark), history, camera=K)
    assert v.action == "reshoot" and v.brightness_ratio < 0.2
    bright = np.clip(facade(12, 6).astype(np.int32) + 120, 0, 255).astype(np.uint8)
    v = judge_photo(figures(bright), history, camera=K)
    assert v.action == "reshoot" and v.figures.clipped_bright > 0.05


def test_predicted_blur_and_what_a_reshoot_cannot_fix():
    history = orbit_history()
    img = facade(13, 6)
    assert judge_photo(figures(img, blur_px=3.0), history, camera=K).action == "reshoot"
    # after max_reshoots the photo is marked (put aside, its sector left missing)
    p = PhotoCheckParams(max_reshoots=2)
    assert (
        judge_photo(figures(img, blur_px=3.0), history, camera=K, reshoots=2, params=p).action
        == "mark"
    )
    # markers out of frame or a low overlap: noted, but a sharp photo is kept
    v = judge_photo(figures(img, markers=1, overlap=0.1), history, camera=K)
    assert v.action == "keep" and len(v.reasons) == 2
    # a view whose texture scores low: the re-shot photo (vehicle stopped) scores the same,
    # so it is the view, not blur: kept with the reason noted; a sharper re-shot is kept too
    low = figures(motion_blur(img, 6))
    assert judge_photo(low, history, camera=K).action == "reshoot"
    same = judge_photo(low, history, camera=K, reshoots=1, failed=low)
    assert same.action == "keep" and any("as re-shot" in r for r in same.reasons)
    worse = figures(motion_blur(img, 12))
    assert judge_photo(worse, history, camera=K, reshoots=1, failed=low).action == "reshoot"
    # the first photo has no neighbours: judged on the absolute figures only
    assert judge_photo(figures(img), CheckHistory(), camera=K).action == "keep"


def test_predicted_blur_from_the_motion_at_the_shutter():
    kw = dict(exposure_s=0.01, distance_m=10.0, camera=K)
    still = predicted_blur_px((0, 0, 5), (0, 0, 0), 0.0, 0.0, 0.0, **kw)
    side = predicted_blur_px((0, 0, 5), (0, -2.0, 0), 0.0, 0.0, 0.0, **kw)
    assert still == pytest.approx(0.0, abs=1e-9)
    assert side == pytest.approx(K.fx * 2.0 * 0.01 / 10.0, rel=1e-3)
    # flying the orbit around the aimed point (v = omega * D) leaves it still in the image
    orbit = predicted_blur_px((0, 0, 5), (0, -2.0, 0), 0.0, 0.2, 0.0, **kw)
    assert orbit < 0.01 * side
    assert math.isnan(predicted_blur_px((0, 0, 5), (0, 0, 0), 0.0, 0.0, 0.0, exposure_s=0.01,
                                        distance_m=float("nan"), camera=K))  # fmt: skip


def test_overlap_from_poses():
    a = world_from_camera((0.0, 0.0, 5.0), 0.0, 0.0)
    assert overlap_from_poses(a, a, K, 10.0) == pytest.approx(1.0)
    # turned by the horizontal field of view: no overlap left
    b = world_from_camera((0.0, 0.0, 5.0), K.hfov, 0.0)
    assert overlap_from_poses(a, b, K, 10.0) < 0.05
    half = world_from_camera((0.0, 0.0, 5.0), math.atan(0.5 * math.tan(K.hfov / 2)), 0.0)
    assert overlap_from_poses(a, half, K, 10.0) == pytest.approx(0.75, abs=0.01)


def test_coverage_map_sectors_levels_and_missing():
    step_ = 2 * math.pi / 8
    yaws = [0.3 + k * step_ for k in range(8)] + [0.3 + k * step_ for k in range(8) if k != 5]
    levels = [1] * 8 + [2] * 7
    kept = [k != 2 for k in range(8)] + [True] * 7
    m = coverage_map(yaws, levels, sectors=8, levels_total=2, kept=kept)
    assert m.missing == ((1, 2), (2, 5))
    assert m.reshot[0, 2] and not m.complete
    assert m.covered_fraction == pytest.approx(14 / 16)
    assert m.level_missing(2) == (5,)
    # a level never flown is all missing
    m3 = coverage_map(yaws, levels, sectors=8, levels_total=3, kept=kept)
    assert m3.level_missing(3) == tuple(range(8))
    assert sector_of(0.3 + 7 * step_ + 0.1, 0.3, 8) == 7
    assert sectors_covered(0.3 + 0.6 * step_, 0.3, 8, 0.75) == (0, 1)
    k, ahead = next_missing([True] * 5 + [False] + [True] * 2, 0.3 + 2 * step_, 0.3)
    assert k == 5 and ahead == pytest.approx(3 * step_)
    with pytest.raises(ValueError, match="differ in length"):
        coverage_map([0.0], [1, 1], sectors=4)


def test_the_round_goes_on_for_a_missing_sector_then_closes():
    from test_mission import obs_at

    p = MissionParams(marker_radius_m=0.1, controller="servo", shots_per_round=12)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    angle, t, shots = -math.pi / 2, 0.0, []
    for _ in range(400):
        angle += math.radians(3.0)
        t += 0.2
        o = obs_at(angle, t=t)
        s, cmds = step(s, o, p)
        for c in cmds:
            if isinstance(c, Capture):
                shot_yaw = o.yaw
                shots.append(shot_yaw)
                # every photo good except the 4th: its sector must be flown again
                if len(shots) != 4:
                    s = replace(s, shoot=photo_kept(s.shoot, s.level, shot_yaw, p))
        if s.done:
            break
    assert s.done and s.land_reason == "round complete"
    into = s.heading_total - s.level_start_heading
    assert into > p.round_angle + math.radians(30)  # it flew on past the round ...
    assert s.shoot.fill_shots == 1 and round_missing(s.shoot, 1) == ()  # ... for one shot
    # without the coverage round, the same flight ends on the heading
    off = replace(p, coverage=CoverageParams(fill_coverage=False))
    assert not coverage_pending(s.shoot, 1, p.round_angle + 0.1, off)


def test_levels_frame_their_band_and_the_cap_the_top():
    fr = FramingParams(object_height_m=20.0, top_cap=True)
    p = MissionParams(levels=3, framing=fr)
    pitches = [photo_pitch(lv, 6.0 + 6.0 * (lv - 1), 15.0, p) for lv in (1, 2, 3, 4)]
    # each ring aims at its band's centre (3.3, 10, 16.7 m), the cap down at the top (20 m)
    for lv, pitch, aim in zip((1, 2, 3, 4), pitches, (20 / 6, 10.0, 50 / 3, 20.0), strict=True):
        h = 6.0 + 6.0 * (lv - 1)
        assert pitch == pytest.approx(-math.atan2(h - aim, 15.0))
    assert pitches[3] < -math.radians(10)  # the cap looks down at the roof
    # the climb step that puts the cap 8 m over the top from a first level at 6 m
    s = replace(initial_state().shoot, first_height_m=6.0)
    lp = level_params(s, p)
    assert lp.levels == 4 and lp.climb.layer_step_m == pytest.approx((28.0 - 6.0) / 3)
    # one level, or no object height: photos at the guidance pitch
    assert (
        photo_pitch(1, 6.0, 15.0, MissionParams(framing=FramingParams(object_height_m=20))) is None
    )
    assert photo_pitch(2, 6.0, 15.0, MissionParams(levels=2)) is None


def test_an_upper_level_flies_the_first_levels_circle_on_odometry():
    from test_mission import obs_at

    from orbitscan.core.mission import Velocity
    from orbitscan.core.mission.odometry_orbit import fit_circle, fly_odometry

    p = MissionParams(marker_radius_m=0.1, levels=2, shots_per_round=12)
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    xy = tuple((float(4.5 * math.cos(t)), float(4.5 * math.sin(t))) for t in a)
    assert fit_circle(np.array(xy)) == pytest.approx((0.0, 0.0, 4.5), abs=1e-9)
    s = replace(initial_state(), level=2, phase="orbit", images=5, heading_at_shot=-1.0)
    # the orbit's speed ramped up long ago (FramingParams.odometry_ramp_s)
    s = replace(s, shoot=replace(s.shoot, orbit_xy=xy, odometry_level=2, odometry_ramp_t_s=0.0))
    angle = -math.pi / 2

    def at(radius: float, dyaw: float = 0.0):
        o = obs_at(angle, radius=radius, dyaw=dyaw, t=10.0, markers_uv=np.empty((0, 2)))
        return replace(o, position_m=(radius * math.cos(angle), radius * math.sin(angle)))

    # on the circle, facing its centre: the orbit's speed and a photo (it is due)
    _s1, cmds = fly_odometry(s, at(4.5), p)
    v = cmds[0]
    assert isinstance(v, Velocity) and v.left_m_s < 0 and abs(v.forward_m_s) < 0.05
    assert any(isinstance(c, Capture) for c in cmds)
    # too far out: forward to the circle; turned 5 deg away: no photo until it faces it again
    _, cmds = fly_odometry(s, at(4.8), p)
    assert cmds[0].forward_m_s > 0
    _, cmds = fly_odometry(s, at(4.5, dyaw=math.radians(5)), p)
    assert (
        not any(isinstance(c, Capture) for c in cmds) and cmds[0].yaw_rate_rad_s < v.yaw_rate_rad_s
    )
    # the cap flies its own smaller circle: from the rings' radius it moves in first, no photo
    cap = MissionParams(marker_radius_m=0.1, levels=1, shots_per_round=12,
                        framing=FramingParams(object_height_m=3.0, top_cap=True,
                                              cap_radius_m=2.0))  # fmt: skip
    _, cmds = fly_odometry(s, at(4.5), cap)
    assert cmds[0].forward_m_s > 0 and cmds[0].left_m_s == 0.0
    assert not any(isinstance(c, Capture) for c in cmds)

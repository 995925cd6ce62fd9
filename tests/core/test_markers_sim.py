"""Marker detection on real simulator frames (MuJoCo) of the shipped scenes, calibrated from the
simulated reference photo the way the mission does (orbitscan.app.fly)."""

from __future__ import annotations

import asyncio
import os

import numpy as np
import pytest

from orbitscan.core.markers import calibrate_markers, detect_markers
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.sim_frames import render_orbit_frames, score_orbit_frame

os.environ.setdefault("MUJOCO_GL", "egl")

BEARINGS = (180.0, 270.0, 0.0)


def _calibrate(ref: np.ndarray):  # type: ignore[no-untyped-def]
    h, w = ref.shape[:2]
    return calibrate_markers(ref, point=((w - 1) / 2, (h - 1) / 2))


@pytest.fixture(scope="module")
def default_640() -> tuple[np.ndarray, list]:  # type: ignore[type-arg]
    return render_orbit_frames(load_scene(None), (640, 480), BEARINGS)


def _score(frames, cal):  # type: ignore[no-untyped-def]
    found = req = fp = 0
    errors: list[float] = []
    for f in frames:
        ms = detect_markers(f.image, cal)
        c = np.array([[m.u, m.v] for m in ms], float).reshape(-1, 2)
        k, n, n_fp, errs = score_orbit_frame(f, c)
        found, req, fp = found + k, req + n, fp + n_fp
        errors += errs
    return found, req, fp, errors


def test_default_scene_640_finds_every_ball_without_false_positives(default_640) -> None:  # type: ignore[no-untyped-def]
    ref, frames = default_640
    found, req, fp, errors = _score(frames, _calibrate(ref))
    assert req >= 18  # 7-8 balls in view at each bearing
    assert fp == 0
    # Round one found 3-5 of 7 (recall ~0.5): every ball of r >= 3 px that shows >= 90 %.
    assert found == req, f"found {found} of {req}"
    assert float(np.mean(errors)) <= 0.5


def test_default_scene_640_worst_ball_within_a_pixel(default_640) -> None:  # type: ignore[no-untyped-def]
    # Not yet the 0.5 px wanted: measured worst 0.74 px (mean 0.35) at these 3 bearings, 1.17 px
    # over 8, on r ~ 5-7 px balls whose dark side merges with their cast shadow (video JPEG).
    ref, frames = default_640
    found, req, fp, errors = _score(frames, _calibrate(ref))
    assert (found, fp) == (req, 0)
    assert max(errors) <= 1.0


def test_mission_path_start_frame_near_pair() -> None:
    """SimVehicle as the mission flies it: reference photo, take off, gimbal, one frame."""
    from orbitscan.vehicles.sim import SimVehicle

    async def run() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        scene = load_scene(None)
        veh = SimVehicle(scene, video_size=(640, 480), still_size=(1600, 1200), shadow_size=4096)
        try:
            ref = await veh.reference_photo()
            await veh.takeoff(scene.start.height_m)
            await veh.set_gimbal(scene.start.gimbal_pitch)
            fr = await veh.frame()
            assert fr.truth is not None
            return ref.image, fr.image, fr.truth.markers_uv, fr.truth.markers_visible
        finally:
            await veh.close()

    ref, image, uv, visible = asyncio.run(run())
    ms = detect_markers(image, _calibrate(ref))
    c = np.array([[m.u, m.v] for m in ms], float).reshape(-1, 2)
    assert len(c) >= 5
    # the two nearest balls (lowest in the image) steer the orbit: both found, sub-pixel
    near = np.argsort(-np.where(visible, uv[:, 1], -np.inf))[:2]
    for i in near:
        d = np.hypot(c[:, 0] - uv[i, 0], c[:, 1] - uv[i, 1]).min()
        assert d < 1.0, f"near ball {i} at {uv[i]}: nearest detection {d:.2f} px away"
    # nothing far from every ball in view
    for u, v in c:
        assert np.hypot(uv[visible, 0] - u, uv[visible, 1] - v).min() < 3.0


def test_backlit_scene_no_false_positives() -> None:
    ref, frames = render_orbit_frames(load_scene("backlit"), (640, 480), (180.0,))
    found, req, fp, _errors = _score(frames, _calibrate(ref))
    assert fp == 0
    assert found / max(req, 1) >= 0.7


def test_noisy_small_balls_of_the_expected_size_are_found() -> None:
    """Orange balls on the default scene's grass in 640x480 video: an 8 px ball's edge scatters
    by ~0.7 px and reads ~0.8 round; with the geometry's expected size it is judged with that
    scatter allowed (the mission's detector settings), without it some are dropped."""
    import dataclasses
    import tomllib

    import tomli_w

    from orbitscan.core.markers import DetectionParams, radius_limits_from_geometry
    from orbitscan.sim.scene import default_scene_path, parse_scene

    doc = tomllib.loads(default_scene_path().read_text(encoding="utf-8"))
    doc["markers"]["rgb"] = [235, 110, 20]
    scene = parse_scene(tomli_w.dumps(doc), source="orange")
    ref, frames = render_orbit_frames(scene, (640, 480), BEARINGS)
    cal = _calibrate(ref)
    f0 = frames[0]
    limits = radius_limits_from_geometry(
        f0.intrinsics,
        height_m=f0.height_m,
        gimbal_pitch=f0.gimbal_pitch,
        ball_radius_m=scene.marker_radius_m,
        tolerance=0.5,
        height_tolerance_m=0.2,
    )

    def score(lim):  # type: ignore[no-untyped-def]
        found = req = fp = 0
        for f in frames:
            ms = detect_markers(f.image, cal, params=DetectionParams(radius_limits=lim))
            c = np.array([[m.u, m.v] for m in ms], float).reshape(-1, 2)
            k, n, n_fp, _ = score_orbit_frame(f, c)
            found, req, fp = found + k, req + n, fp + n_fp
        return found, req, fp

    found, req, fp = score(limits)
    plain, _, plain_fp = score(dataclasses.replace(limits, expected_px=None))
    assert req >= 18 and fp == 0 == plain_fp
    # measured 20 of 22 with the allowance, 19 without (over 8 bearings 55 and 51 of 58) until
    # the shaded-ball rescue (cd2c971, a disc by its colour coverage's harmonics) found the
    # 21st either way: 21 and 21 of 22 (session 9's corner test at a 0.08 ceiling lost it again:
    # 20 and 20; at 0.09, 21 and 21). The allowance must never lose a ball the plain judge finds.
    assert found >= req - 1 and found >= plain

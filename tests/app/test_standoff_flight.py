"""A planned standoff (`fly --standoff M`): the drone moves along its camera axis until the
markers put the ring M away, then shoots the round there (simulator, small images); and the
camera's height above the ground the casts are made from."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from orbitscan.app.camera_height import camera_height_landed_m
from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.core.mission import MissionParams
from orbitscan.core.orbit_metrics import reference_curve
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.sim import SimVehicle


def test_the_standoff_flag_reaches_the_mission_and_bad_values_are_refused() -> None:
    cfg = load_fly_config(standoff=2.5)
    assert cfg.mission["standoff_m"] == 2.5
    assert "standoff_m" not in load_fly_config().mission
    for bad in (0.0, float("nan"), 1e6):
        with pytest.raises(ValueError, match="standoff") as err:
            load_fly_config(standoff=bad)
        assert "\n" not in str(err.value)


def test_the_simulated_camera_sits_3_cm_above_the_reported_height_when_landed() -> None:
    # the autopilot's height is its centre of gravity's above its take-off datum (0.12 m up
    # on the legs); the camera hangs 0.09 m below that centre
    veh = SimVehicle(load_scene(), seed=0, video_size=(160, 120), still_size=(160, 120))
    try:
        assert camera_height_landed_m(veh) == pytest.approx(0.03)
    finally:
        asyncio.run(veh.close())
    assert camera_height_landed_m(object()) == 0.0  # a vehicle that does not say


def test_a_configured_camera_height_wins_and_an_unknown_one_is_said() -> None:
    from orbitscan.app.camera_height import camera_height_known

    cfg = load_fly_config(camera_height_landed=0.18)
    assert cfg.camera_height_landed_m == 0.18
    assert camera_height_landed_m(object(), cfg.camera_height_landed_m) == 0.18
    assert camera_height_known(object(), 0.18) and not camera_height_known(object())
    assert load_fly_config().camera_height_landed_m is None
    for bad in (-0.1, 5.0, math.nan):
        with pytest.raises(ValueError, match="camera_height_landed"):
            load_fly_config(camera_height_landed=bad)


def test_a_round_flown_at_a_planned_standoff_30_cm_out(tmp_path) -> None:
    scene = load_scene()
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    curve = reference_curve(scene.markers_in_world()[:, :2], centre)
    start = np.asarray(scene.start.position_in_world, float)[:2]
    start_d = float(curve.signed_distance(start.reshape(1, 2))[0][0])
    plan = round(start_d + 0.3, 2)
    cfg = load_fly_config(
        shots=16,
        detector="truth",  # the approach is under test, not the detector
        video_size=(160, 120),
        images="none",
        out=str(tmp_path / "run"),
        seed=1,
        standoff=plan,
    )
    result = asyncio.run(run_flight(cfg))
    s = result.summary
    assert s["landed"] and s["land_reason"] == "round complete" and s["images"] >= 16
    log = read_flight_log(result.run_dir / "flight.jsonl")
    frames = [r for r in log if r["kind"] == "frame"]
    approach = [f for f in frames if str(f["decision"]).startswith("approach")]
    assert len(approach) >= 2, "the drone moved out before the first photo"
    photos = [r for r in log if r["kind"] == "photo"]
    assert photos and photos[0]["t_s"] > approach[-1]["t_s"]
    # the photos' true camera distance to the ring: at the plan, not at the start's (0.3 m in)
    orbit = [f for f in frames if f["phase"] == "orbit" and f.get("true_position")]
    xy = np.array([f["true_position"][:2] for f in orbit], float)
    d = curve.signed_distance(xy)[0]
    assert abs(float(np.median(d)) - plan) < 0.06
    tol = MissionParams().standoff.standoff_tolerance_frac * plan
    assert abs(float(d[0]) - plan) < tol + 0.05
    assert math.isfinite(s["radial_error_rms_pct"])


def test_a_plan_below_the_frame_is_flown_with_the_guidance_tilted(tmp_path) -> None:
    # the default scene at 4 m and -34 deg sees the ground from ~1.8 m ahead: a 1.5 m plan puts
    # the ring below the frame, so the guidance looks lower and the photos stay at -34 deg
    scene = load_scene()
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    curve = reference_curve(scene.markers_in_world()[:, :2], centre)
    cfg = load_fly_config(
        shots=8,
        detector="truth",
        video_size=(160, 120),
        images="none",
        out=str(tmp_path / "run"),
        seed=2,
        standoff=1.5,
    )
    result = asyncio.run(run_flight(cfg))
    s = result.summary
    assert s["landed"] and s["land_reason"] == "round complete" and s["images"] >= 8
    log = read_flight_log(result.run_dir / "flight.jsonl")
    (tilt,) = [r for r in log if r.get("message") == "guidance tilted for the ring"]
    given = math.degrees(scene.start.gimbal_pitch)
    assert tilt["photo_pitch_deg"] == pytest.approx(given)
    assert tilt["guidance_pitch_deg"] < given - 5.0
    # every photo is asked for at the pitch given (the gimbal back to the guidance's after it)
    shots = [r for r in log if r["kind"] == "command" and r["command"] == "Capture"]
    assert len(shots) >= 8
    assert all(math.degrees(c["gimbal_pitch"]) == pytest.approx(given) for c in shots)
    orbit = [r for r in log if r["kind"] == "frame" and r["phase"] == "orbit"]
    # the plan is flown: the photos' true distance to the ring
    xy = np.array([f["true_position"][:2] for f in orbit if f.get("true_position")], float)
    d = curve.signed_distance(xy)[0]
    assert abs(float(np.median(d)) - 1.5) < 0.06


def _guidance_check(standoff_m: float | None, pitch_deg: float, **mission):  # type: ignore[no-untyped-def]
    """The pre-flight's choice of the guidance pitch on a stub record (logic only)."""
    from types import SimpleNamespace

    from orbitscan.app.preflight import _guidance_pitch
    from orbitscan.core.camera import CameraIntrinsics

    events: list[dict] = []
    rec = SimpleNamespace(
        cfg=load_fly_config(standoff=standoff_m, video_size=(640, 480), mission=mission or None),
        vehicle=object(),
        scene=SimpleNamespace(
            marker_radius_m=0.1, start=SimpleNamespace(gimbal_pitch=math.radians(pitch_deg))
        ),
        camera=SimpleNamespace(
            intrinsics=CameraIntrinsics(
                fx=420.0, fy=420.0, cx=319.5, cy=239.5, width_px=640, height_px=480
            )
        ),
        log=SimpleNamespace(write=lambda kind, t, **kw: events.append(kw)),
    )
    tel = SimpleNamespace(height_agl_m=4.0, t_s=8.0)
    return math.degrees(_guidance_pitch(rec, tel)), events  # type: ignore[arg-type]


def test_a_standoff_whose_ring_ahead_is_below_the_frame_tilts_the_guidance() -> None:
    # 420 px focal length on 480 rows: 59.5 deg high; at 3.9 m and -34 deg the near edge is
    # 3.9 / tan(63.7 deg) = 1.92 m ahead; 1.5 m ahead is 68.96 deg down: the guidance looks
    # down at -(68.96 - 29.74 + 5) = -44.2 deg, the photos stay at -34
    pitch, (event,) = _guidance_check(1.5, -34.0)
    assert pitch == pytest.approx(-44.2, abs=0.05)
    assert event["message"] == "guidance tilted for the ring"
    assert event["photo_pitch_deg"] == pytest.approx(-34.0)
    assert _guidance_check(2.2, -34.0) == (pytest.approx(-34.0), [])  # in view
    assert _guidance_check(1.5, -45.0) == (pytest.approx(-45.0), [])  # tilted down far enough
    assert _guidance_check(None, -34.0) == (pytest.approx(-34.0), [])  # no plan: nothing to do


def test_a_standoff_too_near_to_tilt_for_is_warned_of() -> None:
    pitch, (event,) = _guidance_check(1.5, -34.0, max_guidance_tilt_deg=5.0)
    assert pitch == pytest.approx(-34.0)
    assert event["message"] == "standoff below the frame"
    assert (
        "1.50 m is inside the 1.92 m" in event["warning"] and "tilt the camera" in event["warning"]
    )

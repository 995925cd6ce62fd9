"""The flight runner on the fake vehicle, and one short simulated mission."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.odometry import odometry_since, travel_during
from orbitscan.app.params import GoToParams, RunnerParams, ShiftProbeParams
from orbitscan.app.runner import run_flight
from orbitscan.core.orbit_metrics import reference_curve, trajectory_metrics
from orbitscan.core.telemetry import Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import read_flight_log
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.fake import FakeScript, FakeVehicle


def fake_for(scene, script: FakeScript | None = None) -> FakeVehicle:
    cam = find_camera(scene.camera)
    st = scene.start
    return FakeVehicle(
        markers_in_world=scene.markers_in_world(),
        start_position_in_world=st.position_in_world,
        start_yaw=st.yaw,
        video=cam.intrinsics.scaled(640, 480),
        still=cam.intrinsics.scaled(64, 48),
        script=script or FakeScript(velocity_noise_m_s=0.03),
    )


def fly_fake(tmp_path: Path, script: FakeScript | None = None, abort=None, **flags):
    scene = load_scene()
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), **flags)
    veh = fake_for(scene, script)
    result = asyncio.run(run_flight(cfg, vehicle=veh, scene=scene, abort=abort))
    return result, veh


def test_servo_round_on_the_fake_vehicle(tmp_path):
    result, veh = fly_fake(tmp_path, controller="servo", shots=24)
    s = result.summary
    assert s["landed"] and veh.landed_once and s["rounds"] == 1
    assert s["images"] >= 24
    assert s["radial_error_rms_pct"] < 3.0 and s["heading_error_rms_deg"] < 2.0
    assert s["capture_s"] <= 1.2 * s["camera_floor_s"]
    # the balls that passed the camera axis agree with the compass: one round (+ the overlap)
    n = len(load_scene().markers_in_world())
    assert s["marker_crossings"] in (n, n + 1) and s["rounds_from_markers"] >= 1.0
    run = result.run_dir
    assert len(list((run / "images").glob("IMG_*.jpg"))) == s["images"]
    records = read_flight_log(run / "flight.jsonl")
    kinds = {r["kind"] for r in records}
    assert {"frame", "command", "photo", "event"} <= kinds
    frame = next(r for r in records if r["kind"] == "frame")
    assert {"markers_uv", "alpha", "y_t", "heading_error", "distance_error_m", "decision"} <= set(
        frame
    )
    assert (run / "config.toml").is_file() and (run / "poses.csv").is_file()
    assert (run / "report.html").is_file() and (run / "plots" / "top_view.png").is_file()


def test_paper_controller_on_the_fake_vehicle(tmp_path):
    result, _ = fly_fake(tmp_path, controller="paper", shots=24, analysis_latency_s=3.0)
    s = result.summary
    assert s["landed"] and s["rounds"] == 1 and s["images"] >= 20
    assert s["seconds_per_image"] > 3.0  # the analysis latency is paid per loop
    assert s["radial_error_rms_pct"] < 10.0


def test_servo_with_analysis_latency_keeps_its_frame_rate(tmp_path):
    # timed shots wait only within the video period, and the period counts from the frame
    # (app/loop._pace): with 1 s of analysis latency over a 0.25 s period the analysed frames
    # stay the latency apart, whatever the shots do
    result, _ = fly_fake(tmp_path, controller="servo", shots=24, analysis_latency_s=1.0)
    assert result.summary["landed"] and result.summary["rounds"] == 1
    records = read_flight_log(result.run_dir / "flight.jsonl")
    t = np.array([r["t_s"] for r in records if r["kind"] == "frame" and r["phase"] == "orbit"])
    gaps = np.diff(t)
    assert np.median(gaps) == pytest.approx(1.0, abs=0.01)
    assert gaps.max() < 1.0 + 0.3  # never a shot's whole delay on top
    delays = [r["delay_s"] for r in records if r.get("command") == "Capture"]
    assert max(delays) < 0.25


@pytest.mark.parametrize("mode", ["arc", "none"])
def test_paper_shift_modes_on_the_fake_vehicle(tmp_path, mode):
    result, veh = fly_fake(tmp_path, controller="paper", shots=24, mission={"shift_yaw": mode})
    s = result.summary
    assert s["landed"] and s["rounds"] == 1 and s["images"] >= 20
    sticks = [c for c in veh.commands if c[1] == "send_stick"]
    turning_shifts = [c for c in sticks if c[2][1] != 0 and c[2][2] != 0]  # roll and yaw
    assert (len(turning_shifts) > 0) == (mode == "arc")


def test_marker_loss_lands_after_the_timeout(tmp_path):
    script = FakeScript(markers_hidden=lambda t: t > 15.0)
    result, veh = fly_fake(tmp_path, script=script, controller="servo", shots=24)
    s = result.summary
    assert s["landed"] and s["markers_lost_events"] == 1 and "lost" in s["land_reason"]
    assert s["rounds"] == 0
    names = [c[1] for c in veh.commands]
    assert names[-1] == "land"


def test_battery_low_lands(tmp_path):
    script = FakeScript(battery=lambda t: 1.0 if t < 20 else 0.1)
    result, _ = fly_fake(tmp_path, script=script, controller="servo", shots=24)
    assert result.summary["landed"] and "battery" in result.summary["land_reason"]


def test_operator_abort_lands(tmp_path):
    calls = {"n": 0}

    def abort() -> bool:
        calls["n"] += 1
        return calls["n"] > 30

    result, veh = fly_fake(tmp_path, abort=abort, controller="servo", shots=24)
    assert result.summary["land_reason"] == "operator abort" and not veh.in_air


def test_exception_holds_lands_and_keeps_the_log(tmp_path):
    scene = load_scene()
    veh = fake_for(scene)
    original = veh.capture_photo
    count = {"n": 0}

    async def failing():
        count["n"] += 1
        if count["n"] == 3:
            raise RuntimeError("camera fell off")
        return await original()

    veh.capture_photo = failing  # type: ignore[method-assign]
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)
    with pytest.raises(RuntimeError, match="camera fell off"):
        asyncio.run(run_flight(cfg, vehicle=veh, scene=scene))
    assert veh.landed_once and not veh.in_air
    names = [c[1] for c in veh.commands]
    assert names[-2:] == ["hold", "land"]
    records = read_flight_log(tmp_path / "run" / "flight.jsonl")
    assert records[-1]["message"] == "summary" and records[-1]["landed"] is True
    assert len(list((tmp_path / "run" / "images").glob("*.jpg"))) == 2


def test_side_overlap_sets_the_shots_from_the_start_view(tmp_path):
    import tomllib

    from orbitscan.core.photogrammetry import orbit_shots_for_side_overlap

    result, _ = fly_fake(tmp_path, controller="servo", side_overlap=0.8)
    s = result.summary
    # the start pose is 2 m outside a 2.5 m ring: the overlap is taken where the optical axis
    # would meet a surface at the ring, 2 m / cos(pitch) deep, on the stills
    scene = load_scene()
    still = find_camera(scene.camera).intrinsics.scaled(64, 48)
    depth = 2.0 / math.cos(scene.start.gimbal_pitch)
    nominal = orbit_shots_for_side_overlap(still, depth, 4.5, 0.8)
    assert abs(s["shots_per_round"] - nominal) <= 2
    assert s["landed"] and s["rounds"] == 1 and s["images"] >= s["shots_per_round"]
    doc = tomllib.loads((result.run_dir / "config.toml").read_text())
    assert doc["shots"] == s["shots_per_round"] and "side_overlap" not in doc
    assert doc["resolved"]["side_overlap"] == 0.8
    # the run's config flies again as it was resolved
    again = load_fly_config(result.run_dir / "config.toml")
    assert again.shots_per_round == s["shots_per_round"] and again.side_overlap is None
    events = [r for r in read_flight_log(result.run_dir / "flight.jsonl") if r["kind"] == "event"]
    assert any(e["message"] == "shots from side overlap" for e in events)


def test_runner_params_reach_the_flight(tmp_path):
    # the side overlap's clamp is the runner's: a ceiling below the 0.8 overlap's shots holds
    scene = load_scene()
    cfg = load_fly_config(
        detector="truth", out=str(tmp_path / "run"), controller="servo", side_overlap=0.8
    )
    runner = RunnerParams(max_shots=10)
    result = asyncio.run(run_flight(cfg, vehicle=fake_for(scene), scene=scene, runner=runner))
    assert result.summary["shots_per_round"] == 10 and result.summary["landed"]


@pytest.mark.parametrize(
    "make",
    [
        lambda: RunnerParams(min_shots=0),
        lambda: RunnerParams(min_shots=50, max_shots=10),
        lambda: RunnerParams(min_cos_pitch=0.0),
        lambda: RunnerParams(odometry_slack_m=-0.1),
        lambda: GoToParams(tol_m=0.0),
        lambda: GoToParams(settle_s=-1.0),
        lambda: ShiftProbeParams(shifts=1),
    ],
)
def test_runner_params_reject_out_of_range_values(make):
    with pytest.raises(ValueError, match="must be"):
        make()


def test_side_overlap_without_markers_at_the_start_lands(tmp_path):
    scene = load_scene()
    veh = fake_for(scene, FakeScript(markers_hidden=lambda t: True))
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), side_overlap=0.8)
    with pytest.raises(ValueError, match="side overlap 0.8: no trajectory estimate"):
        asyncio.run(run_flight(cfg, vehicle=veh, scene=scene))
    assert veh.landed_once and not veh.in_air  # held, then landed
    assert [c[1] for c in veh.commands][-2:] == ["hold", "land"]


def test_metrics_of_a_perfect_orbit():
    scene = load_scene()
    m = scene.markers_in_world()
    curve = reference_curve(m[:, :2], np.zeros(2))
    start = scene.start.position_in_world[:2]
    d0, _ = curve.signed_distance(start.reshape(1, 2))
    pts = curve.points[::50] + d0[0] * curve.normals_out[::50]
    heading = np.arctan2(-curve.normals_out[::50, 1], -curve.normals_out[::50, 0])
    out = trajectory_metrics(curve, pts, heading, start, 4.5)
    assert out["radial_error_rms_m"] < 1e-6 and out["heading_error_rms_deg"] < 1e-6
    off = trajectory_metrics(
        curve, pts + 0.1 * curve.normals_out[::50], heading + math.radians(2), start, 4.5
    )
    assert off["radial_error_rms_m"] == pytest.approx(0.1, abs=1e-3)
    assert off["heading_error_rms_deg"] == pytest.approx(2.0, abs=0.05)


def test_config_errors_are_one_line(tmp_path):
    with pytest.raises(ValueError, match="give one of shots, step_deg and side_overlap"):
        load_fly_config(shots=10, step_deg=3.0)
    with pytest.raises(ValueError, match="give one of shots, step_deg and side_overlap"):
        load_fly_config(shots=10, side_overlap=0.8)
    with pytest.raises(ValueError, match="side_overlap"):
        load_fly_config(side_overlap=1.0)
    # a spacing flag replaces the file's spacing
    spaced = tmp_path / "spaced.toml"
    spaced.write_text("shots = 30\n")
    assert load_fly_config(spaced, side_overlap=0.7).side_overlap == 0.7
    bad = tmp_path / "bad.toml"
    bad.write_text("controller = 'pid'\n")
    with pytest.raises(ValueError, match="controller"):
        load_fly_config(bad)
    bad.write_text("[mission]\nalpha_min_deg = -1\n")
    with pytest.raises(ValueError, match="alpha_min_deg"):
        load_fly_config(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_fly_config(tmp_path / "missing.toml")


def test_cli_fly_bad_flag_is_exit_2(capsys):
    from orbitscan.cli import main

    assert main(["fly", "--controller", "pid", "--json"]) == 2
    assert "controller" in capsys.readouterr().err


@pytest.mark.slow
def test_short_simulated_mission(tmp_path, capsys):
    """A quarter round in the simulator at low resolution: trajectory error and landing."""
    from orbitscan.cli import main

    out = tmp_path / "sim"
    cfg = tmp_path / "quarter.toml"
    cfg.write_text(
        "video_size = [320, 240]\nstill_size = [320, 240]\n"
        "[mission]\noverlap_deg = 0\nround_fraction = 0.25\n"
    )
    code = main(["fly", "--config", str(cfg), "--shots", "48", "--out", str(out), "--json"])
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["landed"] and s["rounds"] == 1
    assert 12 <= s["images"] <= 14
    assert s["radial_error_rms_pct"] < 3.0 and s["heading_error_rms_deg"] < 3.0
    assert (out / "flight.jsonl").is_file() and (out / "truth" / "object.ply").is_file()


@pytest.mark.slow
def test_two_level_simulated_mission(tmp_path):
    """Two short levels in the simulator: climb, gimbal for the new band, re-baseline, land."""
    scene = load_scene()
    cfg = load_fly_config(
        levels=2,
        shots=48,
        detector="truth",  # vision at this resolution is covered by the test above
        video_size=(320, 240),
        still_size=(160, 120),
        out=str(tmp_path / "run"),
    )
    cfg = dataclasses.replace(cfg, mission={**cfg.mission, "round_fraction": 0.1, "overlap": 0.0})
    result = asyncio.run(run_flight(cfg, scene=scene))
    s = result.summary
    assert s["landed"] and s["land_reason"] == "round complete"
    assert s["rounds"] == 2 and s["levels"] == 2 and s["images"] >= 8
    records = read_flight_log(result.run_dir / "flight.jsonl")
    photos = [r for r in records if r["kind"] == "photo"]
    frames = [r for r in records if r["kind"] == "frame"]
    z = np.array([p["position_in_world"][2] for p in photos])
    levels = np.array([f["level"] for f in frames])
    assert set(levels.tolist()) == {1, 2}
    # the second level flies one layer step higher: at least a metre above the first
    assert z.max() - z.min() > 1.0
    assert s["radial_error_rms_pct"] < 3.0


def test_missing_calibration_file_fails_before_take_off(tmp_path):
    scene = load_scene()
    cfg = load_fly_config(out=str(tmp_path / "run"))
    veh = fake_for(scene)
    with pytest.raises(ValueError, match="nope.json"):
        asyncio.run(run_flight(cfg, vehicle=veh, scene=scene, calibration=tmp_path / "nope.json"))
    assert not veh.landed_once and not (tmp_path / "run" / "flight.jsonl").exists()


def test_odometry_since_is_in_the_frame_heading_frame():
    def tel(t, x, y, yaw):
        return Telemetry(
            t_s=t, position_in_world=np.array([x, y, 4.0]), velocity_in_world=np.zeros(3), yaw=yaw
        )

    # facing north (ENU yaw 90 deg): 0.3 m north is forward, 0.2 m west is left
    dx, dy, dyaw = odometry_since(tel(1.0, 0.0, 0.0, math.pi / 2), tel(4.0, -0.2, 0.3, 1.6))
    assert (dx, dy) == pytest.approx((0.3, 0.2)) and dyaw == pytest.approx(1.6 - math.pi / 2)
    # across the +-pi seam the yaw change is the short way round
    *_, dyaw = odometry_since(tel(0.0, 0, 0, math.pi - 0.01), tel(3.0, 0, 0, -math.pi + 0.01))
    assert dyaw == pytest.approx(0.02)
    # no analysis time (the telemetry's noise alone), or no position: no motion
    assert odometry_since(tel(2.0, 0, 0, 0.0), tel(2.0, 0.1, 0, 0.0)) is None
    assert odometry_since(tel(2.0, 0, 0, 0.0), tel(5.0, math.nan, 0, 0.0)) is None
    # a jump faster than the vehicle flies is its estimator resetting, not a motion
    assert odometry_since(tel(2.0, 0, 0, 0.0), tel(5.0, 40.0, 0, 0.0), 4.0) is None
    assert odometry_since(tel(2.0, 0, 0, 0.0), tel(5.0, 4.0, 0, 0.0), 4.0) is not None


def test_travel_during_integrates_the_reported_velocity():
    class Drifting:
        """Reports a velocity ramping up from 0 to 0.3 m/s east over 3 s (a logic stub)."""

        t = 0.0

        async def sleep(self, dt):
            self.t += dt

        async def telemetry(self):
            return Telemetry(
                t_s=self.t,
                position_in_world=np.zeros(3),  # a position that does not follow (a bias)
                velocity_in_world=np.array([0.1 * self.t, 0.0, 0.0]),
                yaw=0.0,
            )

    veh = Drifting()
    start = asyncio.run(veh.telemetry())
    moved = asyncio.run(travel_during(veh, start, 3.0))
    assert veh.t == pytest.approx(3.0)
    assert moved == pytest.approx([0.45, 0.0], abs=1e-9)  # 0.5 * 0.1 * 3^2, trapezoids exact
    now = asyncio.run(veh.telemetry())
    dx, dy, _ = odometry_since(start, now, 4.0, moved)
    assert (dx, dy) == pytest.approx((0.45, 0.0))

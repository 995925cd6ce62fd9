"""SimVehicle: takeoff, moves, yaw, wind, photos, determinism, battery (small renders)."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from orbitscan.core.frames import wrap_angle
from orbitscan.sim.drone.params import BatteryParams
from orbitscan.sim.scene import load_scene, parse_scene
from orbitscan.vehicles.base import Vehicle, VehicleError
from orbitscan.vehicles.sim import SimVehicle, SimVehicleParams

CALM = "[wind]\nspeed_m_s = 0.0\ngust_std_m_s = 0.0\n"


def _vehicle(text: str | None = None, **kw) -> SimVehicle:
    scene = load_scene() if text is None else parse_scene(text)
    kw.setdefault("video_size", (160, 120))
    kw.setdefault("still_size", (320, 240))
    kw.setdefault("shadow_size", 1024)
    return SimVehicle(scene, **kw)


def run(coro):
    return asyncio.run(coro)


def test_is_a_vehicle_and_takes_off() -> None:
    async def go():
        v = _vehicle()
        assert isinstance(v, Vehicle)
        tel0 = await v.telemetry()
        assert not tel0.in_air and not tel0.armed
        await v.takeoff(4.0)
        tel = await v.telemetry()
        assert tel.in_air and tel.armed
        assert v.quad.height_agl_m == pytest.approx(4.0, abs=0.3)  # estimate bias ~5 cm std
        np.testing.assert_allclose(
            v.quad.position[:2], v.scene.start.position_in_world[:2], atol=0.3
        )
        assert 2.0 < v.t_s < 15.0
        await v.land()
        assert not (await v.telemetry()).armed
        await v.close()

    run(go())


# Stated error of a commanded 10 m move (1 m/s for 10 s): execution error std at 1 m/s is
# 1 % + 2.5 % = 3.5 % of the distance, plus ramp-up and braking; 1 m along, 0.5 m across.
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ten_metre_forward_move(seed: int) -> None:
    async def go():
        v = _vehicle(CALM, seed=seed)
        await v.takeoff(4.0)
        p0, yaw0 = v.quad.position, v.quad.yaw
        await v.send_stick(1.0, 0.0, 0.0, 0.0, 10.0)
        d = v.quad.position - p0
        along = d[0] * math.cos(yaw0) + d[1] * math.sin(yaw0)
        across = -d[0] * math.sin(yaw0) + d[1] * math.cos(yaw0)
        assert along == pytest.approx(10.0, abs=1.0)
        assert abs(across) < 0.5
        assert abs(d[2]) < 0.2
        assert np.linalg.norm(v.quad.velocity) < 0.06  # returned settled, hovering
        await v.close()

    run(go())


def test_roll_moves_right_and_throttle_up() -> None:
    async def go():
        v = _vehicle(CALM)
        await v.takeoff(3.0)
        p0, yaw0 = v.quad.position, v.quad.yaw
        await v.send_stick(0.0, 0.5, 0.0, 0.5, 2.0)
        d = v.quad.position - p0
        right = d[0] * math.sin(yaw0) - d[1] * math.cos(yaw0)
        assert right == pytest.approx(1.0, abs=0.3)
        assert d[2] == pytest.approx(1.0, abs=0.3)
        await v.close()

    run(go())


@pytest.mark.parametrize("deg_s", [10.0, 30.0, -45.0])
def test_yaw_steps_clockwise_positive(deg_s: float) -> None:
    async def go():
        v = _vehicle(CALM, seed=3)
        await v.takeoff(3.0)
        y0 = v.quad.yaw
        await v.send_stick(0.0, 0.0, math.radians(deg_s), 0.0, 2.0)
        turned = math.degrees(wrap_angle(v.quad.yaw - y0))
        # DJI yaw: clockwise positive, so ENU yaw decreases; error grows with the rate
        assert turned == pytest.approx(-2.0 * deg_s, abs=1.0 + 0.08 * abs(2 * deg_s))
        await v.close()

    run(go())


@pytest.mark.parametrize("seed", [0, 1])
def test_small_yaw_stick_is_settled_where_it_stops(seed: int) -> None:
    """A 2 deg correction (10 deg/s for 0.2 s): turned 2 +- 0.2 deg when send_stick returns,
    and it returns at rest, not at the peak of an overshoot (the next frame is analysed there).
    Angles of the drone's own heading estimate (the compass bias wanders on its own)."""

    async def go():
        v = _vehicle(CALM, seed=seed)
        await v.takeoff(3.0)
        await v.sleep(1.0)
        q = v.quad
        for sign in (1.0, -1.0):
            y0 = q.yaw_estimate
            await v.send_stick(0.0, 0.0, sign * math.radians(10.0), 0.0, 0.2)
            y1 = q.yaw_estimate
            assert math.degrees(y0 - y1) == pytest.approx(sign * 2.0, abs=0.2)
            await v.sleep(2.0)
            assert abs(math.degrees(q.yaw_estimate - y1)) < 0.1
        await v.close()

    run(go())


def test_shift_stick_returns_stopped() -> None:
    """A 12.5 cm sideways stick (0.3 m/s) returns with the drone stopped and holding, about
    that far off (that it holds where it stopped: tests/sim/test_drone.py, without the
    estimator's ~1-2 cm wander over seconds)."""

    async def go():
        v = _vehicle(CALM, seed=2)
        await v.takeoff(3.0)
        await v.sleep(1.0)
        q = v.quad
        p0 = q.position_estimate
        await v.send_stick(0.0, 0.3, 0.0, 0.0, 0.125 / 0.3)
        p1 = q.position_estimate
        assert float(np.linalg.norm(q.velocity)) < 0.05
        assert q.holding
        assert float(np.linalg.norm((p1 - p0)[:2])) == pytest.approx(0.135, abs=0.03)
        await v.close()

    run(go())


def test_stick_settles_in_gusts() -> None:
    """In 6 m/s wind with gusts the drone is never 5 cm/s slow for long: send_stick returns
    once the autopilot holds its point, not after seconds of waiting."""

    async def go():
        v = _vehicle("[wind]\nspeed_m_s = 6.0\ngust_std_m_s = 1.5\n", seed=4)
        await v.takeoff(3.0)
        await v.sleep(1.0)
        for _ in range(3):
            t0 = v.t_s
            await v.send_stick(0.0, 0.3, 0.0, 0.0, 0.4)
            assert v.t_s - t0 < 0.4 + 1.6  # was ~2.3 s waiting for 5 cm/s
            assert v.quad.holding
        await v.close()

    run(go())


def test_set_velocity_holds_until_next_call() -> None:
    async def go():
        v = _vehicle(CALM)
        await v.takeoff(3.0)
        await v.set_velocity(0.0, 2.0, 0.0, math.radians(20.0))
        await v.sleep(3.0)
        vel = v.quad.velocity
        assert np.linalg.norm(vel[:2]) == pytest.approx(2.0, rel=0.15)
        assert v.quad.omega_body[2] == pytest.approx(math.radians(20.0), rel=0.15)
        await v.hold()
        await v.sleep(4.0)
        assert np.linalg.norm(v.quad.velocity) < 0.1
        await v.close()

    run(go())


def test_wind_pushes_the_drone() -> None:
    """Gusts make a hovering drone wander; a steady wind tilts it into the wind.

    The spread is of the drone's own position estimate (what position hold servoes), so the
    slow wander of the estimate's bias does not mask the wind."""

    async def hover(text: str) -> tuple[float, float]:
        v = _vehicle(text, seed=5)
        await v.takeoff(4.0)
        xs = []
        for _ in range(100):
            await v.sleep(0.1)
            xs.append(v.quad.position_estimate[:2])
        tilt_east = v.quad.rotation[0, 2]  # body z axis leaning east (+) or west (-)
        await v.close()
        spread = float(np.max(np.linalg.norm(np.array(xs) - np.mean(xs, axis=0), axis=1)))
        return spread, tilt_east

    calm, calm_tilt = run(hover(CALM))
    gusty, _ = run(hover("[wind]\nspeed_m_s = 0.0\ngust_std_m_s = 2.5\ngust_time_s = 1.0\n"))
    _, west_tilt = run(hover("[wind]\nspeed_m_s = 8.0\nfrom_deg = 90.0\ngust_std_m_s = 0.0\n"))
    assert gusty > 3 * calm
    assert gusty < 2.0
    assert abs(calm_tilt) < 0.01
    assert west_tilt > 0.03  # wind from the east: the drone leans east to hold position


def test_photo_pose_is_pose_at_capture_and_interval_is_respected() -> None:
    async def go():
        v = _vehicle(CALM)
        await v.takeoff(4.0)
        await v.set_velocity(0.5, 0.0, 0.0, 0.0)
        p1 = await v.capture_photo()
        assert p1.truth is not None
        np.testing.assert_allclose(p1.truth.world_from_camera, v.camera_pose(), atol=1e-12)
        assert p1.t_s == pytest.approx(v.t_s)
        p2 = await v.capture_photo()
        assert p2.t_s - p1.t_s >= v.spec.min_photo_interval_s - 1e-9
        assert p2.truth is not None
        np.testing.assert_allclose(p2.truth.world_from_camera, v.camera_pose(), atol=1e-12)
        # telemetry is the drone's estimate: near the truth, not equal to it
        cam = p2.truth.world_from_camera[:3, 3]
        err = np.linalg.norm(p2.telemetry.position_in_world - v.quad.position)
        assert 0.0 < err < 1.0
        assert np.linalg.norm(cam - v.quad.position) < 0.15  # camera hangs under the body
        assert p2.image.shape == (240, 320, 3)
        assert p2.jpeg is not None and p2.jpeg[:2] == b"\xff\xd8"
        assert p2.intrinsics == v.intrinsics
        await v.close()

    run(go())


def test_frames_and_reference_photo() -> None:
    async def go():
        v = _vehicle()
        ref = await v.reference_photo()
        assert ref.truth is not None
        vis = ref.truth.markers_visible
        assert vis.any()
        i = int(np.argmin(np.linalg.norm(ref.truth.markers_uv - [159.5, 119.5], axis=1)))
        assert np.linalg.norm(ref.truth.markers_uv[i] - [159.5, 119.5]) < 2.0
        r, g, b = ref.image[110:130, 150:170].reshape(-1, 3).mean(axis=0)
        assert r > 1.5 * g and r > 1.5 * b  # a red ball fills the centre
        await v.takeoff(4.0)
        times = []
        async for f in v.frames():
            times.append(f.t_s)
            assert f.image.shape == (120, 160, 3)
            assert f.truth is not None and f.truth.markers_visible.sum() >= 2
            if len(times) == 4:
                break
        assert np.allclose(np.diff(times), 1 / v.video_fps, atol=0.006)
        await v.close()

    run(go())


def test_same_seed_same_flight_bit_for_bit() -> None:
    async def fly(seed: int) -> tuple[np.ndarray, bytes]:
        v = _vehicle(seed=seed)  # default scene: wind and gusts on
        await v.takeoff(4.0)
        await v.send_stick(0.5, 0.2, 0.1, 0.0, 2.0)
        await v.set_velocity(0.3, 0.0, 0.0, 0.2)
        await v.sleep(1.0)
        f = await v.frame()
        q = v.world.data.qpos.copy()
        await v.close()
        return q, f.image.tobytes()

    a, b, c = run(fly(7)), run(fly(7)), run(fly(8))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0], c[0])


def test_empty_battery_forces_landing() -> None:
    async def go():
        v = _vehicle(CALM)
        v.quad.b = BatteryParams(capacity_wh=0.3, hover_power_w=174.0)  # ~6 s of hover
        await v.takeoff(2.0)
        await v.sleep(15.0)
        tel = await v.telemetry()
        assert tel.battery_frac == 0.0
        assert not tel.in_air and not tel.armed
        with pytest.raises(VehicleError, match="battery"):
            await v.send_stick(1.0, 0.0, 0.0, 0.0, 1.0)
        await v.close()

    run(go())


def test_battery_drains_at_rated_hover_power() -> None:
    async def go():
        v = _vehicle(CALM)
        await v.takeoff(3.0)
        f0, t0 = v.quad.s.battery_frac, v.t_s
        await v.sleep(60.0)
        used_per_min = (f0 - v.quad.s.battery_frac) / ((v.t_s - t0) / 60.0)
        # Phantom 4: 28 min rated hover -> ~3.6 % per minute
        assert used_per_min == pytest.approx(1.0 / v.spec.battery_min, rel=0.1)
        await v.close()

    run(go())


def test_realtime_paces_to_the_wall_clock() -> None:
    import time

    async def go():
        v = _vehicle(CALM, realtime=True)
        t0 = time.monotonic()
        await v.sleep(0.5)
        wall = time.monotonic() - t0
        await v.close()
        return wall

    assert run(go()) >= 0.45  # never ahead of the wall clock (upper bound is machine-dependent)


def test_params_validate() -> None:
    with pytest.raises(ValueError, match="settle_dwell_s"):
        SimVehicleParams(settle_dwell_s=0.0)
    with pytest.raises(ValueError, match="takeoff_tolerance_m"):
        SimVehicleParams(takeoff_tolerance_m=-0.1)

"""MavlinkVehicle (MAVSDK 4) flying our MAVLink SITL over loopback UDP: no mocks."""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import AsyncIterator, Awaitable, Iterator
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np
import pytest

from orbitscan.core.telemetry import Frame
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.vehicles.base import Vehicle, VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle, body_frd_from_flu

T = TypeVar("T")
GUARD_S = 60.0  # a hang fails the test instead of blocking the suite


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(coro: Awaitable[T]) -> T:
    async def guarded() -> T:
        return await asyncio.wait_for(coro, GUARD_S)

    return asyncio.run(guarded())


@pytest.fixture(scope="module")
def sitl() -> Iterator[Sitl]:
    params = SitlParams(port=free_udp_port(), video_port=0, video_size=(160, 120))
    with Sitl(params=params) as s:
        yield s


def url(s: Sitl) -> str:
    return f"udpin://127.0.0.1:{s.params.port}"


def wrapped_deg(a: float) -> float:
    return math.degrees((a + math.pi) % (2 * math.pi) - math.pi)


def test_flu_to_frd_conversion() -> None:
    # left -> -right, up -> -down, CCW rad/s -> clockwise deg/s
    assert body_frd_from_flu(2.0, -1.0, -0.5, -math.pi / 2) == (2.0, 1.0, 0.5, 90.0)


def test_fly_forward_yaw_and_land(sitl: Sitl) -> None:
    async def flight() -> None:
        v = await MavlinkVehicle.connect(url(sitl))
        try:
            assert isinstance(v, Vehicle)
            tel = await v.telemetry()
            # Telemetry in ENU: the start pose is 4.5 m south of the object, facing north.
            assert np.allclose(tel.position_in_world[:2], sitl.true_position_in_world[:2], atol=0.5)
            assert abs(wrapped_deg(tel.yaw - sitl.true_yaw)) < 3.0
            assert not tel.armed and not tel.in_air

            await v.takeoff(3.0)
            tel = await v.telemetry()
            assert tel.armed and tel.in_air and tel.height_agl_m == pytest.approx(3.0, abs=0.4)
            assert sitl.true_position_in_world[2] == pytest.approx(3.1, abs=0.5)

            # 1 m/s forward for 2 s: the true position moves along the heading.
            p0, yaw0 = sitl.true_position_in_world, sitl.true_yaw
            await v.set_velocity(1.0, 0.0, 0.0, 0.0)
            await v.sleep(2.0)
            await v.set_velocity(0.0, 0.0, 0.0, 0.0)
            await v.sleep(1.5)
            d = sitl.true_position_in_world - p0
            heading = np.array([math.cos(yaw0), math.sin(yaw0)])
            along = float(d[:2] @ heading)
            across = abs(float(d[0] * heading[1] - d[1] * heading[0]))
            # 2 m commanded; the setpoint ramp (4 m/s^2) and braking add ~0.2 m.
            assert 1.6 < along < 2.8, d
            assert across < 0.3 and abs(d[2]) < 0.3, d
            tel = await v.telemetry()
            assert np.linalg.norm(tel.position_in_world[:2] - sitl.true_position_in_world[:2]) < 0.5

            # set_velocity yaw rate is CCW: ENU yaw grows.
            yaw1 = sitl.true_yaw
            await v.set_velocity(0.0, 0.0, 0.0, math.radians(30.0))
            await v.sleep(1.0)
            assert (await v.telemetry()).yaw_rate > math.radians(15.0)
            await v.set_velocity(0.0, 0.0, 0.0, 0.0)
            await v.sleep(0.5)
            ccw = wrapped_deg(sitl.true_yaw - yaw1)
            assert 20.0 < ccw < 40.0

            # send_stick yaw is clockwise (DJI): ENU yaw shrinks; returns settled.
            yaw2 = sitl.true_yaw
            await v.send_stick(0.0, 0.0, math.radians(30.0), 0.0, 1.0)
            cw = wrapped_deg(sitl.true_yaw - yaw2)
            assert -40.0 < cw < -20.0
            assert np.linalg.norm((await v.telemetry()).velocity_in_world) < 0.15

            await v.set_gimbal(math.radians(-60.0))
            assert sitl.gimbal_pitch_target == pytest.approx(math.radians(-60.0))
            measured = (await v.telemetry()).gimbal_pitch  # GIMBAL_DEVICE_ATTITUDE_STATUS
            assert measured == pytest.approx(math.radians(-60.0), abs=0.01)

            await v.hold()
            await v.land()
            tel = await v.telemetry()
            assert not tel.armed and not sitl.armed and not sitl.in_air
        finally:
            await v.close()

    run(flight())


def test_camera_paths(sitl: Sitl, tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (64, 48))
    bgr = np.zeros((48, 64, 3), np.uint8)
    bgr[:, :, 2] = 200  # red in BGR
    for _ in range(3):
        writer.write(bgr)
    writer.release()

    async def no_camera(bare: Sitl) -> None:
        v = await MavlinkVehicle.connect(url(bare))
        try:
            with pytest.raises(VehicleError, match="no video URL") as err:
                await v.frame()
            assert err.value.action == "frame"
            with pytest.raises(VehicleError, match="no MAVLink camera"):
                await v.capture_photo()
        finally:
            await v.close()

    # a SITL without a camera component: neither video nor stills (camera protocol: S3's tests)
    with Sitl(params=SitlParams(port=free_udp_port(), camera=False)) as bare:
        run(no_camera(bare))

    async def camera() -> None:
        v = await MavlinkVehicle.connect(url(sitl), MavlinkParams(video_url=str(video)))
        try:
            frames = [f async for f in _take(v, 3)]
            assert all(f.image.shape == (48, 64, 3) for f in frames)
            assert frames[0].image[..., 0].mean() > 150 > frames[0].image[..., 2].mean()  # RGB
            assert frames[0].intrinsics.width_px == 64
            with pytest.raises(VehicleError, match="ended"):
                await v.frame()
        finally:
            await v.close()
        # The SITL's rendered camera as an HTTP MJPEG stream, read through OpenCV.
        assert sitl.video_url is not None
        live = MavlinkParams(video_url=sitl.video_url, stills_from_video=True)
        v = await MavlinkVehicle.connect(url(sitl), live)
        try:
            frames = [f async for f in _take(v, 3)]
            assert all(f.image.shape == (120, 160, 3) for f in frames)
            assert 20 < float(frames[-1].image.mean()) < 235  # a rendered scene, not blank
            assert frames[-1].telemetry.t_s > frames[0].telemetry.t_s  # each one new
            photo = await v.capture_photo()
            assert photo.image.shape == (120, 160, 3) and photo.exposure_s > 0
        finally:
            await v.close()
        bad = await MavlinkVehicle.connect(
            url(sitl), MavlinkParams(video_url=str(tmp_path / "missing.avi"))
        )
        try:
            with pytest.raises(VehicleError, match="cannot open"):
                await bad.frame()
        finally:
            await bad.close()

    run(camera())


async def _take(v: MavlinkVehicle, n: int) -> AsyncIterator[Frame]:
    it = v.frames()
    for _ in range(n):
        yield await it.__anext__()


def test_dropped_link_raises_vehicle_error() -> None:
    s = Sitl(params=SitlParams(port=free_udp_port())).start()

    async def drop() -> None:
        v = await MavlinkVehicle.connect(url(s), MavlinkParams(command_timeout_s=4.0))
        try:
            await v.takeoff(2.0)
            await v.set_velocity(0.5, 0.0, 0.0, 0.0)
            s.stop()  # the autopilot dies mid-flight
            with pytest.raises(VehicleError, match="link lost"):  # flying on it stops at once
                await v.sleep(2.5)  # > link_timeout_s
            with pytest.raises(VehicleError, match="link lost") as err:
                await v.telemetry()
            assert err.value.params["url"] == url(s)
            with pytest.raises(VehicleError) as err:
                await v.set_velocity(0.0, 0.0, 0.0, 0.0)
            assert err.value.action == "set_velocity"
            with pytest.raises(VehicleError):
                await v.land()
        finally:
            await v.close()

    try:
        run(drop())
    finally:
        s.stop()


def test_no_autopilot_and_bad_url() -> None:
    with pytest.raises(ValueError, match="udpin://"):
        MavlinkVehicle("127.0.0.1:14540")
    with pytest.raises(VehicleError, match="no autopilot") as err:
        run(
            MavlinkVehicle.connect(
                f"udpin://127.0.0.1:{free_udp_port()}", MavlinkParams(connect_timeout_s=1.0)
            )
        )
    assert err.value.action == "connect"
    with pytest.raises(ValueError, match="link_timeout_s"):
        MavlinkParams(link_timeout_s=0)

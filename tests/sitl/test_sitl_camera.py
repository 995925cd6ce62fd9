"""A short orbit over ``orbitscan sitl`` (a subprocess on a free port) with MavlinkVehicle: camera
protocol v2 photos, the gimbal through the gimbal manager with its attitude read back, and
frames and photos carrying the vehicle's state at their capture instant.

Low resolution (stills 320x240); the orbit is a few seconds of a 2 m circle, so that the
heading turns ~15 deg/s while the photos are taken and a state taken at the wrong instant
shows.
"""

from __future__ import annotations

import asyncio
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from sitl_helpers import free_udp_port

from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.telemetry import Photo
from orbitscan.io.cameras import find_camera
from orbitscan.io.dataset import DatasetWriter
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle
from orbitscan.vehicles.mavlink.gimbal import gimbal_angles_from_quaternion


@pytest.fixture(scope="module")
def sitl_port() -> Iterator[int]:
    port = free_udp_port()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-m", "orbitscan", "sitl", "--port", str(port)]
    cmd += ["--still-size", "320x240", "--video-fps", "10", "--duration", "300"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        try:
            _, err = proc.communicate(timeout=3.0)  # returns only if the SITL exited at once
            pytest.fail(f"orbitscan sitl exited: {err.decode(errors='replace')[-2000:]}")
        except subprocess.TimeoutExpired:
            pass
        yield port
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _camera_yaw(q: list[float], gimbal_yaw: float) -> float:
    """The body's ENU yaw from a CAMERA_IMAGE_CAPTURED quaternion (camera heading, NED) and
    the gimbal's vehicle-relative yaw (ours, counter-clockwise)."""
    _pitch, yaw_ccw_from_north = gimbal_angles_from_quaternion(tuple(q), 32, 0.0)
    heading_deg = -math.degrees(yaw_ccw_from_north)  # clockwise from north
    return yaw_from_heading_deg(heading_deg) - gimbal_yaw


async def _orbit(port: int) -> dict[str, Any]:
    # generous waits: the SITL renders (its first still builds a renderer) in its own loop,
    # sending nothing meanwhile, and a loaded machine stretches that to seconds
    params = MavlinkParams(connect_timeout_s=60.0, command_timeout_s=30.0, link_timeout_s=30.0)
    v = await MavlinkVehicle.connect(f"udpin://127.0.0.1:{port}", params)
    out: dict[str, Any] = {}
    try:
        cam = await v.camera_info()
        out["camera"] = cam
        await v.takeoff(2.5)
        await v.set_gimbal(math.radians(-30.0))
        out["gimbal_after_set"] = (await v.telemetry()).gimbal_pitch
        # a 2 m circle to the left: 0.5 m/s sideways, 0.25 rad/s counter-clockwise
        await v.set_velocity(0.0, 0.5, 0.0, 0.25)
        await v.sleep(1.5)
        frame = await v.frame()  # video found through VIDEO_STREAM_INFORMATION
        out["frame_age_s"] = (await v.telemetry()).t_s - frame.t_s
        photos: list[Photo] = []
        for _ in range(3):
            photos.append(await v.capture_photo())
            await v.sleep(0.6)
        await v.set_velocity(0.0, 0.0, 0.0, 0.0)
        out["photos"] = photos
        out["captures"] = list(v.captures)
        await v.land()
        out["armed_after_land"] = (await v.telemetry()).armed
    finally:
        await v.close()
    return out


def test_orbit_with_camera_protocol_and_gimbal_feedback(sitl_port: int, tmp_path: Path) -> None:
    r = asyncio.run(_orbit(sitl_port))
    cam = r["camera"]
    assert cam is not None and cam.captures_images and cam.has_video, cam
    # the gimbal: the measured pitch, read back after the command, is at the command
    assert abs(math.degrees(float(r["gimbal_after_set"])) + 30.0) < 1.0
    # a frame is older than the newest telemetry by its capture-to-analysis time
    assert 0.0 <= float(r["frame_age_s"]) < 2.0
    photos = r["photos"]
    captures = r["captures"]
    assert isinstance(photos, list) and isinstance(captures, list)
    assert [c["image_index"] for c in captures] == sorted({c["image_index"] for c in captures})
    assert len(captures) == len(photos) == 3
    scene = load_scene()
    origin = scene.geodetic_origin
    for photo, cap in zip(photos, captures, strict=True):
        assert photo.jpeg is not None and photo.image.shape == (240, 320, 3)
        assert str(cap["file_url"]).startswith("http://127.0.0.1:")
        tel = photo.telemetry
        assert abs(math.degrees(tel.gimbal_pitch) + 30.0) < 1.0  # measured at the capture
        # the state at the capture instant agrees with what the camera reported for it: the
        # newest state would be off by the capture-to-fetch time (~15 deg/s, 0.5 m/s)
        p_cam = enu_from_geodetic(
            np.array([[cap["lat"] / 1e7, cap["lon"] / 1e7, cap["alt"] / 1000.0]]), origin
        )[0]
        # (the camera's report carries the simulator's 2 cm telemetry noise)
        assert np.linalg.norm(p_cam[:2] - tel.position_in_world[:2]) < 0.1
        dyaw = math.remainder(_camera_yaw(cap["q"], tel.gimbal_yaw) - tel.yaw, 2 * math.pi)
        assert abs(math.degrees(dyaw)) < 1.0
    # into the dataset: the camera's JPEG with EXIF GPS and the measured gimbal pitch in XMP
    spec = find_camera(scene.camera)
    with DatasetWriter(tmp_path / "run", camera=spec, origin=origin) as writer:
        path = writer.add(photos[0])
    with Image.open(path) as im:
        gps = im.getexif().get_ifd(0x8825)
        xmp = im.info.get("xmp", b"")
    assert gps, "no GPS EXIF"
    text = xmp.decode() if isinstance(xmp, bytes) else str(xmp)
    found = re.search(r'GimbalPitchDegree="([-+0-9.]+)"', text)
    assert found is not None, text
    assert float(found.group(1)) == pytest.approx(
        math.degrees(photos[0].telemetry.gimbal_pitch), abs=0.006
    )
    assert r["armed_after_land"] is False

"""An unmodified MAVSDK client against `orbitscan sitl` run as a subprocess, in both dialects:
arm, take off, fly offboard (body velocity), then an uploaded mission to its end, which lands
(one flight: ArduCopter, like the SITL, refuses to arm again in LAND or BRAKE); the
camera component (camera protocol v2) takes a photo served over HTTP; the gimbal manager
(gimbal protocol v2) points the gimbal and reports its attitude."""

from __future__ import annotations

import asyncio
import math
import urllib.request
from typing import Any

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.camera import CameraAsync
from mavsdk.asyncio.plugins.gimbal import GimbalAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.gimbal.gimbal import GimbalMode, SendMode
from mavsdk.plugins.offboard.offboard import VelocityBodyYawspeed
from mavsdk.plugins.telemetry.telemetry import FlightMode
from sitl_process import SitlProcess, sitl_process

REL, MISSION_FRAME, NAN = 6, 2, math.nan  # GLOBAL_RELATIVE_ALT_INT, MISSION
WAYPOINT, LAND = 16, 21
CAMERA_COMP = 100


async def _system(sitl: SitlProcess) -> tuple[Mavsdk, Any]:
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    mavsdk = Mavsdk(cfg)
    await mavsdk.__aenter__()
    await mavsdk.add_any_connection(sitl.mavsdk_url)
    system = await mavsdk.first_autopilot(timeout_s=20.0)
    assert system is not None
    return mavsdk, system


async def _until(agen: Any, cond: Any) -> Any:
    async for value in agen:
        if cond(value):
            return value
    return None


async def _disarmed(tel: TelemetryAsync) -> None:
    """Wait for the disarm after a landing (a subscription's first value can be stale)."""
    while await tel.armed():
        await asyncio.sleep(0.2)


def _items(autopilot: str, lat0: float, lon0: float, alt0: float) -> list[MissionItem]:
    """Two waypoints 3 m west and south-west of home, then land; ArduPilot's has home as item
    0 (flown from the air, neither needs a take-off item)."""
    d_lat = 3.0 / 111_320.0
    d_lon = 3.0 / (111_320.0 * math.cos(math.radians(lat0)))

    def at(lat: float, lon: float) -> tuple[int, int]:
        return round(lat * 1e7), round(lon * 1e7)

    items: list[tuple[int, int, float, float, tuple[int, int], float]] = []
    if autopilot == "ardupilot":
        items.append((0, WAYPOINT, 0.0, 0.0, at(lat0, lon0), alt0))  # home, AMSL
    items.append((REL, WAYPOINT, 0.0, 0.5, at(lat0, lon0 - d_lon), 3.0))
    items.append((REL, WAYPOINT, 0.0, 0.5, at(lat0 - d_lat, lon0 - d_lon), 4.0))
    items.append((REL, LAND, 0.0, 0.0, at(lat0 - d_lat, lon0 - d_lon), 0.0))
    return [
        MissionItem(i, frame, cmd, int(i == 0), 1, p1, p2, 0.0, NAN, x, y, z, 0)
        for i, (frame, cmd, p1, p2, (x, y), z) in enumerate(items)
    ]


async def _fly(sitl: SitlProcess, autopilot: str) -> dict[str, Any]:  # long: one flight, in order
    mavsdk, system = await _system(sitl)
    out: dict[str, Any] = {}
    try:
        action, tel = ActionAsync(system), TelemetryAsync(system)
        off, mission = OffboardAsync(system), MissionRawAsync(system)
        await _until(tel.subscribe_health_all_ok(), bool)
        home = await _until(tel.subscribe_home(), lambda h: math.isfinite(h.latitude_deg))
        # the failsafe parameters a pre-flight check reads, in this dialect's names
        param = ParamAsync(system)
        names = ("FS_GCS_ENABLE", "BATT_FS_LOW_ACT", "FS_THR_ENABLE") if autopilot == "ardupilot" else (
            "NAV_DLL_ACT", "COM_LOW_BAT_ACT", "NAV_RCL_ACT"
        )  # fmt: skip
        out["params"] = [await param.get_param_int(n) for n in names]

        # arm, take off, offboard body velocity, back to hold
        await action.set_takeoff_altitude(2.5)
        await action.arm()
        await action.takeoff()
        await _until(tel.subscribe_position(), lambda p: p.relative_altitude_m > 2.2)
        await off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await off.start()
        out["offboard_mode"] = await _until(
            tel.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD
        )
        p0 = (await tel.position_velocity_ned()).position
        await off.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(1.5)
        await off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(1.0)
        p1 = (await tel.position_velocity_ned()).position
        out["offboard_moved_ne"] = (p1.north_m - p0.north_m, p1.east_m - p0.east_m)
        await off.stop()

        # an uploaded mission, started in the air, flown to its end: it lands
        items = _items(autopilot, home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
        await mission.upload_mission(items)
        out["downloaded"] = [(i.command, i.x, i.y) for i in await mission.download_mission()]
        out["uploaded"] = [(i.command, i.x, i.y) for i in items]
        await mission.start_mission()
        heights, seen = [], []
        async for progress in mission.subscribe_mission_progress():
            seen.append(progress.current)
            heights.append((await tel.position()).relative_altitude_m)
            if progress.current == progress.total:
                break
        out["progress"], out["total"], out["heights"] = seen, len(items), heights
        await _disarmed(tel)
        end = await tel.position()
        out["end"] = (end.latitude_deg, end.longitude_deg, end.relative_altitude_m)
        out["last_wp"] = (items[-1].x * 1e-7, items[-1].y * 1e-7)
    finally:
        await mavsdk.__aexit__(None, None, None)
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_flies_offboard_and_a_mission(autopilot: str) -> None:
    with sitl_process("--autopilot", autopilot) as sitl:
        assert ("ArduPilot Copter" if autopilot == "ardupilot" else "as PX4") in sitl.banner
        out = asyncio.run(asyncio.wait_for(_fly(sitl, autopilot), 120.0))
    # the real autopilots' defaults: data link loss / low battery failsafes off, RC loss on
    # (PX4 NAV_RCL_ACT 2 = Return, sent bytewise; ArduPilot FS_THR_ENABLE 1, cast to float)
    assert out["params"] == [0, 0, 1 if autopilot == "ardupilot" else 2]
    assert out["offboard_mode"] == FlightMode.OFFBOARD
    north, east = out["offboard_moved_ne"]  # the default scene starts facing north
    assert 1.0 < north < 2.5 and abs(east) < 0.4
    if autopilot == "ardupilot":  # item 0 is home: ArduPilot keeps its own there
        assert out["downloaded"][1:] == out["uploaded"][1:]
    else:
        assert out["downloaded"] == out["uploaded"]
    # every item reached in order, the first waypoint flown at its height, landed at the end
    assert out["progress"][-1] == out["total"]
    assert out["progress"] == sorted(out["progress"])
    assert max(out["heights"]) > 2.5
    lat, lon, rel = out["end"]
    lat_w, lon_w = out["last_wp"]
    err_m = math.hypot((lat - lat_w) * 111_320.0, (lon - lon_w) * 111_320.0 * math.cos(
        math.radians(lat)))  # fmt: skip
    assert err_m < 1.0 and rel < 0.3


async def _camera_and_gimbal(sitl: SitlProcess) -> dict[str, Any]:
    mavsdk, system = await _system(sitl)
    out: dict[str, Any] = {}
    try:
        cam, gimbal = CameraAsync(system), GimbalAsync(system)
        cameras = await _until(cam.subscribe_camera_list(), lambda c: len(c.cameras) > 0)
        c = cameras.cameras[0]
        out["camera"] = (c.component_id, c.vendor_name, c.horizontal_resolution_px)
        await cam.take_photo(CAMERA_COMP)
        info = await _until(cam.subscribe_capture_info(), lambda i: True)
        out["capture"] = (info.index, info.is_success, info.file_url, info.time_utc_us)
        with urllib.request.urlopen(info.file_url, timeout=10) as r:
            out["jpeg"] = r.read()
        gimbals = await _until(gimbal.subscribe_gimbal_list(), lambda g: len(g.gimbals) > 0)
        gid = gimbals.gimbals[0].gimbal_id
        await gimbal.set_angles(gid, 0.0, -80.0, 30.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE)
        first = await _until(gimbal.subscribe_attitude(), lambda a: True)
        settled = await _until(
            gimbal.subscribe_attitude(),
            lambda a: (
                abs(a.euler_angle_forward.pitch_deg + 80) < 1.0
                and abs(a.euler_angle_forward.yaw_deg - 30) < 1.0
            ),
        )
        out["gimbal"] = (first.euler_angle_forward.pitch_deg, settled.euler_angle_forward)
    finally:
        await mavsdk.__aexit__(None, None, None)
    return out


def test_mavsdk_camera_photo_and_gimbal_attitude() -> None:
    import cv2
    import numpy as np

    with sitl_process("--autopilot", "px4", "--still-size", "400x300") as sitl:
        out = asyncio.run(asyncio.wait_for(_camera_and_gimbal(sitl), 60.0))
        http = sitl.http
    assert out["camera"] == (CAMERA_COMP, "orbitscan", 400)
    index, ok, url, t_utc_us = out["capture"]
    assert index == 0 and ok and url == f"{http}/images/IMG_0001.jpg" and t_utc_us > 1.6e15
    image = cv2.imdecode(np.frombuffer(out["jpeg"], np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (300, 400, 3) and image.std() > 5  # a rendered scene, not a blank
    first_pitch, settled = out["gimbal"]
    assert first_pitch > -79.0  # the gimbal moves at its rate; the status shows it on the way
    assert settled.pitch_deg == pytest.approx(-80, abs=1) and settled.yaw_deg == pytest.approx(
        30, abs=1
    )

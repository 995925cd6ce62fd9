"""Following a mission the vehicle flies on its own: progress events, and each photo the
MAVLink camera announces (CAMERA_IMAGE_CAPTURED) fetched from its URL and written to a run
folder with EXIF/XMP and the side files (io/dataset.py), until the mission ends and the vehicle
has landed."""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.mission_link.link import MissionLink
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.geodesy import enu_from_geodetic
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.telemetry import Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.io.dataset import DatasetWriter
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.fetch import fetch_photo_async
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["FollowResult", "follow_mission", "photo_from_capture"]

Event = dict[str, Any]


@dataclass(frozen=True, kw_only=True, slots=True)
class FollowResult:
    """How a followed mission ended: items done of total, photos written, landed or not."""

    current: int
    total: int
    photos: int
    landed: bool
    reason: str


def photo_from_capture(
    info: Any, jpeg: bytes, *, origin: GeodeticOrigin, camera: Any, t0_utc_us: int
) -> Photo:
    """A Photo (telemetry in the local ENU frame of ``origin``) from MAVSDK's CaptureInfo: the
    camera's position and attitude at exposure (heading clockwise from north, pitch up)."""
    import cv2

    bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise VehicleError("the photo is not a JPEG", action="fetch photo",
                           params={"url": info.file_url})  # fmt: skip
    image = np.ascontiguousarray(bgr[:, :, ::-1], dtype=np.uint8)
    pos, att = info.position, info.attitude_euler_angle
    p = enu_from_geodetic([[pos.latitude_deg, pos.longitude_deg, pos.absolute_altitude_m]], origin)
    tel = Telemetry(
        t_s=(int(info.time_utc_us) - t0_utc_us) * 1e-6,
        position_in_world=np.asarray(p[0], float),
        velocity_in_world=np.zeros(3),
        yaw=yaw_from_heading_deg(float(att.yaw_deg)),  # the camera's heading (gimbal yaw in it)
        gimbal_pitch=math.radians(float(att.pitch_deg)),
        height_agl_m=float(pos.relative_altitude_m),
        armed=True,
        in_air=True,
    )
    h, w = image.shape[:2]
    return Photo(
        image=image,
        t_s=tel.t_s,
        intrinsics=camera.intrinsics.scaled(w, h),
        telemetry=tel,
        exposure_s=camera.shutter_s,
        jpeg=jpeg,
    )


async def _camera_spec(link: MissionLink, camera_key: str | None) -> Any:
    """The camera's spec: ``camera_key``, or the SITL camera's own ("SITL <key>")."""
    if camera_key is not None:
        return find_camera(camera_key)
    from mavsdk.asyncio.plugins.camera import CameraAsync

    with contextlib.suppress(Exception):
        cams = await asyncio.wait_for(_first_nonempty(CameraAsync(link.system)), 5.0)
        model = str(cams.cameras[0].model_name)
        if model.startswith("SITL "):
            return find_camera(model[5:])
    raise ValueError("the camera's model is not in the camera database; give --camera KEY")


async def _first_nonempty(cam: Any) -> Any:
    async for cams in cam.subscribe_camera_list():
        if cams.cameras:
            return cams
    return None


async def follow_mission(  # long: one loop over the progress, photo and landing streams
    link: MissionLink,
    *,
    run_dir: Path | None,
    camera_key: str | None = None,
    on_event: Callable[[Event], None] = lambda e: None,
    timeout_s: float = 3600.0,
    land_timeout_s: float = 120.0,
) -> FollowResult:
    """Follow the mission until it is done and the vehicle has disarmed (or ``timeout_s``);
    photos go to ``run_dir`` (none kept without one)."""
    from mavsdk.asyncio.plugins.camera import CameraAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    tel, mission = TelemetryAsync(link.system), link.mission
    await link.learn_total()
    home = await asyncio.wait_for(_home(tel), 10.0)
    origin = GeodeticOrigin(lat_deg=home[0], lon_deg=home[1], alt_m=home[2])
    sink = _PhotoSink(link, run_dir, camera_key, origin)
    photos: list[Any] = []
    state = {"current": 0, "total": 0}

    async def progress() -> None:
        async for pr in mission.subscribe_mission_progress():
            if (pr.current, pr.total) != (state["current"], state["total"]):
                state.update(current=int(pr.current), total=int(pr.total))
                on_event({"event": "progress", "current": pr.current, "total": pr.total})

    async def captures() -> None:
        async for info in CameraAsync(link.system).subscribe_capture_info():
            photos.append(info)

    tasks = [asyncio.create_task(progress()), asyncio.create_task(captures())]
    t_end = time.monotonic() + timeout_s
    landed, reason, done_at = False, "timeout", math.inf
    try:
        while time.monotonic() < t_end:
            while photos:
                on_event(await sink.store(photos.pop(0)))
            finished = state["total"] > 0 and state["current"] >= state["total"]
            armed = await tel.armed()
            if finished and not armed:
                landed, reason = True, "mission done, landed"
                break
            if finished and math.isinf(done_at):
                done_at = time.monotonic()
                on_event(
                    {"event": "finished", "current": state["current"], "total": state["total"]}
                )
            if finished and time.monotonic() - done_at > land_timeout_s:
                reason = f"mission done; still armed {land_timeout_s:g} s later (holding?)"
                break
            await asyncio.sleep(0.2)
        await asyncio.sleep(0.5)  # a photo announced at the very end
        while photos:
            on_event(await sink.store(photos.pop(0)))
    finally:
        for task in tasks:
            task.cancel()
        sink.close()
    return FollowResult(
        current=state["current"], total=state["total"], photos=sink.count, landed=landed,
        reason=reason,
    )  # fmt: skip


async def _home(tel: Any) -> tuple[float, float, float]:
    async for h in tel.subscribe_home():
        if math.isfinite(h.latitude_deg) and math.isfinite(h.absolute_altitude_m):
            return float(h.latitude_deg), float(h.longitude_deg), float(h.absolute_altitude_m)
    raise VehicleError("no home position", action="follow")


class _PhotoSink:
    """Fetches the announced photos and writes them; the run folder is opened at the first."""

    def __init__(
        self, link: MissionLink, run_dir: Path | None, camera_key: str | None, origin: Any
    ) -> None:
        self.link, self.run_dir, self.camera_key, self.origin = link, run_dir, camera_key, origin
        self.writer: DatasetWriter | None = None
        self.t0_utc_us = 0

    @property
    def count(self) -> int:
        return 0 if self.writer is None else self.writer.count

    async def store(self, info: Any) -> Event:
        """Fetch one announced photo and write it; the event says where it went."""
        event: Event = {
            "event": "photo", "index": int(info.index), "ok": bool(info.is_success),
            "url": str(info.file_url), "lat": info.position.latitude_deg,
            "lon": info.position.longitude_deg, "rel_alt_m": info.position.relative_altitude_m,
        }  # fmt: skip
        if self.run_dir is None or not info.is_success:
            return event
        if self.writer is None:
            spec = await _camera_spec(self.link, self.camera_key)
            self.t0_utc_us = int(info.time_utc_us)
            start = datetime.fromtimestamp(self.t0_utc_us * 1e-6, UTC)
            self.writer = DatasetWriter(
                self.run_dir, camera=spec, origin=self.origin, start_utc=start
            )
        jpeg = await fetch_photo_async(str(info.file_url), MavlinkParams())
        photo = photo_from_capture(
            info, jpeg, origin=self.origin, camera=self.writer.camera, t0_utc_us=self.t0_utc_us
        )
        event["file"] = str(self.writer.add(photo))
        return event

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

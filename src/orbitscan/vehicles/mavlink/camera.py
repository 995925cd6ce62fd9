"""Still photos over MAVLink: the camera protocol v2 client, or the newest video frame with
``MavlinkParams.stills_from_video``.

Camera protocol v2 (https://mavlink.io/en/services/camera.html), through MAVSDK's MavlinkDirect
plugin so that every field of the messages is read:

- discovery: a HEARTBEAT of type MAV_TYPE_CAMERA from a component of the autopilot's system
  (MAV_COMP_ID_CAMERA.. first), then MAV_CMD_REQUEST_MESSAGE(CAMERA_INFORMATION) to it: its model,
  resolution and flags (CAPTURE_IMAGE, HAS_VIDEO_STREAM). With a video stream and no
  ``video_url``, VIDEO_STREAM_INFORMATION gives the stream's URI for video.py.
- a photo: MAV_CMD_IMAGE_START_CAPTURE (one image, a sequence number in param4 so that a
  re-sent command is not shot twice), then the CAMERA_IMAGE_CAPTURED from that component with an
  ``image_index`` above the last one seen and a capture time not before the request; when it
  does not come, REQUEST_MESSAGE(CAMERA_IMAGE_CAPTURED, index) asks for it again (lost on the
  radio). A failed ``capture_result`` or no ``file_url`` is an error.
- the file: fetched from ``file_url`` (http/https only, a size cap, a deadline that ends the
  download: :func:`orbitscan.vehicles.mavlink.fetch.fetch_photo_async`; or ``mftp://`` over
  MAVLink FTP, mftp.py), decoded in an executor.
- the photo's telemetry is the vehicle's state at the capture's ``time_boot_ms`` (the history
  of video.py), with the gimbal angles measured then (gimbal.py); the dataset's EXIF/XMP come
  from it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.telemetry import Photo
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.mavlink.video import MavlinkVideo

__all__ = ["CameraInfo", "CameraTiming", "MavlinkCamera"]

log = logging.getLogger(__name__)

_REQUEST_MESSAGE = 512
_IMAGE_START_CAPTURE = 2000
_CAMERA_INFORMATION = 259
_CAMERA_IMAGE_CAPTURED = 263
_VIDEO_STREAM_INFORMATION = 269
_MAV_TYPE_CAMERA = 30
_CAP_CAPTURE_IMAGE = 2
_CAP_HAS_VIDEO_STREAM = 256
_MAV_RESULTS = {
    1: "temporarily rejected",
    2: "denied",
    3: "unsupported",
    4: "failed",
    5: "in progress",
}
_VIDEO_SCHEMES = ("http://", "https://", "rtsp://", "rtsps://", "rtspt://", "udp://", "tcp://")


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraTiming:
    """How long the camera protocol client waits."""

    discover_s: float = 3.0  # a camera heartbeat and its CAMERA_INFORMATION
    capture_s: float = 8.0  # the request to its CAMERA_IMAGE_CAPTURED (then asked once more)
    fetch_s: float = 20.0  # the file's download, whole

    def __post_init__(self) -> None:
        for name in ("discover_s", "capture_s", "fetch_s"):
            value = getattr(self, name)
            if not 0 < value <= 300:
                raise ValueError(f"CameraTiming.{name} must be in (0, 300] s, got {value!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraInfo:
    """What CAMERA_INFORMATION said about a camera component."""

    component_id: int
    model: str
    resolution: tuple[int, int]  # (width, height) px of its stills, (0, 0) when not given
    flags: int
    # its lens and sensor (focal_length, sensor_size_h/v, mm) as pinhole intrinsics at its
    # still resolution; None when it did not give them all
    intrinsics: CameraIntrinsics | None = None

    @property
    def captures_images(self) -> bool:
        return bool(self.flags & _CAP_CAPTURE_IMAGE)

    @property
    def has_video(self) -> bool:
        return bool(self.flags & _CAP_HAS_VIDEO_STREAM)


def _lens(f: dict[str, Any], resolution: tuple[int, int]) -> CameraIntrinsics | None:
    """Pinhole intrinsics from CAMERA_INFORMATION's focal length and sensor size (mm) at the
    still resolution (principal point at the centre); None when a value is missing or absurd."""
    try:
        focal = float(f.get("focal_length", 0.0))
        sw, sh = float(f.get("sensor_size_h", 0.0)), float(f.get("sensor_size_v", 0.0))
        return CameraIntrinsics.from_sensor(
            sensor_width_mm=sw, sensor_height_mm=sh, focal_mm=focal,
            width_px=resolution[0], height_px=resolution[1],
        )  # fmt: skip
    except (TypeError, ValueError):
        return None


def _text(value: Any) -> str:
    """A MAVLink char/uint8 array field as text (MavlinkDirect gives a string or a list)."""
    if isinstance(value, str):
        return value.split("\x00", 1)[0]
    if isinstance(value, list):
        return bytes(int(v) & 0xFF for v in value).split(b"\x00", 1)[0].decode("utf-8", "replace")
    return ""


class MavlinkCamera(MavlinkVideo):
    """``capture_photo()``: camera protocol v2, or the newest video frame."""

    camera_timing = CameraTiming()

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        super().__init__(url, params)
        self._camera_ids: list[int] = []  # components that sent a camera heartbeat
        self._camera: CameraInfo | None = None
        self._ftp: Any = None  # MAVSDK's Ftp plugin, made at the first mftp:// photo
        self._messages: dict[str, deque[tuple[int, dict[str, Any]]]] = {
            name: deque(maxlen=256)
            for name in ("CAMERA_INFORMATION", "CAMERA_IMAGE_CAPTURED", "VIDEO_STREAM_INFORMATION")
        }
        self._arrived = asyncio.Event()
        self._last_index = -1  # the newest CAMERA_IMAGE_CAPTURED image_index matched
        self._capture_seq = 0
        self.captures: list[dict[str, Any]] = []  # every matched capture (for logs, benchmarks)
        self.photo_boot_s: list[float] = []  # each photo's capture instant, vehicle boot clock

    # --- listening -------------------------------------------------------------------------
    async def _connect(self) -> None:
        await super()._connect()
        self._tasks.append(asyncio.create_task(self._watch_heartbeats()))
        for name in self._messages:
            self._tasks.append(asyncio.create_task(self._keep(name)))

    async def _watch_heartbeats(self) -> None:
        async for m in self._direct.subscribe_message("HEARTBEAT"):
            if m.component_id in self._camera_ids or m.component_id == 1:
                continue
            try:
                kind = int(json.loads(m.fields_json).get("type", -1))
            except (TypeError, ValueError):
                continue
            if kind == _MAV_TYPE_CAMERA:
                self._camera_ids.append(int(m.component_id))
                self._camera_ids.sort()

    async def _keep(self, name: str) -> None:
        async for m in self._direct.subscribe_message(name):
            try:
                fields = json.loads(m.fields_json)
            except (TypeError, ValueError):
                continue
            self._messages[name].append((int(m.component_id), fields))
            self._arrived.set()

    async def _wait_message(
        self, name: str, comp: int, match: Any, timeout_s: float
    ) -> dict[str, Any] | None:
        """The first kept ``name`` from ``comp`` for which ``match(fields)``; None on timeout."""
        t_end = time.monotonic() + timeout_s
        while True:
            for c, fields in self._messages[name]:
                if c == comp and match(fields):
                    return fields
            left = t_end - time.monotonic()
            if left <= 0:
                return None
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), timeout=min(left, 0.2))
            self._check_link(f"wait for {name}")

    async def _command(self, action: str, comp: int, command: int, *values: float) -> None:
        """COMMAND_LONG to ``comp``; a result other than ACCEPTED is a VehicleError."""
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        sysid = await self._system.get_system_id()
        fields: dict[str, Any] = {
            "target_system": sysid,
            "target_component": comp,
            "command": command,
            "confirmation": 0,
        }
        for i in range(7):
            fields[f"param{i + 1}"] = float(values[i]) if i < len(values) else 0.0
        cmd = MavlinkMessage(
            message_name="COMMAND_LONG",
            target_system_id=sysid,
            target_component_id=comp,
            fields_json=json.dumps(fields),
        )
        direct = self._direct
        params = {"component": comp, "command": command}
        ack = await self._call(action, lambda: direct.send_command(cmd), params)
        result = json.loads(ack.fields_json or "{}").get("result")
        if result != 0:
            why = _MAV_RESULTS.get(result, f"MAV_RESULT {result}")
            raise VehicleError(f"the camera answered: {why}", action=action, params=params)

    # --- discovery ---------------------------------------------------------------------------
    async def camera_info(self) -> CameraInfo | None:
        """The camera component (camera protocol v2), None when the vehicle has none."""
        if self._camera is not None:
            return self._camera
        t_end = time.monotonic() + self.camera_timing.discover_s
        while not self._camera_ids and time.monotonic() < t_end:
            await asyncio.sleep(0.05)
        for comp in list(self._camera_ids):
            try:
                await self._command(
                    "camera information", comp, _REQUEST_MESSAGE, _CAMERA_INFORMATION
                )
            except VehicleError as exc:
                log.info("camera component %d: %s", comp, exc)
                continue
            left = max(t_end - time.monotonic(), 1.0)
            f = await self._wait_message("CAMERA_INFORMATION", comp, lambda _: True, left)
            if f is None:
                continue
            resolution = (int(f.get("resolution_h", 0)), int(f.get("resolution_v", 0)))
            self._camera = CameraInfo(
                component_id=comp,
                model=_text(f.get("model_name")),
                resolution=resolution,
                flags=int(f.get("flags", 0)),
                intrinsics=_lens(f, resolution),
            )
            log.info("camera component %d: %s", comp, self._camera)
            return self._camera
        return None

    def _reported_intrinsics(self) -> CameraIntrinsics | None:
        return self._camera.intrinsics if self._camera is not None else None

    async def _discover_video_url(self) -> str | None:
        cam = await self.camera_info()
        if cam is None or not cam.has_video:
            return None
        comp = cam.component_id
        await self._command("video stream", comp, _REQUEST_MESSAGE, _VIDEO_STREAM_INFORMATION)
        f = await self._wait_message(
            "VIDEO_STREAM_INFORMATION", comp, lambda _: True, self.camera_timing.discover_s
        )
        uri = _text(f.get("uri")) if f is not None else ""
        if not uri.startswith(_VIDEO_SCHEMES):
            log.warning("camera %d reports no usable video URI (%r)", comp, uri)
            return None
        return uri

    # --- photos ------------------------------------------------------------------------------
    async def capture_photo(self) -> Photo:
        """A still: the camera component's (camera protocol v2), or with ``stills_from_video``
        the newest video frame (at the video's resolution).

        The vehicle flies on its setpoint meanwhile, fenced, for at most
        ``MavlinkParams.photo_hold_s`` (offboard.py ``_flying_during``)."""
        self._check_link("capture_photo")
        return await self._flying_during(
            "capture_photo", self._take_photo(), self.params.photo_hold_s
        )

    async def _take_photo(self) -> Photo:
        if self.params.stills_from_video:
            vf = await self._next_video_frame("capture_photo")
            frame = await self._frame_from(vf)
            self.photo_boot_s.append(self._capture_boot_s(vf))
            spec = find_camera(self.params.camera)
            return Photo(
                image=frame.image,
                t_s=frame.t_s,
                intrinsics=frame.intrinsics,
                telemetry=frame.telemetry,
                exposure_s=spec.shutter_s,
            )
        cam = await self.camera_info()
        if cam is None or not cam.captures_images:
            raise VehicleError(
                "no MAVLink camera on this vehicle (no component speaks the camera protocol "
                "v2 and takes images); stills need one, or --stills-from-video with a video URL",
                action="capture_photo",
                params={"url": self.url},
            )
        capture = await self._capture_image(cam)
        data = await self._fetch(str(capture["file_url"]))
        photo = await self._photo(capture, data)
        self.photo_boot_s.append(float(capture["time_boot_ms"]) / 1000.0)
        return photo

    async def _capture_image(self, cam: CameraInfo) -> dict[str, Any]:
        """Trigger one image and return its CAMERA_IMAGE_CAPTURED fields (matched)."""
        comp = cam.component_id
        self._capture_seq += 1
        asked_boot_s = self._boot_now()
        after = self._last_index

        def ours(f: dict[str, Any]) -> bool:
            t = float(f.get("time_boot_ms", 0)) / 1000.0
            return int(f.get("image_index", -1)) > after and not t < asked_boot_s - 0.5

        await self._command(
            "capture_photo", comp, _IMAGE_START_CAPTURE, 0.0, 0.0, 1.0, float(self._capture_seq)
        )
        timing = self.camera_timing
        f = await self._wait_message("CAMERA_IMAGE_CAPTURED", comp, ours, timing.capture_s)
        if f is None:  # lost on the way: ask for the next index again (best effort: a
            # camera that has not shot it yet denies the request, and the wait goes on)
            try:
                await self._command(
                    "capture_photo", comp, _REQUEST_MESSAGE, _CAMERA_IMAGE_CAPTURED, after + 1
                )
            except VehicleError as exc:
                log.info("camera %d: CAMERA_IMAGE_CAPTURED %d re-request: %s", comp, after + 1, exc)
            f = await self._wait_message("CAMERA_IMAGE_CAPTURED", comp, ours, timing.capture_s)
        if f is None:
            seen = [
                (g.get("image_index"), g.get("time_boot_ms"))
                for c, g in self._messages["CAMERA_IMAGE_CAPTURED"]
                if c == comp
            ]
            raise VehicleError(
                f"no CAMERA_IMAGE_CAPTURED within {2 * timing.capture_s:.0f} s",
                action="capture_photo",
                params={
                    "component": comp,
                    "after_index": after,
                    "asked_boot_s": round(asked_boot_s, 3),
                    "seen (index, time_boot_ms)": seen[-5:],
                },
            )
        self._last_index = int(f["image_index"])
        url = _text(f.get("file_url"))
        if int(f.get("capture_result", 0)) != 1 or not url:
            raise VehicleError(
                f"the camera reports a failed capture (result {f.get('capture_result')}, "
                f"url {url!r})",
                action="capture_photo",
                params={"component": comp, "image_index": self._last_index},
            )
        capture = {**f, "file_url": url, "asked_boot_s": asked_boot_s}
        self.captures.append(capture)
        return capture

    async def _fetch(self, url: str) -> bytes:
        """The photo file: over MAVLink FTP for an ``mftp://`` URL (mftp.py), else HTTP."""
        if url.startswith("mftp://"):
            from mavsdk.asyncio.plugins.ftp import FtpAsync

            from orbitscan.vehicles.mavlink.mftp import fetch_mftp

            if self._ftp is None:
                self._ftp = FtpAsync(self._system)
            comp = self._camera.component_id if self._camera is not None else 100
            return await fetch_mftp(self._ftp, url, self.params, comp)
        from orbitscan.vehicles.mavlink.fetch import fetch_photo_async

        return await fetch_photo_async(url, self.params)

    async def _photo(self, capture: dict[str, Any], data: bytes) -> Photo:
        """The fetched file as a Photo with the state at its capture instant."""
        import cv2

        def decode() -> np.ndarray | None:
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                return None
            return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)

        image = await asyncio.get_running_loop().run_in_executor(None, decode)
        if image is None:
            raise VehicleError(
                "cannot decode the photo",
                action="capture_photo",
                params={"url": capture["file_url"]},
            )
        now = await self.telemetry()
        tel = self._telemetry_at(float(capture["time_boot_ms"]) / 1000.0, now)
        h, w = image.shape[:2]
        spec = find_camera(self.params.camera)
        lens = self._reported_intrinsics() or spec.intrinsics
        return Photo(
            image=image,
            t_s=tel.t_s,
            intrinsics=lens.scaled(w, h),
            telemetry=tel,
            exposure_s=spec.shutter_s,
            jpeg=data,
        )

"""The MAVLink backend: a PX4 (or ArduPilot) drone behind the Vehicle protocol, through MAVSDK 4.

Conventions are converted here and nowhere else: MAVLink speaks NED/FRD, degrees and clockwise
yaw; the rest of orbitscan speaks ENU/FLU, radians and counter-clockwise yaw.

- world frame: the autopilot's local NED origin, turned into ENU (x east = NED y, y north = NED
  x, z up = -NED z). ``height_agl_m`` is the height above home.
- ``set_velocity`` -> offboard ``VelocityBodyYawspeed`` (forward, right = -left, down = -up,
  ``yawspeed_deg_s`` = -deg(CCW yaw rate)); offboard mode is started on the first setpoint.
- ``send_stick`` is the DJI call (``yaw`` clockwise, ``roll`` to the right), held on the wall
  clock, then a zero setpoint until the drone has stopped.
- ``set_gimbal`` -> COMMAND_LONG MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW through MAVSDK's
  MavlinkDirect plugin (gimbal yaw relative to the vehicle, clockwise in MAVLink).
  ``Telemetry.gimbal_pitch``/``gimbal_yaw`` are the last *commanded* angles.
- ``frames()``/``frame()`` read a video URL with OpenCV (RTSP, HTTP MJPEG, a file); without one
  they raise :class:`VehicleError`. ``capture_photo`` needs a MAVLink camera-protocol camera
  whose capture reports an http(s) or file URL; otherwise it raises :class:`VehicleError`.

Every await on the autopilot has a timeout; failures raise ``VehicleError(action, params)``.
A link counts as lost when no finite position arrived for ``link_timeout_s`` (NaN/inf dropped).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
import urllib.request
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.telemetry import Frame, Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.video_reader import VideoReader

__all__ = [
    "MavlinkParams",
    "MavlinkVehicle",
    "body_frd_from_flu",
    "enu_from_ned",
]

log = logging.getLogger(__name__)

T = TypeVar("T")

_DO_GIMBAL_MANAGER_PITCHYAW = 1000


@dataclass(frozen=True, kw_only=True, slots=True)
class MavlinkParams:
    """Timeouts and options of the MAVLink backend."""

    connect_timeout_s: float = 15.0  # first autopilot heartbeat and first position
    command_timeout_s: float = 6.0  # MAVSDK retries a command ~3 times over ~2 s
    link_timeout_s: float = 2.0  # no position telemetry for this long = link lost
    takeoff_tolerance_m: float = 0.3
    settle_speed_m_s: float = 0.1  # send_stick returns when slower than this
    settle_timeout_s: float = 8.0
    gimbal_settle_s: float = 0.5  # no gimbal attitude feedback is read: wait this long
    video_url: str | None = None  # anything cv2.VideoCapture opens
    video_intrinsics: CameraIntrinsics | None = None  # default: `camera` scaled to the video
    camera: str = "phantom4pro"  # camera database name for default intrinsics
    stills_from_video: bool = False  # capture_photo grabs the newest video frame instead

    def __post_init__(self) -> None:
        for name in (
            "connect_timeout_s",
            "command_timeout_s",
            "link_timeout_s",
            "settle_timeout_s",
        ):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        if self.takeoff_tolerance_m <= 0 or self.settle_speed_m_s <= 0:
            raise ValueError("takeoff_tolerance_m and settle_speed_m_s must be > 0")
        if self.gimbal_settle_s < 0:
            raise ValueError(f"gimbal_settle_s must be >= 0, got {self.gimbal_settle_s}")


_NED = ("north_m", "east_m", "down_m")
_NEEDS_FINITE = {  # per stream, the fields telemetry() reads
    "pv": tuple(f"position.{f}" for f in _NED) + tuple(f"velocity.{f}_s" for f in _NED),
    "attitude": ("roll_deg", "pitch_deg", "yaw_deg"),
    "battery": ("remaining_percent",),
}


def _finite_fields(name: str, value: Any) -> bool:  # False: a field read is NaN/inf/missing
    for path in _NEEDS_FINITE.get(name, ()):
        x: Any = value
        for part in path.split("."):
            x = getattr(x, part, None)
        if not isinstance(x, (int, float)) or not math.isfinite(x):
            return False
    return True


def enu_from_ned(north: float, east: float, down: float) -> np.ndarray:
    """A NED vector as ENU.

    >>> enu_from_ned(1.0, 2.0, 3.0).tolist()
    [2.0, 1.0, -3.0]
    """
    return np.array([east, north, -down], dtype=float)


def body_frd_from_flu(
    forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
) -> tuple[float, float, float, float]:
    """FLU velocities and CCW yaw rate -> (forward, right, down m/s, clockwise yaw rate deg/s).

    >>> body_frd_from_flu(1.0, 0.5, 0.2, math.radians(10.0))
    (1.0, -0.5, -0.2, -10.0)
    """
    return (
        float(forward_m_s),
        -float(left_m_s),
        -float(up_m_s),
        round(-math.degrees(yaw_rate_rad_s), 9),
    )


class MavlinkVehicle:
    """A MAVLink autopilot (PX4 first, ArduPilot through the same MAVSDK calls) as a Vehicle.

    Build with :meth:`connect`::

        vehicle = await MavlinkVehicle.connect("udpin://0.0.0.0:14540")
        await vehicle.takeoff(3.0)
        await vehicle.set_velocity(1.0, 0.0, 0.0, 0.0)  # 1 m/s forward
        await vehicle.land()
        await vehicle.close()
    """

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        if "://" not in url:
            raise ValueError(
                f"connection URL {url!r}: give e.g. udpin://0.0.0.0:14540, "
                "tcpout://HOST:5760 or serial:///dev/ttyUSB0:57600"
            )
        self.url = url
        self.params = params or MavlinkParams()
        self._mavsdk: Any = None
        self._system: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._telemetry: Any = None
        self._direct: Any = None
        self._tasks: list[asyncio.Task[None]] = []
        self._latest: dict[str, Any] = {}
        self._last_position_wall = -math.inf
        self._t0 = time.monotonic()
        self._offboard_active = False
        self._gimbal = (0.0, 0.0)
        self._capture: VideoReader | None = None
        self._video_seq = 0
        self._closed = False

    # --- connection ------------------------------------------------------------------------
    @classmethod
    async def connect(cls, url: str, params: MavlinkParams | None = None) -> MavlinkVehicle:
        """Connect, wait for an autopilot and its first position telemetry."""
        vehicle = cls(url, params)
        try:
            await vehicle._connect()
        except BaseException:
            await vehicle.close()
            raise
        return vehicle

    async def _connect(self) -> None:
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkError
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        p = self.params
        where = {"url": self.url}
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self._mavsdk = Mavsdk(config)
        try:
            await asyncio.wait_for(
                self._mavsdk.add_any_connection(self.url), timeout=p.connect_timeout_s
            )
        except (MavsdkError, TimeoutError) as exc:
            raise VehicleError(
                f"cannot open the link: {exc}", action="connect", params=where
            ) from exc
        system = await self._mavsdk.first_autopilot(timeout_s=p.connect_timeout_s)
        if system is None:
            raise VehicleError(
                f"no autopilot heartbeat within {p.connect_timeout_s} s",
                action="connect",
                params=where,
            )
        self._system = system
        self._action = ActionAsync(system)
        self._offboard = OffboardAsync(system)
        self._telemetry = TelemetryAsync(system)
        self._direct = MavlinkDirectAsync(system)
        self._t0 = time.monotonic()
        tel = self._telemetry
        streams: dict[str, Callable[[], AsyncIterator[Any]]] = {
            "pv": tel.subscribe_position_velocity_ned,
            "position": tel.subscribe_position,
            "attitude": tel.subscribe_attitude_euler,
            "rates": tel.subscribe_attitude_angular_velocity_body,
            "battery": tel.subscribe_battery,
            "armed": tel.subscribe_armed,
            "in_air": tel.subscribe_in_air,
        }
        for name, subscribe in streams.items():
            self._tasks.append(asyncio.create_task(self._follow(name, subscribe)))
        t_end = time.monotonic() + p.connect_timeout_s
        while "pv" not in self._latest or "attitude" not in self._latest:
            if time.monotonic() > t_end:
                raise VehicleError(
                    f"no position/attitude telemetry within {p.connect_timeout_s} s",
                    action="connect",
                    params=where,
                )
            await asyncio.sleep(0.05)

    async def _follow(self, name: str, subscribe: Callable[[], AsyncIterator[Any]]) -> None:
        async for value in subscribe():
            if not _finite_fields(name, value):
                continue  # the last good value stays; a NaN position never refreshes the link
            self._latest[name] = value
            if name == "pv":
                self._last_position_wall = time.monotonic()

    def _check_link(self, action: str, params: dict[str, Any] | None = None) -> None:
        if self._closed or self._system is None:
            raise VehicleError("vehicle is closed", action=action, params=params)
        age = time.monotonic() - self._last_position_wall
        if age > self.params.link_timeout_s:
            raise VehicleError(
                f"link lost: no telemetry for {age:.1f} s (limit {self.params.link_timeout_s} s)",
                action=action,
                params={**(params or {}), "url": self.url},
            )

    async def _call(
        self,
        action: str,
        make: Callable[[], Awaitable[T]],
        params: dict[str, Any] | None = None,
        timeout_s: float | None = None,
    ) -> T:
        """Await one MAVSDK call with a timeout; every failure becomes a VehicleError."""
        from mavsdk.asyncio import MavsdkError

        self._check_link(action, params)
        timeout = self.params.command_timeout_s if timeout_s is None else timeout_s
        try:
            return await asyncio.wait_for(make(), timeout=timeout)
        except TimeoutError:
            raise VehicleError(
                f"no answer within {timeout} s", action=action, params=params
            ) from None
        except MavsdkError as exc:
            raise VehicleError(str(exc), action=action, params=params) from exc

    async def _wait_until(
        self, action: str, done: Callable[[], bool], timeout_s: float, what: str
    ) -> None:
        t_end = time.monotonic() + timeout_s
        while not done():
            self._check_link(action)
            if time.monotonic() > t_end:
                raise VehicleError(f"{what} within {timeout_s:.0f} s", action=action)
            await asyncio.sleep(0.05)

    # --- state -----------------------------------------------------------------------------
    def _height_m(self) -> float:
        pos = self._latest.get("position")
        if pos is not None and math.isfinite(pos.relative_altitude_m):
            return float(pos.relative_altitude_m)
        pv = self._latest["pv"]
        return float(-pv.position.down_m)

    def _speed_m_s(self) -> float:
        v = self._latest["pv"].velocity
        return math.sqrt(v.north_m_s**2 + v.east_m_s**2 + v.down_m_s**2)

    def _armed(self) -> bool:
        return bool(self._latest.get("armed", False))

    async def telemetry(self) -> Telemetry:
        self._check_link("telemetry")
        pv = self._latest["pv"]
        att = self._latest["attitude"]
        rates = self._latest.get("rates")
        battery = self._latest.get("battery")
        frac = 1.0
        if battery is not None and math.isfinite(battery.remaining_percent):
            # MAVSDK >= 2 reports percent; older releases a fraction.
            frac = battery.remaining_percent / (100.0 if battery.remaining_percent > 1.0 else 1.0)
        yaw_rate = 0.0
        if rates is not None and math.isfinite(rates.yaw_rad_s):
            yaw_rate = -float(rates.yaw_rad_s)  # FRD z down -> FLU z up
        return Telemetry(
            t_s=time.monotonic() - self._t0,
            position_in_world=enu_from_ned(
                pv.position.north_m, pv.position.east_m, pv.position.down_m
            ),
            velocity_in_world=enu_from_ned(
                pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s
            ),
            yaw=yaw_from_heading_deg(float(att.yaw_deg)),
            pitch=math.radians(att.pitch_deg),  # FRD pitch: nose up positive, as in FLU
            roll=math.radians(att.roll_deg),  # right wing down positive in both
            yaw_rate=yaw_rate,
            gimbal_pitch=self._gimbal[0],
            gimbal_yaw=self._gimbal[1],
            height_agl_m=self._height_m(),
            battery_frac=float(min(max(frac, 0.0), 1.0)),
            armed=self._armed(),
            in_air=bool(self._latest.get("in_air", False)),
        )

    # --- motion ----------------------------------------------------------------------------
    async def takeoff(self, height_m: float) -> None:
        params = {"height_m": height_m}
        if not 0.5 <= height_m <= 500:
            raise VehicleError("height must be in [0.5, 500] m", action="takeoff", params=params)
        act = self._action
        await self._call("takeoff", lambda: act.set_takeoff_altitude(float(height_m)), params)
        if not self._armed():
            await self._call("arm", act.arm, params)
        await self._call("takeoff", act.takeoff, params)
        self._offboard_active = False
        tol = self.params.takeoff_tolerance_m

        def reached() -> bool:
            v = self._latest["pv"].velocity
            return self._height_m() >= height_m - tol and abs(v.down_m_s) < 0.3

        await self._wait_until(
            "takeoff", reached, 30.0 + height_m / 1.0, f"did not reach {height_m} m"
        )

    async def land(self) -> None:
        if not self._armed() and not bool(self._latest.get("in_air", False)):
            self._check_link("land")
            return
        await self._call("land", self._action.land)
        self._offboard_active = False
        await self._wait_until(
            "land", lambda: not self._armed(), 60.0 + 2.0 * self._height_m(), "did not disarm"
        )

    async def hold(self) -> None:
        """Hover in place: stop offboard (the autopilot's Hold mode) or command Hold."""
        if self._offboard_active:
            await self._call("hold", self._offboard.stop)
            self._offboard_active = False
        else:
            await self._call("hold", self._action.hold)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        from mavsdk.asyncio.plugins.offboard import VelocityBodyYawspeed

        values = (forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)
        params = dict(
            zip(("forward_m_s", "left_m_s", "up_m_s", "yaw_rate_rad_s"), values, strict=True)
        )
        if not all(math.isfinite(v) for v in values):
            raise VehicleError("setpoint must be finite", action="set_velocity", params=params)
        fwd, right, down, yaw_deg_s = body_frd_from_flu(*values)
        setpoint = VelocityBodyYawspeed(fwd, right, down, yaw_deg_s)
        off = self._offboard
        await self._call("set_velocity", lambda: off.set_velocity_body(setpoint), params)
        if not self._offboard_active:
            await self._call("set_velocity", off.start, params)
            self._offboard_active = True

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        """DJI virtual stick: ``pitch`` m/s forward, ``roll`` m/s right, ``yaw`` rad/s clockwise,
        ``throttle`` m/s up, held for ``duration_s`` (wall clock); then stop and settle."""
        if duration_s < 0 or not math.isfinite(duration_s):
            raise VehicleError(
                "duration_s must be >= 0", action="send_stick", params={"duration_s": duration_s}
            )
        await self.set_velocity(pitch, -roll, throttle, -yaw)
        t_end = time.monotonic() + duration_s
        while (left := t_end - time.monotonic()) > 0:
            self._check_link("send_stick")
            await asyncio.sleep(min(0.1, left))
        await self.set_velocity(0.0, 0.0, 0.0, 0.0)

        def settled() -> bool:
            rates = self._latest.get("rates")
            r = abs(rates.yaw_rad_s) if rates is not None else 0.0
            return self._speed_m_s() < self.params.settle_speed_m_s and r < 0.05

        with contextlib.suppress(VehicleError):
            await self._wait_until(
                "send_stick", settled, self.params.settle_timeout_s, "did not settle"
            )
        self._check_link("send_stick")

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        params = {"pitch_rad": pitch_rad, "yaw_rad": yaw_rad}
        if not (math.isfinite(pitch_rad) and math.isfinite(yaw_rad)):
            raise VehicleError("angles must be finite", action="set_gimbal", params=params)
        sysid = await self._system.get_system_id()
        fields = {
            "target_system": sysid,
            "target_component": 1,
            "command": _DO_GIMBAL_MANAGER_PITCHYAW,
            "confirmation": 0,
            "param1": math.degrees(pitch_rad),  # pitch, negative down
            "param2": -math.degrees(yaw_rad),  # MAVLink yaw is clockwise, vehicle-relative
            "param3": 0.0,
            "param4": 0.0,
            "param5": 0.0,  # flags: yaw follows the vehicle
            "param6": 0.0,
            "param7": 0.0,  # all gimbal devices
        }
        cmd = MavlinkMessage(
            message_name="COMMAND_LONG",
            target_system_id=sysid,
            target_component_id=1,
            fields_json=json.dumps(fields),
        )
        direct = self._direct
        ack = await self._call("set_gimbal", lambda: direct.send_command(cmd), params)
        result = json.loads(ack.fields_json or "{}").get("result")
        if result != 0:
            raise VehicleError(
                f"gimbal command not accepted (MAV_RESULT {result})",
                action="set_gimbal",
                params=params,
            )
        self._gimbal = (float(pitch_rad), float(yaw_rad))
        await asyncio.sleep(self.params.gimbal_settle_s)

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s))

    # --- camera ----------------------------------------------------------------------------
    def _video_intrinsics(self, width_px: int, height_px: int) -> CameraIntrinsics:
        k = self.params.video_intrinsics
        if k is not None:
            if (k.width_px, k.height_px) != (width_px, height_px):
                k = k.scaled(width_px, height_px)
            return k
        return find_camera(self.params.camera).intrinsics.cropped_to_aspect(width_px, height_px)

    async def _open_video(self, action: str) -> VideoReader:
        url = self.params.video_url
        if url is None:
            raise VehicleError(
                "no video URL: give MavlinkParams(video_url=...) (RTSP, HTTP MJPEG or a file "
                "OpenCV opens); MAVLink itself carries no video",
                action=action,
            )
        if self._capture is None:
            loop = asyncio.get_running_loop()
            reader = await loop.run_in_executor(None, VideoReader.open, url)
            if reader is None:
                raise VehicleError(
                    "OpenCV cannot open the video", action=action, params={"url": url}
                )
            self._capture = reader
        return self._capture

    async def _next_image(self, action: str) -> Any:
        """The newest decoded frame (RGB) not returned before; waits for one."""
        reader = await self._open_video(action)
        loop = asyncio.get_running_loop()
        image = await loop.run_in_executor(
            None, reader.next_after, self._video_seq, self.params.command_timeout_s
        )
        if image is None:
            what = (
                "ended" if reader.ended else f"gave no frame for {self.params.command_timeout_s} s"
            )
            raise VehicleError(
                f"the video stream {what}", action=action, params={"url": self.params.video_url}
            )
        self._video_seq = image[0]
        return image[1]

    async def frame(self) -> Frame:
        """The newest live-video frame (a background thread keeps only the latest one)."""
        image = await self._next_image("frame")
        h, w = image.shape[:2]
        tel = await self.telemetry()
        return Frame(
            image=image, t_s=tel.t_s, intrinsics=self._video_intrinsics(w, h), telemetry=tel
        )

    async def frames(self) -> AsyncIterator[Frame]:
        await self._open_video("frames")
        while not self._closed:
            yield await self.frame()

    async def capture_photo(self) -> Photo:
        """Trigger the vehicle's MAVLink camera and fetch the image from the URL it reports.

        With ``stills_from_video`` the photo is the newest video frame instead (at the video's
        resolution), for drones whose camera is only reachable as a stream.
        """
        import cv2
        from mavsdk.asyncio.plugins.camera import CameraAsync

        self._check_link("capture_photo")
        if self.params.stills_from_video:
            frame = await self.frame()
            spec = find_camera(self.params.camera)
            return Photo(
                image=frame.image,
                t_s=frame.t_s,
                intrinsics=frame.intrinsics,
                telemetry=frame.telemetry,
                exposure_s=spec.shutter_s,
            )
        if not await self._system.has_camera():
            raise VehicleError(
                "no MAVLink camera on this vehicle (no component speaks the camera protocol); "
                "stills need one, or MavlinkParams(stills_from_video=True) with a video URL",
                action="capture_photo",
                params={"url": self.url},
            )
        camera = CameraAsync(self._system)
        cams = await self._call("capture_photo", camera.camera_list)
        if not cams.cameras:
            raise VehicleError("the camera list is empty", action="capture_photo")
        comp = cams.cameras[0].component_id
        tel = await self.telemetry()
        infos = camera.subscribe_capture_info()
        await self._call("capture_photo", lambda: camera.take_photo(comp))
        info = await self._call("capture_photo", infos.__anext__)
        url = str(getattr(info, "file_url", "") or "")
        if not info.is_success or not url.startswith(("http://", "https://", "file://")):
            raise VehicleError(
                f"the camera took the photo but reports no fetchable URL ({url!r})",
                action="capture_photo",
            )
        loop = asyncio.get_running_loop()
        data = await asyncio.wait_for(
            loop.run_in_executor(None, lambda: urllib.request.urlopen(url, timeout=10).read()),
            timeout=15.0,
        )
        bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise VehicleError(
                "cannot decode the photo", action="capture_photo", params={"url": url}
            )
        image = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        h, w = image.shape[:2]
        spec = find_camera(self.params.camera)
        return Photo(
            image=image,
            t_s=tel.t_s,
            intrinsics=spec.intrinsics.scaled(w, h),
            telemetry=tel,
            exposure_s=spec.shutter_s,
            jpeg=data,
        )

    # --- shutdown ----------------------------------------------------------------------------
    async def close(self) -> None:
        """Disconnect (does not land: call :meth:`land` first)."""
        if self._closed:
            return
        self._closed = True
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        self._tasks.clear()
        if self._capture is not None:
            self._capture.close()
            self._capture = None
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

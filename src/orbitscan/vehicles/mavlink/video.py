"""Live-video frames for the MAVLink backend, each with the vehicle's state at its capture instant.

The video comes from ``MavlinkParams.video_url``, else from the camera component's
VIDEO_STREAM_INFORMATION (camera protocol v2; camera.py asks for it); MAVLink itself carries
no video. Frames are read by :class:`~orbitscan.vehicles.video_reader.VideoReader`: an HTTP MJPEG
stream gives each frame's capture time on the autopilot's boot clock (``X-Time-Boot-Ms``).

A frame's telemetry is the vehicle's state *at the capture instant*, interpolated from a history
of LOCAL_POSITION_NED and ATTITUDE samples keyed by their ``time_boot_ms`` (history.py), not the
newest state: the analysis then sees where the camera was when the image was taken, and the
odometry from the frame's telemetry to the newest one covers the whole video latency. Measured
over the SITL (docs: the MAVLink accuracy table): the newest state was 0.1 s ahead of the image,
1.3 deg of heading on an orbit at 14 deg/s. A source without capture times gives frames stamped
at their arrival minus ``VideoTiming.assumed_latency_s``.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator
from dataclasses import dataclass

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.telemetry import Frame, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.convert import enu_from_ned
from orbitscan.vehicles.mavlink.gimbal import MavlinkGimbal
from orbitscan.vehicles.mavlink.history import BootClock, Series
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.video_reader import VideoFrame, VideoReader

__all__ = ["MavlinkVideo", "VideoTiming"]

log = logging.getLogger(__name__)

# how far the wall clock carries the vehicle's clock past its newest sample (s): a little more
# than the sample interval; a vehicle that stalls (a loaded SITL) stops its clock after this
_CARRY_S = 0.1


@dataclass(frozen=True, kw_only=True, slots=True)
class VideoTiming:
    """How frames and telemetry are put on one time line."""

    # rates asked of the autopilot (SET_MESSAGE_INTERVAL through MAVSDK): the history
    # interpolates between samples (a smooth orbit needs few); every sample also costs the
    # telemetry plugin a callback, and at 30/50 Hz on a loaded machine MAVSDK dropped them
    position_rate_hz: float = 20.0
    attitude_rate_hz: float = 25.0
    # a source without capture times: the frame was taken this long before it arrived
    assumed_latency_s: float = 0.1
    history_s: float = 30.0  # states kept (a still's capture report can come seconds later)

    def __post_init__(self) -> None:
        for name in ("position_rate_hz", "attitude_rate_hz"):
            value = getattr(self, name)
            if not 0 < value <= 200:
                raise ValueError(f"VideoTiming.{name} must be in (0, 200] Hz, got {value!r}")
        if not 0 <= self.assumed_latency_s <= 5:
            raise ValueError(
                f"VideoTiming.assumed_latency_s must be in [0, 5] s, got {self.assumed_latency_s!r}"
            )
        if not 1 <= self.history_s <= 600:
            raise ValueError(f"VideoTiming.history_s must be in [1, 600] s, got {self.history_s!r}")


class MavlinkVideo(MavlinkGimbal):
    """``frame()``/``frames()`` from a video URL, with the state at each frame's capture."""

    timing = VideoTiming()

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        super().__init__(url, params)
        self._capture: VideoReader | None = None
        self._video_seq = 0
        self.video_frames_read = 0  # frames the reader decoded so far
        self._video_url: str | None = self.params.video_url
        n = round(self.timing.history_s * max(self.timing.attitude_rate_hz, 10.0))
        # NED position (m) and velocity (m/s); roll, pitch, ENU yaw (unwrapped), yaw rate (rad)
        self._pos_history = Series(maxlen=n)
        self._att_history = Series(angles=(2,), maxlen=n)
        self._boot_clock = BootClock()
        self._heard_wall = -math.inf  # arrival (monotonic s) of the newest sample of the histories
        self._wait_clock_last = -math.inf
        # per recent frame (s): capture -> arrival (the ground clock mapped to the vehicle's,
        # meaningful only when both run at one rate), capture -> analysis (vehicle clock)
        self.frame_ages_s: deque[tuple[float, float]] = deque(maxlen=10000)

    # --- the state history ---------------------------------------------------------------
    async def _connect(self) -> None:
        await super()._connect()
        t = self._telemetry
        for name, call in (
            ("position", lambda: t.set_rate_position_velocity_ned(self.timing.position_rate_hz)),
            ("attitude", lambda: t.set_rate_attitude_euler(self.timing.attitude_rate_hz)),
        ):
            try:  # an autopilot that refuses keeps its own rate: the history still works
                await self._call(f"set {name} rate", call, timeout_s=3.0)
            except VehicleError as exc:
                log.info("the autopilot keeps its %s rate: %s", name, exc)
        for message in ("LOCAL_POSITION_NED", "ATTITUDE"):
            self._tasks.append(asyncio.create_task(self._record(message)))
        t_end = time.monotonic() + 3.0  # the vehicle's clock before anything is timed on it
        while not math.isfinite(self._heard_wall) and time.monotonic() < t_end:
            await asyncio.sleep(0.02)
        if not math.isfinite(self._heard_wall):
            log.warning("no LOCAL_POSITION_NED/ATTITUDE heard: timing on the wall clock")

    async def _record(self, message: str) -> None:
        """Keep every ``message`` of the autopilot in the history, on its boot clock."""
        async for m in self._direct.subscribe_message(message):
            if m.component_id != 1:
                continue  # the autopilot's, not a companion's
            try:
                f = json.loads(m.fields_json)
                boot_s = float(f["time_boot_ms"]) / 1000.0
                newest = self._boot_now()
                if message == "ATTITUDE":
                    yaw = yaw_from_heading_deg(math.degrees(float(f["yaw"])))
                    row = [f["roll"], f["pitch"], yaw, -float(f["yawspeed"])]
                    self._att_history.add(boot_s, row)
                else:
                    row = [f["x"], f["y"], f["z"], f["vx"], f["vy"], f["vz"]]
                    self._pos_history.add(boot_s, row)
            except (KeyError, TypeError, ValueError):
                continue  # a malformed sample is skipped
            arrival = time.monotonic()
            if self._boot_now() > newest:
                self._heard_wall = arrival
            self._boot_clock.observe(boot_s=boot_s, arrival_s=arrival)

    def _boot_now(self) -> float:
        """The vehicle's clock as last heard (s): the newest position or attitude sample.

        Not the ground station's clock mapped over: a SITL that stalls (a loaded machine)
        stops its clock, and a real autopilot's samples arrive within milliseconds."""
        newest = max(self._pos_history.newest_t, self._att_history.newest_t)
        if math.isfinite(newest):
            return newest
        return self._boot_clock.boot_from_monotonic(time.monotonic())

    def _clock_s(self) -> float:
        """The vehicle's clock (s since its boot): the time of the newest state heard, so that
        a telemetry's ``t_s`` is the instant its state was measured; the wall clock since the
        connection until the first sample."""
        newest = max(self._pos_history.newest_t, self._att_history.newest_t)
        return newest if math.isfinite(newest) else super()._clock_s()

    def _wait_clock_s(self) -> float:
        """The vehicle's clock for waits and setpoint ages (s): the newest sample's time
        carried on by the wall clock for at most ``_CARRY_S`` (samples come every 40-50 ms);
        once the link is lost (no sample for ``link_timeout_s``) entirely by the wall clock,
        so that a wait ends on a silent vehicle too. Never goes back."""
        newest = max(self._pos_history.newest_t, self._att_history.newest_t)
        if not math.isfinite(newest):
            return super()._wait_clock_s()
        since = time.monotonic() - self._heard_wall
        limit = self.params.link_timeout_s
        carry = min(since, _CARRY_S) if since <= limit else _CARRY_S + since - limit
        self._wait_clock_last = max(self._wait_clock_last, newest + carry)
        return self._wait_clock_last

    def command_lead_s(self) -> float | None:
        """How long after the newest telemetry a setpoint sent now acts (s, vehicle clock):
        the wall clock's carry past the newest sample plus ``params.command_delay_s``; None
        with ``params.latency_lead`` off. The mission adds the frame's age and steers on the
        drone's predicted place then (app/loop.py, core/mission/latency.py)."""
        if not self.params.latency_lead:
            return None
        return max(self._wait_clock_s() - self._clock_s(), 0.0) + self.params.command_delay_s

    def _telemetry_at(self, boot_s: float, now: Telemetry) -> Telemetry:
        """``now`` (the newest telemetry) moved back to ``boot_s`` on the vehicle's clock.

        Position, velocity, attitude, height and the measured gimbal angles come from the
        histories; the rest (battery, armed) stay as they are now. Without a history around ``boot_s`` the newest telemetry
        is returned unchanged.
        """
        pos = self._pos_history.at(boot_s)
        att = self._att_history.at(boot_s)
        newest = self._pos_history.newest()
        if pos is None or att is None or newest is None:
            return now
        age = max(self._boot_now() - boot_s, 0.0)
        up_change = float(newest[2] - pos[2])  # NED down: the climb since boot_s
        gimbal = self._gimbal_at(boot_s) or (now.gimbal_pitch, now.gimbal_yaw)
        return dataclasses.replace(
            now,
            t_s=now.t_s - age,
            position_in_world=enu_from_ned(pos[0], pos[1], pos[2]),
            velocity_in_world=enu_from_ned(pos[3], pos[4], pos[5]),
            roll=float(att[0]),
            pitch=float(att[1]),
            yaw=math.remainder(float(att[2]), 2.0 * math.pi),
            yaw_rate=float(att[3]),
            height_agl_m=now.height_agl_m - up_change,
            gimbal_pitch=gimbal[0],
            gimbal_yaw=gimbal[1],
        )

    def _capture_boot_s(self, vf: VideoFrame) -> float:
        """The frame's capture instant on the vehicle's boot clock (s)."""
        if vf.time_boot_ms is not None:
            return vf.time_boot_ms / 1000.0
        boot = self._boot_clock.boot_from_monotonic(vf.arrival_s)
        return boot - self.timing.assumed_latency_s

    # --- frames --------------------------------------------------------------------------
    def _video_intrinsics(self, width_px: int, height_px: int) -> CameraIntrinsics:
        """The video's intrinsics: ``params.video_intrinsics`` (a calibration), else the
        camera component's lens (CAMERA_INFORMATION, camera.py) or ``params.camera``'s from the
        database, cropped to the video's aspect as the sensor is. A wrong lens scales every
        distance the markers give (the default phantom4pro's 426.7 px focal length at 640x480
        against the SITL's phantom4, 374.5 px, in benchmarks/sitl_fly.py until the lens was
        read from the camera)."""
        k = self.params.video_intrinsics
        if k is not None:
            if (k.width_px, k.height_px) != (width_px, height_px):
                k = k.scaled(width_px, height_px)
            return k
        full = self._reported_intrinsics() or find_camera(self.params.camera).intrinsics
        return full.cropped_to_aspect(width_px, height_px)

    def _reported_intrinsics(self) -> CameraIntrinsics | None:
        """The camera component's own lens (camera.py), None when unknown."""
        return None

    async def _discover_video_url(self) -> str | None:
        """The stream's URL from the camera component (camera.py), None without one."""
        return None

    async def _open_video(self, action: str) -> VideoReader:
        if self._capture is not None:
            return self._capture
        url = self._video_url or await self._discover_video_url()
        if url is None:
            raise VehicleError(
                "no video URL: give MavlinkParams(video_url=...) (RTSP, HTTP MJPEG or a file "
                "OpenCV opens) or a camera component that reports its stream; MAVLink itself "
                "carries no video",
                action=action,
            )
        self._video_url = url
        loop = asyncio.get_running_loop()
        reader = await loop.run_in_executor(None, VideoReader.open, url)
        if reader is None:
            raise VehicleError("cannot open the video", action=action, params={"url": url})
        self._capture = reader
        return reader

    async def _next_video_frame(self, action: str) -> VideoFrame:
        """The newest decoded frame not returned before; waits for one."""
        reader = await self._open_video(action)
        loop = asyncio.get_running_loop()
        timeout = self.params.command_timeout_s
        vf = await loop.run_in_executor(None, reader.next_after, self._video_seq, timeout)
        if vf is None:
            what = "ended" if reader.ended else f"gave no frame for {timeout} s"
            raise VehicleError(
                f"the video stream {what}", action=action, params={"url": self._video_url}
            )
        self._video_seq = vf.seq
        self.video_frames_read = reader.frames_read
        return vf

    async def _frame_from(self, vf: VideoFrame) -> Frame:
        now = await self.telemetry()
        capture = self._capture_boot_s(vf)
        tel = self._telemetry_at(capture, now)
        arrival = self._boot_clock.boot_from_monotonic(vf.arrival_s)
        self.frame_ages_s.append((arrival - capture, now.t_s - tel.t_s))
        h, w = vf.image.shape[:2]
        return Frame(
            image=vf.image, t_s=tel.t_s, intrinsics=self._video_intrinsics(w, h), telemetry=tel
        )

    async def frame(self) -> Frame:
        """The newest live-video frame, with the vehicle's state when it was taken."""
        return await self._frame_from(await self._next_video_frame("frame"))

    async def frames(self) -> AsyncIterator[Frame]:
        await self._open_video("frames")
        while not self._closed:
            yield await self.frame()

    async def _release(self) -> None:
        if self._capture is not None:
            reader, self._capture = self._capture, None
            await asyncio.get_running_loop().run_in_executor(None, reader.close)
        await super()._release()

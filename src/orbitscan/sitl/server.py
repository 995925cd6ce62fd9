"""A simulated drone that speaks MAVLink over UDP, as a PX4 or ArduPilot Copter quadrotor would
(software in the loop).

:class:`Sitl` drives a :class:`~orbitscan.vehicles.sim.SimVehicle`'s physics on the simulated
clock, paced to the wall clock, in a background thread, and talks MAVLink 2 with pymavlink the
way PX4 SITL does: it sends to the ground station's port (``udpin://0.0.0.0:14540`` on the
ground-station side) and answers whoever talks back. ``SitlParams.autopilot`` picks the
dialect (dialect.py): PX4 (custom_mode = main << 16 | sub << 24, OFFBOARD, its parameter names,
integer parameters bytewise) or ArduPilot Copter (MAV_AUTOPILOT_ARDUPILOTMEGA, Copter mode
numbers, GUIDED, take-off only in GUIDED, home as mission item 0, its parameter names, values
cast to float).

What it implements (enough for MAVSDK's Action, Telemetry, Offboard, Param, Mission, MissionRaw,
Camera and Gimbal plugins), and where:

- streams (streams.py): HEARTBEAT, SYS_STATUS (sensor and pre-arm health bits),
  EXTENDED_SYS_STATE (landed state), ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
  GPS_RAW_INT, HOME_POSITION, BATTERY_STATUS, MISSION_CURRENT, SYSTEM_TIME; STATUSTEXT with the
  reason of every refusal;
- commands (commands.py; COMMAND_LONG or COMMAND_INT, acked to the sender): arm/disarm, takeoff,
  land, return to launch, DO_SET_MODE, MISSION_START, gimbal pitch/yaw
  (DO_GIMBAL_MANAGER_PITCHYAW, DO_MOUNT_CONTROL), region of interest, SET_MESSAGE_INTERVAL and
  REQUEST_MESSAGE; anything else is acked UNSUPPORTED;
- flight modes and failsafes (modes.py): what each mode does every tick, SET_MODE, setpoint loss
  (PX4 holds, ArduPilot GUIDED stops), data-link loss (NAV_DLL_ACT, FS_GCS_ENABLE), low battery;
- parameters (parameters.py): PARAM_SET stored and echoed, PARAM_REQUEST_READ/LIST;
- offboard (setpoints.py): SET_POSITION_TARGET_LOCAL_NED velocity setpoints in a body frame
  (BODY_NED, BODY_OFFSET_NED: forward, right, down, clockwise yaw rate) or LOCAL_NED;
- missions (mission.py): the mission protocol, flown in the mission mode (see there);
- camera and gimbal (camera.py): a camera component (camera protocol v2) whose stills, rendered
  at the camera's resolution, are served over HTTP, and a gimbal manager (gimbal protocol v2).

HTTP (video.py, on loopback): the camera as an MJPEG stream at :attr:`Sitl.video_url` with each
frame's capture time in its part headers, and the stills at /images/.

Faults for tests (``SitlParams.faults``): a dropped link, arming denied, offboard rejected.
Signing (``SitlParams.signing_key``): every message sent is signed (MAVLink 2, pymavlink), and
every one received must be signed with the key, unsigned ones included (PX4 and ArduPilot let
a few through unsigned, such as RADIO_STATUS; the SITL none): the rest is dropped and logged.
Not implemented: position setpoints, geofence and rally point missions (accepted, not flown),
MAVLink FTP. NED/FRD appear here only at the MAVLink boundary; the simulator is ENU/FLU.
"""

from __future__ import annotations

import asyncio
import logging
import shutil
import tempfile
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink import mavutil

from orbitscan.sim.scene import Scene, load_scene
from orbitscan.sitl.camera import CameraComponent
from orbitscan.sitl.dialect import COPTER_MODE_NAMES
from orbitscan.sitl.endpoint import Px4Endpoint
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.px4 import MODE_NAMES, mav
from orbitscan.sitl.stills import StillRenderer
from orbitscan.sitl.video import JpegFrames, MediaServer
from orbitscan.vehicles.mavlink.signing import setup_signing

__all__ = ["Sitl"]

log = logging.getLogger(__name__)


class Sitl:
    """A MuJoCo drone behind a PX4 or ArduPilot MAVLink endpoint, run in a background thread.

    Use as a context manager (``with Sitl(scene, SitlParams(port=p)) as sitl: ...``) or call
    :meth:`start` and :meth:`stop`. :attr:`true_position_in_world` and :attr:`true_yaw` give the
    simulator's ground truth (ENU) for tests; MAVLink telemetry carries the drone's own
    estimate, as a real autopilot's does.
    """

    def __init__(self, scene: Scene | None = None, params: SitlParams | None = None) -> None:
        self.scene = scene if scene is not None else load_scene()
        self.params = params or SitlParams()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._lock = threading.Lock()
        self._truth: tuple[NDArray[np.float64], float, bool, bool] = (
            np.zeros(3),
            0.0,
            False,
            False,
        )
        self.mode: str = "HOLD"
        self.sim_time_s = 0.0
        self.received: dict[str, int] = {}
        self._video: MediaServer | None = None
        self._media_dir: Path | None = None
        self.photos_taken = 0
        self.video_frames = 0
        self.realtime_factor = 1.0  # simulated s per wall s over the last ~10 s
        self._frames = JpegFrames(self._stop)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._sim: Any = None
        self._endpoint: Px4Endpoint | None = None

    @property
    def video_url(self) -> str | None:
        """Where the camera stream is served (None before start)."""
        return None if self._video is None else self._video.url

    @property
    def http_url(self) -> str | None:
        """The HTTP server's base URL (stills at /images/, video at /video.mjpg)."""
        return None if self._video is None else self._video.base_url

    @property
    def video_clients(self) -> int:
        """How many clients watch the stream now."""
        return self._frames.clients

    # --- lifecycle -----------------------------------------------------------------------
    def start(self, timeout_s: float = 180.0) -> Sitl:
        """Build the simulator and start talking; returns once the first heartbeat is out."""
        if self._thread is not None:
            raise RuntimeError("this Sitl was already started")
        self._thread = threading.Thread(target=self._run, name="orbitscan-sitl", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            self.stop()
            raise RuntimeError(f"the SITL did not start within {timeout_s} s")
        if self._error is not None:
            raise RuntimeError(f"the SITL failed to start: {self._error}") from self._error
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop sending and close the socket (like killing the autopilot process)."""
        self._stop.set()
        self._frames.wake()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if self._video is not None:
            self._video.shutdown()
            self._video.server_close()
        if self._media_dir is not None:
            shutil.rmtree(self._media_dir, ignore_errors=True)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def wait(self) -> None:
        """Block until stopped (Ctrl-C stops it)."""
        try:
            while self.running:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def __enter__(self) -> Sitl:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def reference_photo(self, timeout_s: float = 60.0) -> Any:
        """The simulator's hand-held photo of one ball (colour calibration before a flight),
        rendered in the SITL thread; what an operator would shoot before take-off."""
        if not self.running or self._loop is None:
            raise RuntimeError("the SITL is not running")
        fut = asyncio.run_coroutine_threadsafe(self._sim.reference_photo(), self._loop)
        return fut.result(timeout_s)

    # --- ground truth for tests ------------------------------------------------------------
    @property
    def true_position_in_world(self) -> NDArray[np.float64]:
        with self._lock:
            return self._truth[0].copy()

    @property
    def true_yaw(self) -> float:
        with self._lock:
            return self._truth[1]

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._truth[2]

    @property
    def in_air(self) -> bool:
        with self._lock:
            return self._truth[3]

    @property
    def gimbal_pitch_target(self) -> float:
        """The simulator's gimbal pitch target (rad), what the last gimbal command set."""
        if self._endpoint is None:
            raise RuntimeError("the SITL is not running")
        return float(self._endpoint.q.s.gimbal_pitch_target)

    # --- the thread ------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported to start() or logged, in one line either way
            self._error = exc
            log.debug("SITL stopped with an error", exc_info=True)
            if self._ready.is_set():  # start() has returned: nobody else will report it
                log.error("SITL stopped with an error: %s: %s", type(exc).__name__, exc)
        finally:
            self._ready.set()

    async def _main(self) -> None:
        from orbitscan.vehicles.sim import SimVehicle

        p = self.params
        sim = SimVehicle(
            self.scene,
            seed=p.seed,
            realtime=True,
            video_size=p.video_size,
            still_size=p.still_size,
            shadow_size=2048,
            video_fps=p.video_fps,
        )
        if p.gimbal_rate_deg_s is not None:
            import dataclasses
            import math

            sim.quad.g = dataclasses.replace(
                sim.quad.g, pitch_rate=math.radians(p.gimbal_rate_deg_s)
            )
        self._media_dir = Path(tempfile.mkdtemp(prefix="orbitscan-sitl-"))
        port = p.video_port if p.video_port is not None else p.http_port
        self._video = MediaServer((p.video_host, port), self._frames, self._media_dir)
        threading.Thread(
            target=self._video.serve_forever, name="orbitscan-sitl-http", daemon=True
        ).start()
        conn: Any = None
        stills: StillRenderer | None = None
        self._loop = asyncio.get_running_loop()
        self._sim = sim
        try:
            if p.camera:  # before the link opens: its model compiles in ~1-2 s
                stills = StillRenderer(self.scene, seed=p.seed, still_size=p.still_size)
            conn = _connect(p)
            endpoint = Px4Endpoint(sim, conn, p, self.scene.geodetic_origin, received=self.received)
            st = endpoint.state
            st.boot_unix_s = time.time() - sim.t_s
            if p.camera:
                st.camera = CameraComponent(
                    st, self._media_dir, self._video.base_url, self._video.url
                )
            self._endpoint = endpoint
            endpoint.publish(force=True)
            self._ready.set()
            await self._loop_forever(sim, endpoint, stills)
        finally:
            if conn is not None:
                conn.close()
            if stills is not None:
                stills.close()
            await sim.close()

    async def _loop_forever(
        self, sim: Any, endpoint: Px4Endpoint, stills: StillRenderer | None
    ) -> None:
        """Tick the endpoint, take the photos that are due (rendered off this loop), render
        video while watched."""
        p, st = self.params, endpoint.state
        next_frame_t = 0.0
        rendering: Any = None  # the still being rendered (a future) and its snapshot
        pace = _Pace()
        wall, did = time.monotonic(), "start"
        while not self._stop.is_set():
            now = time.monotonic()
            if now - wall > _STALL_S:  # said, so that a ground station's link loss has a cause
                log.warning("SITL loop stalled %.1f s (after: %s)", now - wall, did)
            wall, did = now, "tick"
            endpoint.tick()
            self._report(endpoint)
            self.realtime_factor = pace.observe(time.monotonic(), st.t)
            cam = st.camera
            if cam is not None and stills is not None:
                if rendering is not None and rendering[0].done():
                    self.photos_taken += 1
                    cam.finish(st, _still_or_failed(*rendering))
                    rendering = None
                elif rendering is None and cam.due(st):
                    snap = await stills.snapshot(sim)
                    rendering = (stills.render(snap), snap)
                    did = "still snapshot"
            if self._frames.clients > 0 and sim.t_s >= next_frame_t:
                next_frame_t = max(next_frame_t + 1.0 / p.video_fps, sim.t_s - 0.5 / p.video_fps)
                frame = await _video_frame(sim, first=self.video_frames == 0)
                self._frames.publish(frame.image, st.unix_us(frame.t_s), round(frame.t_s * 1000))
                self.video_frames += 1
                did = "video frame"
            await sim.sleep(p.tick_s)

    def _report(self, endpoint: Px4Endpoint) -> None:
        """The ground truth and mode, for the other threads to read."""
        q = endpoint.q
        with self._lock:
            self._truth = (q.position, q.yaw, q.armed, q.in_air)
        st = endpoint.state
        if st.ardupilot:
            self.mode = COPTER_MODE_NAMES.get(st.copter_mode, "?")
        else:
            self.mode = MODE_NAMES.get(st.mode, "?")
        self.sim_time_s = endpoint.state.t


class _Pace:
    """The simulated clock's rate against the wall clock over the last ``window_s``, with a
    warning (at most every ``warn_every_s``) below ``warn_below``: a loaded machine slows the
    SITL, and a ground station timing on the wall clock would then disagree with it."""

    def __init__(
        self, window_s: float = 10.0, warn_below: float = 0.9, warn_every_s: float = 30.0
    ) -> None:
        self.window_s, self.warn_below, self.warn_every_s = window_s, warn_below, warn_every_s
        self._marks: deque[tuple[float, float]] = deque()  # (wall, sim), the window's
        self._warned = -float("inf")
        self.factor = 1.0

    def observe(self, wall_s: float, sim_s: float) -> float:
        marks = self._marks
        marks.append((wall_s, sim_s))
        while len(marks) > 2 and wall_s - marks[1][0] >= self.window_s:
            marks.popleft()
        span = wall_s - marks[0][0]
        if span >= 0.5 * self.window_s:
            self.factor = (sim_s - marks[0][1]) / span
            if self.factor < self.warn_below and wall_s - self._warned >= self.warn_every_s:
                self._warned = wall_s
                log.warning(
                    "SITL running at %.2fx real time (the machine is loaded): timing on the "
                    "wall clock disagrees with the vehicle's",
                    self.factor,
                )
        return self.factor


_STALL_S = 2.0  # a loop iteration this long (wall s) is logged: heartbeats stop meanwhile


def _still_or_failed(future: Any, snap: Any) -> Any:
    """The rendered still, or (the renderer failed) a photo without a file: the camera then
    reports a failed capture, as a real one would."""
    try:
        return future.result()
    except Exception as exc:
        log.error("SITL camera: the still was not rendered: %s: %s", type(exc).__name__, exc)
        from types import SimpleNamespace

        return SimpleNamespace(t_s=snap.t_s, telemetry=snap.telemetry, jpeg=None)


async def _video_frame(sim: Any, first: bool) -> Any:
    """A live frame. The video renderer is made at the first frame without anti-aliasing and
    with a 1024 shadow map (about 2x faster at 640x480, for the frame rate); stills keep the
    scene's quality (the renderer of each size is created once, with the settings it finds)."""
    if not first:
        return await sim.frame()
    quality = sim.world.model.vis.quality
    saved = (int(quality.offsamples), int(quality.shadowsize))
    quality.offsamples, quality.shadowsize = 0, 1024
    try:
        return await sim.frame()
    finally:
        quality.offsamples, quality.shadowsize = saved


def _connect(p: SitlParams) -> Any:
    """A UDP link to the ground station speaking MAVLink 2 from the first packet (MAVSDK drops
    v1 fields such as COMMAND_ACK's target); the v2 parser reads v1 packets too."""
    conn = mavutil.mavlink_connection(
        f"udpout:{p.host}:{p.port}",
        source_system=p.system_id,
        source_component=p.component_id,
    )
    conn.mav = mav.MAVLink(conn, srcSystem=p.system_id, srcComponent=p.component_id)
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    if p.signing_key is not None:  # as an autopilot with signing on: no exception for any
        setup_signing(conn, p.signing_key, on_reject=_Rejections().count)
    return conn


class _Rejections:
    """Logs the messages the signing check rejected: the first at once, then at most every
    ``every_s`` with the count so far."""

    def __init__(self, every_s: float = 10.0) -> None:
        self.n, self.every_s, self._said = 0, every_s, -float("inf")

    def count(self) -> None:
        self.n += 1
        now = time.monotonic()
        if now - self._said >= self.every_s:
            self._said = now
            log.warning("SITL signing: %d unsigned or badly signed message(s) rejected", self.n)

"""A simulated drone that speaks MAVLink over UDP, as a PX4 quadrotor would (software in the loop).

:class:`Sitl` drives a :class:`~orbitscan.vehicles.sim.SimVehicle`'s physics on the simulated
clock, paced to the wall clock, in a background thread, and talks MAVLink 2 with pymavlink the
way PX4 SITL does: it sends to the ground station's port (``udpin://0.0.0.0:14540`` on the
ground-station side) and answers whoever talks back.

What it implements (enough for MAVSDK's Action, Telemetry, Offboard, Param and MissionRaw
plugins), and where:

- streams (streams.py): HEARTBEAT (PX4 ``custom_mode`` = main << 16 | sub << 24,
  CUSTOM_MODE_ENABLED and SAFETY_ARMED in ``base_mode``), SYS_STATUS (sensor and pre-arm health
  bits), EXTENDED_SYS_STATE (landed state), ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
  GPS_RAW_INT, HOME_POSITION, BATTERY_STATUS, MISSION_CURRENT;
- commands (commands.py; COMMAND_LONG or COMMAND_INT, acked to the sender): arm/disarm, takeoff
  (to ``MIS_TAKEOFF_ALT`` or the command's AMSL altitude), land, return to launch, DO_SET_MODE
  (hold/loiter, takeoff, land, RTL, offboard, mission), gimbal pitch/yaw
  (DO_GIMBAL_MANAGER_PITCHYAW and the older DO_MOUNT_CONTROL), SET_MESSAGE_INTERVAL and
  REQUEST_MESSAGE; anything else is acked UNSUPPORTED;
- flight modes (modes.py): what each mode does every tick, and SET_MODE;
- parameters (parameters.py): PARAM_SET is stored and echoed with PARAM_VALUE;
  PARAM_REQUEST_READ/LIST;
- offboard (setpoints.py, modes.py): SET_POSITION_TARGET_LOCAL_NED velocity setpoints in a body
  frame (BODY_NED, BODY_OFFSET_NED: forward, right, down, clockwise yaw rate) or LOCAL_NED;
  offboard mode is refused without a recent setpoint and falls back to hold when setpoints stop
  (as PX4 does after ``COM_OF_LOSS_T``);
- missions (mission.py): upload and download (MISSION_COUNT / REQUEST_INT / ITEM_INT / ACK,
  CLEAR_ALL, SET_CURRENT), flown in AUTO.MISSION: NAV_TAKEOFF, NAV_WAYPOINT (hold time,
  acceptance radius), NAV_LOITER_TIME, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED and the
  gimbal commands; other DO_* items pass; MISSION_CURRENT and MISSION_ITEM_REACHED for every
  item. The nose points along the leg, as PX4's default yaw mode does.

Video (optional, ``video_port``; video.py): the simulated camera as an HTTP MJPEG stream at
:attr:`Sitl.video_url`; frames are rendered only while a client is connected.

Not implemented: position setpoints, the MAVLink camera protocol (no stills), geofence and
rally points (accepted and ignored).
NED/FRD appear here only at the MAVLink boundary; the simulator underneath is ENU/FLU.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink import mavutil

from orbitscan.sim.scene import Scene, load_scene
from orbitscan.sitl.endpoint import Px4Endpoint
from orbitscan.sitl.params import SitlParams
from orbitscan.sitl.px4 import MODE_NAMES, mav
from orbitscan.sitl.video import JpegFrames, MjpegServer

__all__ = ["Sitl"]

log = logging.getLogger(__name__)


class Sitl:
    """A MuJoCo drone behind a PX4-like MAVLink endpoint, run in a background thread.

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
        self._video: MjpegServer | None = None
        self._frames = JpegFrames(self._stop)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._sim: Any = None
        self._endpoint: Px4Endpoint | None = None

    @property
    def video_url(self) -> str | None:
        """Where the camera stream is served (None without ``video_port``)."""
        return None if self._video is None else self._video.url

    @property
    def video_clients(self) -> int:
        """How many clients watch the stream now."""
        return self._frames.clients

    # --- lifecycle -----------------------------------------------------------------------
    def start(self, timeout_s: float = 60.0) -> Sitl:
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
            still_size=(160, 120),
            shadow_size=2048,
            video_fps=p.video_fps,
        )
        conn: Any = None
        if p.video_port is not None:
            self._video = MjpegServer((p.video_host, p.video_port), self._frames)
            threading.Thread(
                target=self._video.serve_forever, name="orbitscan-sitl-video", daemon=True
            ).start()
        next_frame_t = 0.0
        self._loop = asyncio.get_running_loop()
        self._sim = sim
        try:
            conn = _connect(p)
            endpoint = Px4Endpoint(sim, conn, p, self.scene.geodetic_origin, received=self.received)
            self._endpoint = endpoint
            endpoint.publish(force=True)
            self._ready.set()
            while not self._stop.is_set():
                endpoint.tick()
                self._report(endpoint)
                if self._frames.clients > 0 and sim.t_s >= next_frame_t:
                    next_frame_t = sim.t_s + 1.0 / p.video_fps
                    self._frames.publish((await sim.frame()).image)
                await sim.sleep(p.tick_s)
        finally:
            if conn is not None:
                conn.close()
            await sim.close()

    def _report(self, endpoint: Px4Endpoint) -> None:
        """The ground truth and mode, for the other threads to read."""
        q = endpoint.q
        with self._lock:
            self._truth = (q.position, q.yaw, q.armed, q.in_air)
        self.mode = MODE_NAMES.get(endpoint.state.mode, "?")
        self.sim_time_s = endpoint.state.t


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
    return conn

"""A simulated drone that speaks MAVLink over UDP, as a PX4 quadrotor would (software in the loop).

:class:`Sitl` drives a :class:`~orbitscan.vehicles.sim.SimVehicle`'s physics on the simulated
clock, paced to the wall clock, in a background thread, and talks MAVLink 2 with pymavlink the
way PX4 SITL does: it sends to the ground station's port (``udpin://0.0.0.0:14540`` on the
ground-station side) and answers whoever talks back.

What it implements (enough for MAVSDK's Action, Telemetry, Offboard and Param plugins):

- streams: HEARTBEAT (PX4 ``custom_mode`` = main << 16 | sub << 24, CUSTOM_MODE_ENABLED and
  SAFETY_ARMED in ``base_mode``), SYS_STATUS (sensor and pre-arm health bits), EXTENDED_SYS_STATE
  (landed state), ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION,
  BATTERY_STATUS; SET_MESSAGE_INTERVAL and REQUEST_MESSAGE are honoured;
- commands (COMMAND_LONG or COMMAND_INT, acked to the sender): arm/disarm, takeoff (to
  ``MIS_TAKEOFF_ALT`` or the command's AMSL altitude), land, return to launch, DO_SET_MODE
  (hold/loiter, takeoff, land, RTL, offboard), gimbal pitch/yaw (DO_GIMBAL_MANAGER_PITCHYAW and
  the older DO_MOUNT_CONTROL); anything else is acked UNSUPPORTED;
- parameters: PARAM_SET is stored and echoed with PARAM_VALUE; PARAM_REQUEST_READ/LIST;
- offboard: SET_POSITION_TARGET_LOCAL_NED velocity setpoints in a body frame (BODY_NED,
  BODY_OFFSET_NED: forward, right, down, clockwise yaw rate) or LOCAL_NED; offboard mode is
  refused without a recent setpoint and falls back to hold when setpoints stop (as PX4 does
  after ``COM_OF_LOSS_T``).

Video (optional, ``video_port``): the simulated camera as an HTTP MJPEG stream
(``multipart/x-mixed-replace``) at :attr:`Sitl.video_url`, which OpenCV's ``VideoCapture`` opens
like a drone's RTSP/HTTP feed; frames are rendered only while a client is connected.

- missions: upload and download (MISSION_COUNT / REQUEST_INT / ITEM_INT / ACK, CLEAR_ALL,
  SET_CURRENT), flown in AUTO.MISSION: NAV_TAKEOFF, NAV_WAYPOINT (hold time, acceptance radius),
  NAV_LOITER_TIME, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED and the gimbal commands; other
  DO_* items pass; MISSION_CURRENT and MISSION_ITEM_REACHED for every item. The nose points
  along the leg, as PX4's default yaw mode does.

Not implemented: position setpoints, the MAVLink camera protocol (no stills), geofence and
rally points (accepted and ignored).
NED/FRD appear here only at the MAVLink boundary; the simulator underneath is ENU/FLU.
"""

from __future__ import annotations

import asyncio
import http.server
import logging
import math
import socketserver
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from orbitscan.core.frames import heading_deg_from_yaw, wrap_angle
from orbitscan.core.geodesy import enu_from_geodetic, geodetic_from_enu
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.sim.scene import Scene, load_scene

__all__ = ["PX4_MODES", "Sitl", "SitlParams", "px4_custom_mode"]

log = logging.getLogger(__name__)

mav: Any = mavlink2

# PX4 main modes and AUTO sub-modes (custom_mode = main << 16 | sub << 24).
_MANUAL, _ALTCTL, _POSCTL, _AUTO, _OFFBOARD = 1, 2, 3, 4, 6
_TAKEOFF, _LOITER, _MISSION, _RTL, _LAND = 2, 3, 4, 5, 6
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (_MANUAL, 0),
    "ALTCTL": (_ALTCTL, 0),
    "POSCTL": (_POSCTL, 0),
    "TAKEOFF": (_AUTO, _TAKEOFF),
    "HOLD": (_AUTO, _LOITER),
    "MISSION": (_AUTO, _MISSION),
    "RTL": (_AUTO, _RTL),
    "LAND": (_AUTO, _LAND),
    "OFFBOARD": (_OFFBOARD, 0),
}
_MODE_NAMES = {v: k for k, v in PX4_MODES.items()}

_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)

# Streamed messages and their default periods (s).
_DEFAULT_PERIODS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.05,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}
_GLOBAL_FRAMES = {
    0: "amsl",
    5: "amsl",
    3: "relative",
    6: "relative",
    10: "relative",
    11: "relative",
}

# SET_POSITION_TARGET_LOCAL_NED type_mask bits.
_IGNORE_VX, _IGNORE_VY, _IGNORE_VZ = 8, 16, 32
_IGNORE_YAW_RATE = 2048


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's HEARTBEAT ``custom_mode`` for a main mode and sub-mode.

    >>> px4_custom_mode(*PX4_MODES["OFFBOARD"])
    393216
    """
    return (main << 16) | (sub << 24)


@dataclass(frozen=True, kw_only=True, slots=True)
class SitlParams:
    """Where the simulated vehicle talks and how it behaves like PX4."""

    host: str = "127.0.0.1"  # the ground station's address
    port: int = 14540  # the ground station's port (PX4 SITL convention)
    system_id: int = 1
    component_id: int = 1  # MAV_COMP_ID_AUTOPILOT1
    tick_s: float = 0.02  # simulated time per loop turn (50 Hz)
    offboard_loss_s: float = 1.0  # PX4 COM_OF_LOSS_T default
    takeoff_alt_m: float = 2.5  # PX4 MIS_TAKEOFF_ALT default
    rtl_speed_m_s: float = 3.0
    seed: int = 0
    video_port: int | None = None  # HTTP MJPEG stream of the camera; 0 = any free port
    video_host: str = "127.0.0.1"
    video_size: tuple[int, int] = (640, 480)
    video_fps: float = 10.0

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be in 1..65535, got {self.port}")
        if not 1 <= self.system_id <= 255:
            raise ValueError(f"system_id must be in 1..255, got {self.system_id}")
        if not 0.001 <= self.tick_s <= 0.2:
            raise ValueError(f"tick_s must be in [0.001, 0.2] s, got {self.tick_s}")
        if self.offboard_loss_s <= 0:
            raise ValueError(f"offboard_loss_s must be > 0, got {self.offboard_loss_s}")
        if not 0.5 <= self.takeoff_alt_m <= 500:
            raise ValueError(f"takeoff_alt_m must be in [0.5, 500] m, got {self.takeoff_alt_m}")
        if self.video_port is not None and not 0 <= self.video_port < 65536:
            raise ValueError(f"video_port must be in 0..65535, got {self.video_port}")
        w, h = self.video_size
        if not (16 <= w <= 4000 and 16 <= h <= 3000):
            raise ValueError(f"video_size must be within 16x16..4000x3000, got {self.video_size}")
        if not 0.5 <= self.video_fps <= 60:
            raise ValueError(f"video_fps must be in [0.5, 60], got {self.video_fps}")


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
        self._video: _MjpegServer | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._sim: Any = None
        self._jpeg: bytes | None = None
        self._jpeg_seq = 0
        self._jpeg_cond = threading.Condition()
        self.video_clients = 0

    @property
    def video_url(self) -> str | None:
        """Where the camera stream is served (None without ``video_port``)."""
        if self._video is None:
            return None
        host, port = self._video.server_address[:2]
        return f"http://{host!s}:{port}/video.mjpg"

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
        with self._jpeg_cond:
            self._jpeg_cond.notify_all()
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

    # --- the thread ------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported to start() or logged
            self._error = exc
            log.exception("SITL stopped with an error")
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
            self._video = _MjpegServer((p.video_host, p.video_port), self)
            threading.Thread(
                target=self._video.serve_forever, name="orbitscan-sitl-video", daemon=True
            ).start()
        next_frame_t = 0.0
        self._loop = asyncio.get_running_loop()
        self._sim = sim
        try:
            conn = mavutil.mavlink_connection(
                f"udpout:{p.host}:{p.port}",
                source_system=p.system_id,
                source_component=p.component_id,
            )
            # MAVLink 2 from the first packet (MAVSDK drops v1 fields such as COMMAND_ACK's
            # target); the v2 parser reads v1 packets too.
            conn.mav = mavlink2.MAVLink(conn, srcSystem=p.system_id, srcComponent=p.component_id)
            conn.WIRE_PROTOCOL_VERSION = "2.0"
            conn.first_byte = False
            self._endpoint = _Px4Endpoint(self, sim, conn)
            self._endpoint.publish(force=True)
            self._ready.set()
            while not self._stop.is_set():
                self._endpoint.tick()
                if self.video_clients > 0 and sim.t_s >= next_frame_t:
                    next_frame_t = sim.t_s + 1.0 / p.video_fps
                    self._publish_frame(await sim.frame())
                await sim.sleep(p.tick_s)
        finally:
            if conn is not None:
                conn.close()
            await sim.close()

    def _publish_frame(self, frame: Any) -> None:
        import cv2

        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR))
        if ok:
            with self._jpeg_cond:
                self._jpeg = buf.tobytes()
                self._jpeg_seq += 1
                self._jpeg_cond.notify_all()

    def _next_jpeg(self, after_seq: int, timeout_s: float) -> tuple[bytes | None, int]:
        with self._jpeg_cond:
            self._jpeg_cond.wait_for(
                lambda: self._jpeg_seq > after_seq or self._stop.is_set(), timeout_s
            )
            return self._jpeg if self._jpeg_seq > after_seq else None, self._jpeg_seq

    def _set_truth(self, pos: NDArray[np.float64], yaw: float, armed: bool, in_air: bool) -> None:
        with self._lock:
            self._truth = (pos, yaw, armed, in_air)


class _Px4Endpoint:
    """The PX4-like state machine between MAVLink messages and the simulated quadrotor."""

    def __init__(self, owner: Sitl, sim: Any, conn: Any) -> None:
        self.owner = owner
        self.sim = sim
        self.q = sim.quad
        self.conn = conn
        self.p = owner.params
        self.mode = PX4_MODES["HOLD"]
        self.periods = dict(_DEFAULT_PERIODS_S)
        self.next_due = dict.fromkeys(self.periods, 0.0)
        o = owner.scene.geodetic_origin
        self.origin = GeodeticOrigin(lat_deg=o.lat_deg, lon_deg=o.lon_deg, alt_m=o.alt_m)
        self.home_in_world = self.q.position_estimate.copy()  # landed at the start
        self.params: dict[str, float] = {
            "MIS_TAKEOFF_ALT": self.p.takeoff_alt_m,
            "RTL_RETURN_ALT": 30.0,
            "COM_OF_LOSS_T": self.p.offboard_loss_s,
            "MPC_XY_CRUISE": 5.0,
        }
        self.takeoff_target_m: float | None = None
        self.setpoint: tuple[float, float, float, float] | None = None  # FLU + CCW, heading frame
        self.setpoint_t = -math.inf
        self.applied: tuple[float, float, float, float] | None = None
        self.gimbal_cmd = (0.0, 0.0)
        self.mission: list[Any] = []
        self.upload: list[Any] | None = None  # items arriving
        self.upload_from = (0, 0)
        self.mission_seq = 0
        self.item_started = False
        self.item_t0 = 0.0
        self.reached_t = math.inf
        self.upload_type = 0
        self.cruise_m_s = self.params["MPC_XY_CRUISE"]

    # --- time ------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.sim.t_s

    def _ms(self) -> int:
        return int(self.t * 1000) & 0xFFFFFFFF

    # --- loop ------------------------------------------------------------------------------
    def tick(self) -> None:
        while True:
            try:
                m = self.conn.recv_match(blocking=False)
            except (ConnectionError, OSError):
                break  # nobody listening yet (ICMP port unreachable on loopback)
            if m is None:
                break
            self._handle(m)
        self._update_modes()
        self.publish()
        q = self.q
        self.owner._set_truth(q.position, q.yaw, q.armed, q.in_air)
        self.owner.mode = _MODE_NAMES.get(self.mode, "?")
        self.owner.sim_time_s = self.t

    def _update_modes(self) -> None:
        q = self.q
        if self.mode == PX4_MODES["TAKEOFF"] and self.takeoff_target_m is not None:
            h = q.position_estimate[2] - self.home_in_world[2]
            if abs(h - self.takeoff_target_m) < 0.1 and abs(q.velocity[2]) < 0.2:
                self.mode = PX4_MODES["HOLD"]
                self.takeoff_target_m = None
        elif self.mode == PX4_MODES["OFFBOARD"]:
            if self.t - self.setpoint_t > self.p.offboard_loss_s:
                log.warning("offboard setpoints lost for %.1f s: holding", self.p.offboard_loss_s)
                self._enter_hold()
            elif self.setpoint is not None and self.setpoint != self.applied:
                q.set_setpoint(*self.setpoint)
                self.applied = self.setpoint
        elif self.mode == PX4_MODES["RTL"]:
            self._steer_home()
        elif self.mode == PX4_MODES["MISSION"]:
            self._fly_mission()
        if self.mode == PX4_MODES["LAND"] and not q.armed:
            self.mode = PX4_MODES["HOLD"]
        if q.s.forced_landing and q.armed and self.mode != PX4_MODES["LAND"]:
            self.mode = PX4_MODES["LAND"]

    def _enter_hold(self) -> None:
        self.mode = PX4_MODES["HOLD"]
        self.applied = None
        if self.q.armed and not self.q.s.landing:
            self.q.set_setpoint(0.0, 0.0, 0.0, 0.0)

    def _steer_home(self) -> None:
        q = self.q
        d = self.home_in_world[:2] - q.position_estimate[:2]
        dist = float(np.hypot(*d))
        if dist < 0.3:
            q.command_land()
            self.mode = PX4_MODES["LAND"]
            return
        speed = min(self.p.rtl_speed_m_s, 0.8 * dist)
        v = d / dist * speed
        yaw = q.yaw_estimate
        fwd = math.cos(yaw) * v[0] + math.sin(yaw) * v[1]
        left = -math.sin(yaw) * v[0] + math.cos(yaw) * v[1]
        # Re-command at 5 Hz: each new setpoint draws a fresh execution error.
        if self.applied is None or int(self.t * 5) != int((self.t - self.p.tick_s) * 5):
            q.set_setpoint(fwd, left, 0.0, 0.0)
            self.applied = (fwd, left, 0.0, 0.0)

    # --- missions ----------------------------------------------------------------------------
    def _target_in_world(self, item: Any) -> NDArray[np.float64] | None:
        kind = _GLOBAL_FRAMES.get(int(item.frame))
        if kind is None or (item.x == 0 and item.y == 0):
            return None
        lat, lon = item.x * 1e-7, item.y * 1e-7
        p = enu_from_geodetic([[lat, lon, self.origin.alt_m]], self.origin)[0]
        if kind == "relative":
            p[2] = self.home_in_world[2] + float(item.z)
        else:
            p[2] = float(item.z) - self.origin.alt_m
        return p

    def _goto(self, target: NDArray[np.float64]) -> float:
        """Steer towards ``target`` (ENU); returns the remaining horizontal distance."""
        q = self.q
        d = target - q.position_estimate
        dist = float(np.hypot(d[0], d[1]))
        yaw = q.yaw_estimate
        speed = min(self.cruise_m_s, 0.8 * dist)
        vx, vy = (d[0] / dist * speed, d[1] / dist * speed) if dist > 1e-6 else (0.0, 0.0)
        up = float(np.clip(1.0 * d[2], -2.0, 2.0))
        yaw_rate = 0.0
        if dist > 1.0:  # nose along the leg
            yaw_rate = float(np.clip(1.5 * wrap_angle(math.atan2(d[1], d[0]) - yaw), -1.0, 1.0))
        fwd = math.cos(yaw) * vx + math.sin(yaw) * vy
        left = -math.sin(yaw) * vx + math.cos(yaw) * vy
        if int(self.t * 10) != int((self.t - self.p.tick_s) * 10):  # 10 Hz setpoints
            q.set_setpoint(fwd, left, up, yaw_rate)
        return dist

    def _item_done(self) -> None:
        self.conn.mav.mission_item_reached_send(self.mission_seq)
        self.mission_seq += 1
        self.item_started = False
        self._send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
        if self.mission_seq >= len(self.mission):
            self._enter_hold()  # PX4 loiters after the last item

    def _fly_mission(self) -> None:
        q = self.q
        if self.mission_seq >= len(self.mission):
            self._enter_hold()
            return
        item = self.mission[self.mission_seq]
        cmd = int(item.command)
        landing = cmd == mav.MAV_CMD_NAV_LAND and self.item_started
        if not q.armed and not landing:
            return  # waits for arming, as PX4 does in AUTO.MISSION on the ground
        first = not self.item_started
        if first:
            self.item_started = True
            self.item_t0 = self.t
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:
            h = float(item.z) if _GLOBAL_FRAMES.get(int(item.frame)) == "relative" else None
            if h is None:
                target = self._target_in_world(item)
                h = (
                    float(item.z) - self.origin.alt_m - self.home_in_world[2]
                    if target is not None
                    else self.params["MIS_TAKEOFF_ALT"]
                )
            if first:
                q.command_takeoff(max(h, 0.5))
            if abs(q.position_estimate[2] - self.home_in_world[2] - h) < 0.15:
                self._item_done()
        elif cmd in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
            target = self._target_in_world(item)
            if target is None:
                target = q.position_estimate.copy()
            if first:
                self.reached_t = math.inf
            acc = float(item.param2) if cmd == mav.MAV_CMD_NAV_WAYPOINT and item.param2 > 0 else 1.0
            dist = self._goto(target)
            dz = abs(float(target[2] - q.position_estimate[2]))
            if dist < acc and dz < 0.5 and not math.isfinite(self.reached_t):
                self.reached_t = self.t
            hold_s = float(item.param1) if math.isfinite(item.param1) else 0.0
            if self.t - self.reached_t >= max(hold_s, 0.0):
                self._item_done()
        elif cmd == mav.MAV_CMD_NAV_LAND:
            if first:
                q.command_land()
            if not q.armed:
                self._item_done()
                self.mode = PX4_MODES["HOLD"]
        elif cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._item_done()
            self.mode = PX4_MODES["RTL"]
            self.applied = None
        else:
            if cmd == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
                self.cruise_m_s = float(item.param2)
            elif cmd == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
                q.set_gimbal(math.radians(item.param1), -math.radians(item.param2))
            elif cmd == mav.MAV_CMD_DO_MOUNT_CONTROL:
                q.set_gimbal(math.radians(item.param1), -math.radians(item.param3))
            self._item_done()

    def _mission_message(self, kind: str, m: Any) -> None:
        mv = self.conn.mav
        src = (m.get_srcSystem(), m.get_srcComponent())
        mtype = int(getattr(m, "mission_type", 0))
        if kind == "MISSION_COUNT":
            self.upload = [None] * int(m.count)
            self.upload_from = src
            self.upload_type = mtype
            if m.count == 0:
                self._finish_upload(src, mtype)
            else:
                mv.mission_request_int_send(*src, 0, mtype)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.upload is not None:
            seq = int(m.seq)
            if kind == "MISSION_ITEM":  # float lat/lon: convert to the _INT form
                m.x, m.y = round(m.x * 1e7), round(m.y * 1e7)
            if 0 <= seq < len(self.upload):
                self.upload[seq] = m
            missing = [i for i, it in enumerate(self.upload) if it is None]
            if missing:
                mv.mission_request_int_send(*src, missing[0], mtype)
            else:
                self._finish_upload(src, mtype)
        elif kind == "MISSION_REQUEST_LIST":
            items = self.mission if mtype == mav.MAV_MISSION_TYPE_MISSION else []
            mv.mission_count_send(*src, len(items), mtype)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(m.seq)
            if mtype != mav.MAV_MISSION_TYPE_MISSION or not 0 <= seq < len(self.mission):
                mv.mission_ack_send(*src, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
                return
            it = self.mission[seq]
            mv.mission_item_int_send(
                *src, seq, it.frame, it.command, int(seq == self.mission_seq), it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, int(it.x), int(it.y), it.z, mtype,
            )  # fmt: skip
        elif kind == "MISSION_CLEAR_ALL":
            if mtype in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL):
                self.mission, self.mission_seq = [], 0
            mv.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED, mtype)
        elif kind == "MISSION_SET_CURRENT":
            self._set_mission_current(int(m.seq))

    def _finish_upload(self, src: tuple[int, int], mtype: int) -> None:
        if mtype == mav.MAV_MISSION_TYPE_MISSION:
            self.mission = list(self.upload or [])
            self.mission_seq = 0
            self.item_started = False
        self.upload = None
        self.conn.mav.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED, mtype)
        self._send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _set_mission_current(self, seq: int) -> bool:
        if not 0 <= seq < max(len(self.mission), 1):
            return False
        self.mission_seq = seq
        self.item_started = False
        self._send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
        return True

    # --- incoming --------------------------------------------------------------------------
    def _for_us(self, m: Any) -> bool:
        ts = getattr(m, "target_system", 0)
        return ts in (0, self.p.system_id)

    def _handle(self, m: Any) -> None:
        kind = m.get_type()
        self.owner.received[kind] = self.owner.received.get(kind, 0) + 1
        if kind == "BAD_DATA" or not self._for_us(m):
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._position_target(m)
        elif kind == "PARAM_SET":
            name = _param_name(m.param_id)
            self.params[name] = float(m.param_value)
            self._send_param(name)
        elif kind == "PARAM_REQUEST_READ":
            names = list(self.params)
            name = _param_name(m.param_id)
            if not name and 0 <= m.param_index < len(names):
                name = names[m.param_index]
            if name in self.params:
                self._send_param(name)
        elif kind == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._send_param(name)
        elif kind.startswith("MISSION_"):
            self._mission_message(kind, m)
        elif kind == "SET_MODE":
            self._set_mode(m.custom_mode >> 16 & 0xFF, m.custom_mode >> 24 & 0xFF)

    def _send_param(self, name: str) -> None:
        names = list(self.params)
        self.conn.mav.param_value_send(
            name.encode(),
            self.params[name],
            mav.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )

    def _position_target(self, m: Any) -> None:
        mask = int(m.type_mask)
        if mask & (_IGNORE_VX | _IGNORE_VY | _IGNORE_VZ) == (_IGNORE_VX | _IGNORE_VY | _IGNORE_VZ):
            log.warning("SITL: only velocity setpoints are supported (type_mask %d)", mask)
            return
        vx, vy, vz = (float(m.vx), float(m.vy), float(m.vz))
        yaw_rate = 0.0 if mask & _IGNORE_YAW_RATE else float(m.yaw_rate)
        frame = int(m.coordinate_frame)
        if frame in (mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED):
            fwd, right = vx, vy  # PX4 rotates body velocities by the heading only
        elif frame in (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED):
            north, east = vx, vy
            h = math.pi / 2 - self.q.yaw_estimate  # heading, rad clockwise from north
            fwd = math.cos(h) * north + math.sin(h) * east
            right = -math.sin(h) * north + math.cos(h) * east
        else:
            log.warning("SITL: unsupported setpoint frame %d", frame)
            return
        self.setpoint = (fwd, -right, -vz, -yaw_rate)
        self.setpoint_t = self.t

    def _ack(self, m: Any, result: int) -> None:
        self.conn.mav.command_ack_send(
            m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
        )

    def _command(self, m: Any) -> None:
        c = int(m.command)
        p = [m.param1, m.param2, m.param3, m.param4]
        p7 = float(m.z if m.get_type() == "COMMAND_INT" else m.param7)
        q = self.q
        ok, denied, unsupported = (
            mav.MAV_RESULT_ACCEPTED,
            mav.MAV_RESULT_DENIED,
            mav.MAV_RESULT_UNSUPPORTED,
        )
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                if q.s.forced_landing:
                    return self._ack(m, denied)
                if not q.armed:
                    q.arm()
                return self._ack(m, ok)
            if q.in_air and int(p[1]) != 21196:  # 21196: force
                return self._ack(m, denied)
            q.s.armed = False
            q.s.landing = False
            return self._ack(m, ok)
        if c == mav.MAV_CMD_NAV_TAKEOFF:
            if not q.armed or q.s.forced_landing:
                return self._ack(m, denied)
            h = self.params["MIS_TAKEOFF_ALT"]
            if math.isfinite(p7):
                h = p7 - (self.origin.alt_m + self.home_in_world[2])
            if not 0.5 <= h <= 500:
                return self._ack(m, denied)
            q.command_takeoff(h)
            self.takeoff_target_m = h
            self.mode = PX4_MODES["TAKEOFF"]
            self.applied = None
            return self._ack(m, ok)
        if c == mav.MAV_CMD_NAV_LAND:
            if q.armed:
                q.command_land()
            self.mode = PX4_MODES["LAND"]
            return self._ack(m, ok)
        if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not q.armed:
                return self._ack(m, denied)
            self.mode = PX4_MODES["RTL"]
            self.applied = None
            return self._ack(m, ok)
        if c == mav.MAV_CMD_DO_SET_MODE:
            return self._ack(m, self._set_mode(int(p[1]), int(p[2])))
        if c in (mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mav.MAV_CMD_DO_MOUNT_CONTROL):
            pitch_deg = p[0]
            yaw_deg = p[1] if c == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW else p[2]
            if not (math.isfinite(pitch_deg) and math.isfinite(yaw_deg)):
                return self._ack(m, denied)
            # MAVLink gimbal yaw is clockwise (FRD); the simulator's is counter-clockwise.
            q.set_gimbal(math.radians(pitch_deg), -math.radians(yaw_deg))
            self.gimbal_cmd = (pitch_deg, yaw_deg)
            return self._ack(m, ok)
        if c == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self._ack(m, ok if self._set_mission_current(int(p[0])) else denied)
        if c == mav.MAV_CMD_MISSION_START:
            if not self.mission:
                return self._ack(m, denied)
            self.mode = PX4_MODES["MISSION"]
            self.item_started = False
            return self._ack(m, ok)
        if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(p[0]), float(p[1])
            if msg_id not in _DEFAULT_PERIODS_S:
                return self._ack(m, unsupported)
            if interval_us < 0:
                self.periods[msg_id] = math.inf
            elif interval_us == 0:
                self.periods[msg_id] = _DEFAULT_PERIODS_S[msg_id]
            else:
                self.periods[msg_id] = max(interval_us * 1e-6, self.p.tick_s)
            self.next_due[msg_id] = self.t
            return self._ack(m, ok)
        if c == mav.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p[0])
            if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._ack(m, ok)
                return self._send_version()
            if msg_id in _DEFAULT_PERIODS_S:
                self._ack(m, ok)
                return self._send(msg_id)
            return self._ack(m, unsupported)
        if c == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(m, ok)
            return self._send_version()
        return self._ack(m, unsupported)

    def _set_mode(self, main: int, sub: int) -> int:
        q = self.q
        if main == _OFFBOARD:
            if self.t - self.setpoint_t > self.p.offboard_loss_s:
                return int(mav.MAV_RESULT_DENIED)  # PX4 wants setpoints before the switch
            self.mode = PX4_MODES["OFFBOARD"]
            self.applied = None
            return int(mav.MAV_RESULT_ACCEPTED)
        if main == _AUTO and sub == _LAND:
            if q.armed:
                q.command_land()
            self.mode = PX4_MODES["LAND"]
        elif main == _AUTO and sub == _RTL:
            if not q.armed:
                return int(mav.MAV_RESULT_DENIED)
            self.mode = PX4_MODES["RTL"]
            self.applied = None
        elif main == _AUTO and sub == _MISSION:
            if not self.mission:
                return int(mav.MAV_RESULT_DENIED)
            if self.mission_seq >= len(self.mission):
                self.mission_seq = 0
            self.mode = PX4_MODES["MISSION"]
            self.item_started = False
            self.applied = None
        elif main == _AUTO and sub == _TAKEOFF:
            if not q.armed:
                return int(mav.MAV_RESULT_DENIED)
            h = self.params["MIS_TAKEOFF_ALT"]
            q.command_takeoff(h)
            self.takeoff_target_m = h
            self.mode = PX4_MODES["TAKEOFF"]
        elif (main == _AUTO and sub in (_LOITER, 0)) or main in (_MANUAL, _ALTCTL, _POSCTL):
            # Without a remote control the manual modes hold position too.
            self._enter_hold()
            self.mode = (main, sub if main == _AUTO else 0)
            if main == _AUTO:
                self.mode = PX4_MODES["HOLD"]
        else:
            return int(mav.MAV_RESULT_UNSUPPORTED)
        return int(mav.MAV_RESULT_ACCEPTED)

    # --- outgoing --------------------------------------------------------------------------
    def publish(self, force: bool = False) -> None:
        for msg_id, period in self.periods.items():
            if force or (math.isfinite(period) and self.t >= self.next_due[msg_id]):
                self._send(msg_id)
                self.next_due[msg_id] = self.t + (period if math.isfinite(period) else 0.0)

    def _send(self, msg_id: int) -> None:
        try:
            self._send_unchecked(msg_id)
        except OSError as exc:  # the ground station's port is not open (yet)
            log.debug("SITL send failed: %s", exc)

    def _send_unchecked(self, msg_id: int) -> None:
        q, mv = self.q, self.conn.mav
        pos = q.position_estimate
        vel = q.velocity
        heading_deg = heading_deg_from_yaw(q.yaw_estimate)
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if q.armed:
                base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
            state = mav.MAV_STATE_ACTIVE if q.armed else mav.MAV_STATE_STANDBY
            mv.heartbeat_send(
                mav.MAV_TYPE_QUADROTOR,
                mav.MAV_AUTOPILOT_PX4,
                base,
                px4_custom_mode(*self.mode),
                state,
            )
        elif msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
            frac = float(q.s.battery_frac)
            mv.sys_status_send(
                _SENSORS, _SENSORS, _SENSORS, 250, int(12600 * (0.85 + 0.15 * frac)), -1,
                round(100 * frac), 0, 0, 0, 0, 0, 0,
            )  # fmt: skip
        elif msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if not q.in_air:
                landed = mav.MAV_LANDED_STATE_ON_GROUND
            elif self.mode == PX4_MODES["TAKEOFF"]:
                landed = mav.MAV_LANDED_STATE_TAKEOFF
            elif q.s.landing:
                landed = mav.MAV_LANDED_STATE_LANDING
            else:
                landed = mav.MAV_LANDED_STATE_IN_AIR
            mv.extended_sys_state_send(mav.MAV_VTOL_STATE_MC, landed)
        elif msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
            pitch, roll = q.pitch_roll()
            w = q.omega_body  # FLU body rates -> FRD
            mv.attitude_send(
                self._ms(),
                roll,
                pitch,
                math.radians(heading_deg),
                float(w[0]),
                -float(w[1]),
                -float(w[2]),
            )
        elif msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            mv.local_position_ned_send(self._ms(), pos[1], pos[0], -pos[2], vel[1], vel[0], -vel[2])
        elif msg_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon, alt = geodetic_from_enu(pos.reshape(1, 3), self.origin)[0]
            rel = pos[2] - self.home_in_world[2]
            mv.global_position_int_send(
                self._ms(),
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                round(rel * 1000),
                round(vel[1] * 100),
                round(vel[0] * 100),
                round(-vel[2] * 100),
                round(heading_deg * 100) % 36000,
            )
        elif msg_id == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
            lat, lon, alt = geodetic_from_enu(pos.reshape(1, 3), self.origin)[0]
            mv.gps_raw_int_send(
                int(self.t * 1e6), mav.GPS_FIX_TYPE_3D_FIX, round(lat * 1e7),
                round(lon * 1e7), round(alt * 1000), 80, 120,
                round(100 * math.hypot(vel[0], vel[1])), 65535, 14,
            )  # fmt: skip
        elif msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
            h = self.home_in_world
            lat, lon, alt = geodetic_from_enu(h.reshape(1, 3), self.origin)[0]
            mv.home_position_send(
                round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                h[1], h[0], -h[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            )  # fmt: skip
        elif msg_id == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
            self._send_mission_current()
        elif msg_id == mav.MAVLINK_MSG_ID_BATTERY_STATUS:
            frac = float(q.s.battery_frac)
            cell_mv = int(3700 + 500 * frac)
            mv.battery_status_send(
                0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
                [cell_mv] * 3 + [65535] * 7, -1, -1, -1, round(100 * frac),
            )  # fmt: skip

    def _send_mission_current(self) -> None:
        n = len(self.mission)
        state = (
            mav.MISSION_STATE_NO_MISSION
            if n == 0
            else mav.MISSION_STATE_COMPLETE
            if self.mission_seq >= n
            else mav.MISSION_STATE_ACTIVE
            if self.mode == PX4_MODES["MISSION"]
            else mav.MISSION_STATE_NOT_STARTED
        )
        self.conn.mav.mission_current_send(min(self.mission_seq, max(n - 1, 0)), n, state)

    def _send_version(self) -> None:
        caps = (
            mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        )
        self.conn.mav.autopilot_version_send(
            caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
        )


class _MjpegHandler(http.server.BaseHTTPRequestHandler):
    server: _MjpegServer

    def do_GET(self) -> None:
        owner = self.server.owner
        if self.path.split("?")[0] != "/video.mjpg":
            self.send_error(404, "the stream is at /video.mjpg")
            return
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.send_header("Cache-Control", "no-cache")
        self.end_headers()
        with owner._jpeg_cond:
            owner.video_clients += 1
        seq = 0
        try:
            while not owner._stop.is_set():
                jpeg, seq = owner._next_jpeg(seq, 1.0)
                if jpeg is None:
                    continue
                head = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
                self.wfile.write(head.encode() + jpeg + b"\r\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            with owner._jpeg_cond:
                owner.video_clients -= 1

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("video: " + format, *args)


class _MjpegServer(socketserver.ThreadingMixIn, http.server.HTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], owner: Sitl) -> None:
        self.owner = owner
        super().__init__(address, _MjpegHandler)


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "ignore")
    return str(raw).rstrip("\x00")

"""The SITL's camera and gimbal, as MAVLink components: a camera (camera protocol v2, its own
component id, MAV_COMP_ID_CAMERA by default) whose stills are served over HTTP, and a gimbal
(gimbal protocol v2): the gimbal manager in the autopilot, as PX4 runs it, for a MAVLink gimbal
device of its own (MAV_COMP_ID_GIMBAL, 154).

Camera: HEARTBEAT (MAV_TYPE_CAMERA) at 1 Hz; CAMERA_INFORMATION, CAMERA_SETTINGS,
STORAGE_INFORMATION, CAMERA_CAPTURE_STATUS, VIDEO_STREAM_INFORMATION and CAMERA_IMAGE_CAPTURED
(by sequence number or range) on MAV_CMD_REQUEST_MESSAGE (and the older REQUEST_CAMERA_* and
REQUEST_STORAGE_INFORMATION commands); MAV_CMD_IMAGE_START_CAPTURE (one photo, N photos or
an interval; a repeated single-capture sequence number is acked and not shot twice) and
IMAGE_STOP_CAPTURE; SET_CAMERA_MODE (image only) and STORAGE_FORMAT. Photos are taken no faster
than the camera's minimum interval; each is announced with CAMERA_IMAGE_CAPTURED (index from 0,
UTC time, position, camera attitude, an http:// file_url, or with ``SitlParams.photo_urls =
"mftp"`` an ``mftp://[;comp=100]/IMG_nnnn.jpg`` one served by the component's MAVLink FTP,
ftp.py).

Gimbal: from the autopilot GIMBAL_MANAGER_INFORMATION on request and GIMBAL_MANAGER_STATUS at
1 Hz; from the device HEARTBEAT (MAV_TYPE_GIMBAL) at 1 Hz, GIMBAL_DEVICE_INFORMATION on request
and GIMBAL_DEVICE_ATTITUDE_STATUS at 10 Hz with the simulated (rate-limited) attitude;
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, GIMBAL_MANAGER_SET_PITCHYAW, DO_MOUNT_CONTROL and
DO_GIMBAL_MANAGER_CONFIGURE.

Attitudes on the wire: quaternions (w, x, y, z) rotating the camera/gimbal frame (x forward
along the optical axis, y right, z down) into local NED, as MAVLink's gimbal messages use.
"""

from __future__ import annotations

import logging
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.core.frames import heading_deg_from_yaw
from orbitscan.core.geodesy import geodetic_from_enu
from orbitscan.sitl.checks import finite_or_none, refuse
from orbitscan.sitl.ftp import FtpServer, ftp_url
from orbitscan.sitl.px4 import mav
from orbitscan.sitl.state import Px4State

__all__ = ["GIMBAL_DEVICE_ID", "IMAGE_NAME", "CameraComponent", "quat_ned_from_euler"]

log = logging.getLogger(__name__)

GIMBAL_DEVICE_ID = 154  # MAV_COMP_ID_GIMBAL: the gimbal device is a component of its own
IMAGE_NAME = re.compile(r"IMG_\d{4,6}\.jpg")
_MiB = 1024 * 1024
_CAMERA_MSGS = {
    mav.MAVLINK_MSG_ID_CAMERA_INFORMATION,
    mav.MAVLINK_MSG_ID_CAMERA_SETTINGS,
    mav.MAVLINK_MSG_ID_STORAGE_INFORMATION,
    mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
    mav.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED,
    mav.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION,
    mav.MAVLINK_MSG_ID_VIDEO_STREAM_STATUS,
}
_LEGACY_REQUESTS = {
    mav.MAV_CMD_REQUEST_CAMERA_INFORMATION: mav.MAVLINK_MSG_ID_CAMERA_INFORMATION,
    mav.MAV_CMD_REQUEST_CAMERA_SETTINGS: mav.MAVLINK_MSG_ID_CAMERA_SETTINGS,
    mav.MAV_CMD_REQUEST_STORAGE_INFORMATION: mav.MAVLINK_MSG_ID_STORAGE_INFORMATION,
    mav.MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS: mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
    mav.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION: mav.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION,
}
_CAMERA_CMDS = {
    mav.MAV_CMD_IMAGE_START_CAPTURE,
    mav.MAV_CMD_IMAGE_STOP_CAPTURE,
    mav.MAV_CMD_SET_CAMERA_MODE,
    mav.MAV_CMD_STORAGE_FORMAT,
    *_LEGACY_REQUESTS,
}
GIMBAL_MSGS = {  # the gimbal manager's, sent by the autopilot
    mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION,
    mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS,
}
_DEVICE_MSGS = {
    mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION,
    mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
}


def quat_ned_from_euler(roll: float, pitch: float, yaw: float) -> list[float]:
    """(w, x, y, z) of the ZYX rotation yaw (clockwise from north), pitch (up), roll (rad),
    FRD into NED.

    >>> [round(v, 3) for v in quat_ned_from_euler(0.0, 0.0, math.pi / 2)]
    [0.707, 0.0, 0.0, 0.707]
    """
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


class CameraComponent:
    """The camera component and the gimbal manager; the SITL thread calls :meth:`handle` for
    every message, :meth:`tick` every loop and :meth:`finish` with each photo it took."""

    def __init__(self, st: Px4State, media_dir: Path, url_base: str, video_url: str) -> None:
        p = st.p
        self.comp = p.camera_component_id
        link = st.conn.mav.file  # the endpoint's gate to the UDP link
        self.mav = mav.MAVLink(link, srcSystem=p.system_id, srcComponent=self.comp)
        self.gimbal_mav = mav.MAVLink(link, srcSystem=p.system_id, srcComponent=GIMBAL_DEVICE_ID)
        self.mav.signing = self.gimbal_mav.signing = st.conn.mav.signing  # signed alike, if on
        self.media_dir = media_dir
        self.ftp = FtpServer(media_dir, self.mav)  # the stills over MAVLink FTP too
        self.mftp_urls = p.photo_urls == "mftp"
        self.url_base = url_base.rstrip("/")
        self.video_url = video_url
        self.spec = st.sim.spec
        self.size = (st.sim.intrinsics.width_px, st.sim.intrinsics.height_px)
        self.captured: list[Any] = []  # the CAMERA_IMAGE_CAPTURED of every photo, by index
        self.pending = 0  # photos asked for and not taken yet
        self.interval_s = 0.0  # > 0 while an interval capture runs ...
        self.interval_left = 0  # ... this many photos left (-1: until stopped)
        self.next_shot_t = 0.0
        self.last_shot_t = -math.inf
        self.last_seq = 0  # the last single-capture sequence number (param4)
        self.heartbeat_t = -math.inf
        self.heartbeat_wall = -math.inf  # monotonic s
        self.gimbal_t = -math.inf
        self.manager_t = -math.inf
        self.yaw_lock = False  # yaw held in the earth frame (GIMBAL_MANAGER_FLAGS_YAW_LOCK)
        self.yaw_target = 0.0  # rad, MAVLink sign (clockwise); vehicle or earth frame
        self.yaw_now = 0.0  # rad, vehicle frame, clockwise: the device's yaw, rate-limited
        self.primary = (0, 0)  # the gimbal manager's primary control (sysid, compid)

    # --- messages ----------------------------------------------------------------------
    def handle(self, st: Px4State, m: Any) -> bool:
        """Handle ``m`` if it is for the camera; True when it was."""
        kind = m.get_type()
        if kind == "FILE_TRANSFER_PROTOCOL" and int(m.target_component) == self.comp:
            self.ftp.handle(m)
            return True
        if kind not in ("COMMAND_LONG", "COMMAND_INT"):
            return False
        target = int(getattr(m, "target_component", 0))
        cmd = int(m.command)
        asks_camera_msg = (
            cmd == mav.MAV_CMD_REQUEST_MESSAGE and finite_or_none(m.param1) in _CAMERA_MSGS
        )
        if target == self.comp:
            self._command(st, m)
            return True
        if target == GIMBAL_DEVICE_ID:
            self._device_command(st, m)
            return True
        if target == 0 and (cmd in _CAMERA_CMDS or asks_camera_msg):
            self._command(st, m)
            return True
        return False

    def _ack(self, m: Any, result: int) -> None:
        self.mav.command_ack_send(m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _device_command(self, st: Px4State, m: Any) -> None:
        """A command to the gimbal device: only REQUEST_MESSAGE of its own messages."""
        msg_id = finite_or_none(m.param1)
        ok = int(m.command) == mav.MAV_CMD_REQUEST_MESSAGE and msg_id in _DEVICE_MSGS
        self.gimbal_mav.command_ack_send(
            m.command, mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_UNSUPPORTED, 0, 0,
            m.get_srcSystem(), m.get_srcComponent(),
        )  # fmt: skip
        if ok:
            self.send(st, int(msg_id or 0))

    def _command(self, st: Px4State, m: Any) -> None:  # long: one branch per command
        cmd = int(m.command)
        p = [finite_or_none(getattr(m, f"param{i}", 0.0)) for i in range(1, 5)]
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE or cmd in _LEGACY_REQUESTS:
            msg_id = _LEGACY_REQUESTS.get(cmd) or int(p[0] or 0)
            if msg_id not in _CAMERA_MSGS:
                return self._ack(m, mav.MAV_RESULT_UNSUPPORTED)
            if msg_id == mav.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED:
                return self._resend_captured(m, p)
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            return self.send(st, msg_id)
        if cmd == mav.MAV_CMD_IMAGE_START_CAPTURE:
            return self._start_command(st, m, p)
        if cmd == mav.MAV_CMD_IMAGE_STOP_CAPTURE:
            self.stop_capture(st)
            return self._ack(m, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_SET_CAMERA_MODE:
            image = p[1] == mav.CAMERA_MODE_IMAGE
            return self._ack(m, mav.MAV_RESULT_ACCEPTED if image else mav.MAV_RESULT_DENIED)
        if cmd == mav.MAV_CMD_STORAGE_FORMAT:
            for f in self.media_dir.glob("IMG_*.jpg"):
                f.unlink()
            self.captured.clear()
            return self._ack(m, mav.MAV_RESULT_ACCEPTED)
        return self._ack(m, mav.MAV_RESULT_UNSUPPORTED)

    def _start_command(self, st: Px4State, m: Any, p: list[float | None]) -> None:
        """IMAGE_START_CAPTURE: param1 the sensor (0 = all), param2 the interval (s), param3
        the number of photos (0 = until stopped), param4 a single capture's sequence number."""
        sensor, interval, count, seq = p
        if sensor is None or sensor not in (0, 1):
            refuse("IMAGE_START_CAPTURE", f"camera id {m.param1} (0 or 1 accepted)")
            return self._ack(m, mav.MAV_RESULT_DENIED)
        if interval is None or interval < 0 or count is None or count < 0:
            refuse("IMAGE_START_CAPTURE", f"interval {m.param2} s / count {m.param3}")
            return self._ack(m, mav.MAV_RESULT_DENIED)
        n = int(count)
        if n == 1 and seq is not None and seq > 0:
            if int(seq) == self.last_seq:  # a re-sent command: the photo is already coming
                return self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self.last_seq = int(seq)
        self._ack(m, mav.MAV_RESULT_ACCEPTED)
        self.start_capture(st, interval_s=interval, count=n)

    def _resend_captured(self, m: Any, p: list[float | None]) -> None:
        """REQUEST_MESSAGE(CAMERA_IMAGE_CAPTURED): param2 the first index (-1 = all), param3
        0 = that one, -1 = it and all after, else the last index of the range."""
        first = int(p[1]) if p[1] is not None else -1
        last_p = int(p[2]) if p[2] is not None else 0
        n = len(self.captured)
        lo = 0 if first < 0 else first
        hi = n - 1 if first < 0 or last_p == -1 else (lo if last_p == 0 else last_p)
        if not 0 <= lo < n:
            return self._ack(m, mav.MAV_RESULT_DENIED)
        self._ack(m, mav.MAV_RESULT_ACCEPTED)
        for msg in self.captured[lo : min(hi, n - 1) + 1]:
            self.mav.send(msg)

    # --- capture -------------------------------------------------------------------------
    def start_capture(self, st: Px4State, *, interval_s: float, count: int) -> None:
        """Photos: ``count`` of them (0 = until stopped) ``interval_s`` apart, or one now."""
        if interval_s > 0 and count != 1:
            self.interval_s = max(interval_s, self.spec.min_photo_interval_s)
            self.interval_left = count if count > 0 else -1
            self.next_shot_t = st.t
        else:
            self.pending += max(count, 1)

    def stop_capture(self, st: Px4State) -> None:
        self.interval_s = 0.0
        self.interval_left = 0

    def due(self, st: Px4State) -> bool:
        """True when a photo should be taken now (the server takes it and calls finish)."""
        if st.t - self.last_shot_t < self.spec.min_photo_interval_s:
            return False
        if self.pending > 0:
            return True
        return self.interval_s > 0 and self.interval_left != 0 and st.t >= self.next_shot_t

    def finish(self, st: Px4State, photo: Any) -> None:
        """Store a photo taken at ``photo.t_s`` and announce it (CAMERA_IMAGE_CAPTURED)."""
        self.last_shot_t = photo.t_s
        if self.pending > 0:
            self.pending -= 1
        elif self.interval_left != 0:
            self.next_shot_t = photo.t_s + self.interval_s
            if self.interval_left > 0:
                self.interval_left -= 1
        index = len(self.captured)
        name = f"IMG_{index + 1:04d}.jpg"
        ok = photo.jpeg is not None
        if ok:
            try:
                (self.media_dir / name).write_bytes(photo.jpeg)
            except OSError as exc:
                log.warning("SITL camera: %s not written: %s", name, exc)
                ok = False
        tel = photo.telemetry
        lat, lon, alt = geodetic_from_enu(tel.position_in_world.reshape(1, 3), st.origin)[0]
        rel = float(tel.position_in_world[2] - st.home_in_world[2])
        heading = math.radians(heading_deg_from_yaw(tel.yaw))
        q = quat_ned_from_euler(0.0, tel.gimbal_pitch, heading - tel.gimbal_yaw)
        url = ""
        if ok:
            url = ftp_url(self.comp, name) if self.mftp_urls else f"{self.url_base}/images/{name}"
        msg = self.mav.camera_image_captured_encode(
            round(photo.t_s * 1000) & 0xFFFFFFFF, st.unix_us(photo.t_s), 0,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), round(rel * 1000), q, index,
            1 if ok else 0, url.encode()[:205],
        )  # fmt: skip
        self.captured.append(msg)
        self.mav.send(msg)

    # --- the gimbal manager -----------------------------------------------------------------
    def set_gimbal(self, st: Px4State, pitch_deg: float, yaw_deg: float, flags: int = 0) -> None:
        """Point the gimbal (degrees, MAVLink signs: pitch up, yaw clockwise; NaN keeps an
        axis); ``flags`` with GIMBAL_MANAGER_FLAGS_YAW_LOCK holds yaw in the earth frame."""
        q = st.q
        if math.isfinite(pitch_deg):
            q.set_gimbal(math.radians(pitch_deg), q.s.gimbal_yaw)
        if math.isfinite(yaw_deg):
            self.yaw_lock = bool(flags & mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK)
            self.yaw_target = math.radians(yaw_deg)

    def gimbal_message(self, st: Px4State, m: Any) -> None:
        """GIMBAL_MANAGER_SET_PITCHYAW (radians, NaN keeps an axis)."""
        pitch, yaw = float(m.pitch), float(m.yaw)
        if any(math.isinf(v) for v in (pitch, yaw)) or not (
            math.isnan(pitch) or abs(pitch) <= math.pi
        ):
            refuse("GIMBAL_MANAGER_SET_PITCHYAW", f"pitch {pitch} / yaw {yaw} rad")
            return
        self.set_gimbal(st, math.degrees(pitch), math.degrees(yaw), int(m.flags))
        st.gimbal_cmd = (math.degrees(pitch), math.degrees(yaw))

    def configure(self, st: Px4State, m: Any) -> int:
        """DO_GIMBAL_MANAGER_CONFIGURE: param1/2 the primary control's sysid/compid (-2 =
        take it: the sender, -1 = leave, -3 = release)."""
        sysid, compid = (finite_or_none(m.param1), finite_or_none(m.param2))
        if sysid is None or compid is None:
            return int(mav.MAV_RESULT_DENIED)
        if sysid == -2:
            self.primary = (m.get_srcSystem(), m.get_srcComponent())
        elif sysid == -3:
            self.primary = (0, 0)
        elif sysid >= 0:
            self.primary = (int(sysid), int(compid))
        return int(mav.MAV_RESULT_ACCEPTED)

    def _update_gimbal(self, st: Px4State) -> None:
        """The device's yaw follows its target at the pitch axis's rate (the simulator's
        gimbal turns yaw at once); with yaw lock the target is in the earth frame."""
        q = st.q
        want = self.yaw_target
        if self.yaw_lock:  # earth frame -> vehicle frame (both clockwise)
            heading = math.radians(heading_deg_from_yaw(q.yaw_estimate))
            want = math.remainder(want - heading, 2 * math.pi)
        step = q.g.pitch_rate * st.p.tick_s
        err = math.remainder(want - self.yaw_now, 2 * math.pi)
        self.yaw_now += max(-step, min(step, err))
        q.s.gimbal_yaw = -self.yaw_now  # the simulator's gimbal yaw is counter-clockwise

    # --- streams -------------------------------------------------------------------------
    def tick(self, st: Px4State) -> None:
        self._update_gimbal(st)
        try:
            now = time.monotonic()  # heartbeats on the wall clock too (streams.publish)
            if st.t - self.heartbeat_t >= 1.0 or now - self.heartbeat_wall >= 1.0:
                self.heartbeat_t, self.heartbeat_wall = st.t, now
                self.mav.heartbeat_send(
                    mav.MAV_TYPE_CAMERA, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
                )
                self.gimbal_mav.heartbeat_send(
                    mav.MAV_TYPE_GIMBAL, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
                )
            if st.t - self.gimbal_t >= 0.1:
                self.gimbal_t = st.t
                self.send(st, mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS)
            if st.t - self.manager_t >= 1.0:
                self.manager_t = st.t
                self.send(st, mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS)
        except OSError as exc:
            log.debug("SITL camera send failed: %s", exc)

    def send(self, st: Px4State, msg_id: int) -> None:  # long: one branch per message
        """Send one camera or gimbal message now."""
        ms = st.ms()
        sp = self.spec
        if msg_id == mav.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            flags = mav.CAMERA_CAP_FLAGS_CAPTURE_IMAGE | mav.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
            w, h = self.size
            self.mav.camera_information_send(
                ms, _chars("orbitscan", 32), _chars(f"SITL {sp.key}", 32), 0,
                float(sp.focal_mm), float(sp.sensor_width_mm), float(sp.sensor_height_mm),
                w, h, 0, flags, 0, b"", GIMBAL_DEVICE_ID, 0,
            )  # fmt: skip
        elif msg_id == mav.MAVLINK_MSG_ID_CAMERA_SETTINGS:
            self.mav.camera_settings_send(ms, mav.CAMERA_MODE_IMAGE, math.nan, math.nan, 0)
        elif msg_id == mav.MAVLINK_MSG_ID_STORAGE_INFORMATION:
            used = sum(f.stat().st_size for f in self.media_dir.glob("IMG_*.jpg")) / _MiB
            total = 64 * 1024.0  # a 64 GiB card
            self.mav.storage_information_send(
                ms, 1, 1, mav.STORAGE_STATUS_READY, total, used, total - used, 90.0, 60.0,
                mav.STORAGE_TYPE_SD, b"sitl", mav.STORAGE_USAGE_FLAG_SET
                | mav.STORAGE_USAGE_FLAG_PHOTO,
            )  # fmt: skip
        elif msg_id == mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            shooting = 3 if self.interval_s > 0 else (1 if self.pending else 0)
            self.mav.camera_capture_status_send(
                ms, shooting, 0, self.interval_s, 0, 64 * 1024.0, len(self.captured), 0
            )
        elif msg_id in (
            mav.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION,
            mav.MAVLINK_MSG_ID_VIDEO_STREAM_STATUS,
        ):
            self._send_video_info(st, msg_id)
        else:
            self._send_gimbal(st, msg_id)

    def _send_video_info(self, st: Px4State, msg_id: int) -> None:
        w, h = st.p.video_size
        fov = math.degrees(2 * math.atan(w / 2 / st.sim.video_intrinsics.fx))
        flags = mav.VIDEO_STREAM_STATUS_FLAGS_RUNNING
        if msg_id == mav.MAVLINK_MSG_ID_VIDEO_STREAM_STATUS:
            self.mav.video_stream_status_send(1, flags, st.p.video_fps, w, h, 0, 0, round(fov))
            return
        self.mav.video_stream_information_send(
            1, 1, mav.VIDEO_STREAM_TYPE_TCP_MPEG, flags, st.p.video_fps, w, h, 0, 0, round(fov),
            b"mjpeg", self.video_url.encode()[:160], 0, 0,
        )  # fmt: skip

    def _send_gimbal(self, st: Px4State, msg_id: int) -> None:
        """The manager's messages come from the autopilot, the device's from the device."""
        q, mv = st.q, st.conn.mav
        ms = st.ms()
        if msg_id in (
            mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION,
            mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION,
        ):
            caps = (
                mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS
                | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS
                | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_FOLLOW
                | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_LOCK
                | mav.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_LOCK
                | mav.GIMBAL_MANAGER_CAP_FLAGS_SUPPORTS_INFINITE_YAW
            )
            limits = (0.0, 0.0, q.g.min_pitch, q.g.max_pitch, -math.pi, math.pi)
            if msg_id == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
                mv.gimbal_manager_information_send(ms, caps, GIMBAL_DEVICE_ID, *limits)
            else:  # the GIMBAL_DEVICE_CAP_FLAGS bits are the same as the manager's low bits
                self.gimbal_mav.gimbal_device_information_send(
                    ms, b"orbitscan", b"SITL gimbal", b"", 0, 0, 0, caps & 0xFFFF, 0, *limits, 0
                )
        elif msg_id == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS:
            flags = mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK | (
                mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK if self.yaw_lock else 0
            )
            mv.gimbal_manager_status_send(ms, flags, GIMBAL_DEVICE_ID, *self.primary, 0, 0)
        elif msg_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS:
            jp, jr = q.s.gimbal_jitter
            pitch = float(q.s.gimbal_pitch + jp)
            quat = quat_ned_from_euler(float(jr), pitch, self.yaw_now)
            heading = math.radians(heading_deg_from_yaw(q.yaw_estimate))
            flags = (
                mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
                | mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK
                | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
            )
            rate = float(np.sign(q.s.gimbal_pitch_target - q.s.gimbal_pitch) * q.g.pitch_rate)
            if q.gimbal_settled:
                rate = 0.0
            self.gimbal_mav.gimbal_device_attitude_status_send(
                0, 0, ms, flags, quat, 0.0, rate, 0.0, 0, heading, math.nan, 0
            )


def _chars(text: str, n: int) -> list[int]:
    """A uint8_t[n] field (pymavlink packs such arrays from a list of n numbers)."""
    return list(text.encode()[:n].ljust(n, b"\0"))

"""A scripted, kinematic vehicle for unit tests: no rendering, markers come as ground truth.

:class:`FakeVehicle` integrates the commanded body velocities with a first-order response on a
simulated clock, projects known marker positions into a pinhole camera, and exposes them in
``Frame.truth.markers_uv`` (the runner's ``detector="truth"`` reads them). Scripts make tests of
the unhappy paths easy: marker blackouts, a draining battery, wind readings.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera, wrap_angle
from orbitscan.core.telemetry import Frame, GroundTruth, Photo, Telemetry
from orbitscan.vehicles.base import Readiness, VehicleError

__all__ = ["FakeScript", "FakeVehicle"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FakeScript:
    """What goes wrong, as functions of the vehicle clock."""

    markers_hidden: Callable[[float], bool] = lambda t: False  # no marker visible at time t
    battery: Callable[[float], float] = lambda t: max(0.0, 1.0 - t / 1800.0)
    wind_m_s: Callable[[float], float] = lambda t: 0.0
    velocity_noise_m_s: float = 0.0  # random velocity disturbance (std, per axis)
    yaw_rate_bias: float = 0.0  # rad/s, an unmodelled drift
    readiness: Readiness | None = None  # what readiness() reports; None: a ready PX4 drone


class FakeVehicle:
    """Kinematic point-mass drone with a stabilised camera (implements the Vehicle protocol)."""

    def __init__(
        self,
        *,
        markers_in_world: ArrayLike,
        start_position_in_world: ArrayLike,
        start_yaw: float,
        video: CameraIntrinsics,
        still: CameraIntrinsics | None = None,
        dt_s: float = 0.05,
        frame_period_s: float = 0.1,
        response_s: float = 0.3,
        min_photo_interval_s: float = 2.0,
        exposure_s: float = 0.002,
        script: FakeScript | None = None,
        seed: int = 0,
    ) -> None:
        self.markers = np.asarray(markers_in_world, dtype=float).reshape(-1, 3)
        p = np.asarray(start_position_in_world, dtype=float).reshape(3).copy()
        p[2] = 0.0
        self.position = p
        self.velocity = np.zeros(3)
        self.yaw = float(start_yaw)
        self.yaw_rate = 0.0
        self.gimbal_pitch = 0.0
        self.video = video
        self.still = still or video
        self.dt_s = dt_s
        self.frame_period_s = frame_period_s
        self.response_s = response_s
        self.min_photo_interval_s = min_photo_interval_s
        self.exposure_s = exposure_s
        self.script = script or FakeScript()
        self.rng = np.random.default_rng(seed)
        self.t_s = 0.0
        self.armed = False
        self.in_air = False
        self.landed_once = False
        self._setpoint = np.zeros(4)  # forward, left, up (m/s), yaw rate CCW (rad/s)
        self._last_photo_s = -math.inf
        self.commands: list[tuple[float, str, tuple[float, ...]]] = []
        self.closed = False

    # --- physics -------------------------------------------------------------------------
    def _advance(self, duration_s: float) -> None:
        n = max(1, round(duration_s / self.dt_s)) if duration_s > 0 else 0
        dt = duration_s / n if n else 0.0
        a = 1.0 - math.exp(-dt / self.response_s) if n else 0.0
        for _ in range(n):
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            fwd, left, up, wz = self._setpoint
            target = np.array([c * fwd - s * left, s * fwd + c * left, up])
            if self.script.velocity_noise_m_s > 0:
                target[:2] += self.rng.normal(0.0, self.script.velocity_noise_m_s, 2)
            self.velocity += a * (target - self.velocity)
            self.yaw_rate += a * (wz + self.script.yaw_rate_bias - self.yaw_rate)
            self.position = self.position + self.velocity * dt
            self.yaw = wrap_angle(self.yaw + self.yaw_rate * dt)
            if self.position[2] < 0.0:
                self.position[2] = 0.0
                self.velocity[2] = max(self.velocity[2], 0.0)
            self.t_s += dt

    def _log(self, name: str, *args: float) -> None:
        self.commands.append((self.t_s, name, tuple(float(a) for a in args)))

    # --- protocol ------------------------------------------------------------------------
    async def takeoff(self, height_m: float) -> None:
        self._log("takeoff", height_m)
        self.armed = self.in_air = True
        self._setpoint = np.array([0.0, 0.0, 1.0, 0.0])
        while self.position[2] < height_m - 0.02:
            self._setpoint[2] = min(1.0, 2.0 * (height_m - self.position[2]))
            self._advance(self.dt_s)
        self._setpoint[:] = 0.0
        self._advance(1.0)

    async def land(self) -> None:
        self._log("land")
        self._setpoint = np.array([0.0, 0.0, -0.8, 0.0])
        while self.position[2] > 0.0:
            self._advance(self.dt_s)
        self._setpoint[:] = 0.0
        self.velocity[:] = 0.0
        self.in_air = False
        self.armed = False
        self.landed_once = True

    async def hold(self) -> None:
        self._log("hold")
        self._setpoint[:] = 0.0

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        self._log("set_gimbal", pitch_rad)
        self.gimbal_pitch = float(pitch_rad)

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        self._log("send_stick", pitch, roll, yaw, throttle, duration_s)
        self._setpoint = np.array([pitch, -roll, throttle, -yaw])
        self._advance(duration_s)
        self._setpoint[:] = 0.0
        self._advance(3.0 * self.response_s)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        self._log("set_velocity", forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)
        self._setpoint = np.array([forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s])

    def _truth(self, intr: CameraIntrinsics) -> GroundTruth:
        pose = world_from_camera(self.position, self.yaw, self.gimbal_pitch)
        pc = transform_points(np.linalg.inv(pose), self.markers)
        uv = intr.project(pc)
        visible = intr.in_image(uv) & (pc[:, 2] > 0)
        if self.script.markers_hidden(self.t_s):
            visible = np.zeros(len(uv), dtype=bool)
        return GroundTruth(
            world_from_camera=pose,
            markers_uv=uv,
            markers_visible=visible,
            markers_in_world=self.markers,
        )

    def _telemetry(self) -> Telemetry:
        return Telemetry(
            t_s=self.t_s,
            position_in_world=self.position.copy(),
            velocity_in_world=self.velocity.copy(),
            yaw=self.yaw,
            yaw_rate=self.yaw_rate,
            gimbal_pitch=self.gimbal_pitch,
            height_agl_m=float(self.position[2]),
            battery_frac=float(self.script.battery(self.t_s)),
            armed=self.armed,
            in_air=self.in_air,
            wind_in_world=np.array([self.script.wind_m_s(self.t_s), 0.0, 0.0]),
        )

    async def capture_photo(self) -> Photo:
        wait = self._last_photo_s + self.min_photo_interval_s - self.t_s
        if wait > 0:
            self._advance(wait)
        self._log("capture_photo")
        self._last_photo_s = self.t_s
        # mid grey, not black: the runner's photo checks put an all-dark photo aside (T2)
        img: NDArray[np.uint8] = np.full(
            (self.still.height_px, self.still.width_px, 3), 128, np.uint8
        )
        return Photo(
            image=img,
            t_s=self.t_s,
            intrinsics=self.still,
            telemetry=self._telemetry(),
            exposure_s=self.exposure_s,
            truth=self._truth(self.still),
        )

    async def reference_photo(self) -> Photo:
        return await self.capture_photo()

    async def frame(self) -> Frame:
        img: NDArray[np.uint8] = np.zeros((self.video.height_px, self.video.width_px, 3), np.uint8)
        return Frame(
            image=img,
            t_s=self.t_s,
            intrinsics=self.video,
            telemetry=self._telemetry(),
            truth=self._truth(self.video),
        )

    async def frames(self) -> AsyncIterator[Frame]:
        while not self.closed:
            yield await self.frame()
            self._advance(self.frame_period_s)

    async def telemetry(self) -> Telemetry:
        return self._telemetry()

    async def readiness(self) -> Readiness:
        """The scripted pre-flight state, by default a PX4 drone ready to fly."""
        if self.script.readiness is not None:
            return self.script.readiness
        return Readiness(
            link_age_s=0.0, autopilot="px4", system_id=1, gps_fix="FIX_3D", satellites=12,
            home_set=True, battery_frac=float(self.script.battery(self.t_s)),
            failsafe_params={"NAV_RCL_ACT": 2.0, "NAV_DLL_ACT": 2.0, "COM_LOW_BAT_ACT": 3.0},
            camera=True, gimbal=True, armed=self.armed, in_air=self.in_air,
        )  # fmt: skip

    async def sleep(self, duration_s: float) -> None:
        if duration_s < 0:
            raise VehicleError(
                "negative duration", action="sleep", params={"duration_s": duration_s}
            )
        self._advance(duration_s)

    async def close(self) -> None:
        self.closed = True

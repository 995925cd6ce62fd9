"""The simulator backend: a MuJoCo quadrotor in a scene, behind the Vehicle protocol.

The clock is simulated: every call that takes time (``sleep``, ``send_stick``, ``takeoff`` ...)
advances physics, as fast as the machine allows, or paced to the wall clock with
``realtime=True``. Frames and photos are rendered on demand at the current simulated time.
Same scene and seed, same calls: the same flight, bit for bit.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import world_from_camera as make_world_from_camera
from orbitscan.core.telemetry import Frame, GroundTruth, Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.sim.camera import (
    PhotometricParams,
    apply_photometrics,
    blur_displacement_px,
    motion_blur,
    skip_photometrics,
)
from orbitscan.sim.drone.params import (
    BatteryParams,
    ControllerParams,
    EstimatorParams,
    ExecutionErrorParams,
    GimbalParams,
    QuadrotorParams,
)
from orbitscan.sim.drone.quadrotor import Quadrotor
from orbitscan.sim.scene import Scene
from orbitscan.sim.target import CarTarget
from orbitscan.sim.world import look_at
from orbitscan.sim.world_pool import open_world, release_world
from orbitscan.vehicles.base import VehicleError

__all__ = ["SimVehicle", "SimVehicleParams"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True, slots=True)
class SimVehicleParams:
    """When the simulated vehicle's blocking calls return."""

    # send_stick returns settled: slower than settle_speed_m_s and turning slower than
    # settle_yaw_rate for settle_dwell_s, or (in gusts the drone is never that calm for long)
    # holding its point at under gust_hold_speed_m_s for gust_hold_s; at most settle_timeout_s.
    settle_speed_m_s: float = 0.05
    settle_yaw_rate: float = 0.02  # rad/s
    settle_dwell_s: float = 0.1
    gust_hold_speed_m_s: float = 0.1
    gust_hold_s: float = 0.3
    settle_timeout_s: float = 8.0
    # takeoff returns within takeoff_tolerance_m of the height, climbing slower than
    # takeoff_speed_m_s, after takeoff_dwell_s more.
    takeoff_tolerance_m: float = 0.05
    takeoff_speed_m_s: float = 0.1
    takeoff_dwell_s: float = 0.5
    gimbal_timeout_s: float = 3.0  # set_gimbal waits at most this for the gimbal to settle

    def __post_init__(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def _project(
    k: CameraIntrinsics, world_from_camera: NDArray[np.float64], p_in_world: NDArray[np.float64]
) -> NDArray[np.float64]:
    inv = np.linalg.inv(world_from_camera)
    return k.project((inv[:3, :3] @ p_in_world + inv[:3, 3]).reshape(1, 3))[0]


class SimVehicle:
    """A simulated Phantom-class drone flying in ``scene`` (implements ``Vehicle``).

    Parameters
    ----------
    scene
        The resolved scene (:func:`orbitscan.sim.scene.load_scene`).
    seed
        Seeds wind gusts, execution errors, the state estimate and sensor noise.
    realtime
        Pace the simulated clock to the wall clock (for a live dashboard).
    video_size, still_size
        Live-frame and photo resolutions (width, height); ``still_size=None`` is the camera's
        full resolution (4000x3000 for the Phantom 4).
    render_stills
        False: a photo is taken (its pose, telemetry, truth, the camera's interval) but no still
        is rendered: its ``image`` is empty (0, 0, 3) and ``jpeg`` None. The random streams
        advance as if it had been, so the flight is the same photo for photo (a campaign that
        keeps no photos saves the largest render of the flight).
    fast_frames
        Render the video frames without shadows and anti-aliasing, the ground on a coarse
        grid (``SimWorld.render(fast=)``), with the sensor noise read from a bank
        (``apply_photometrics(noise_bank=)``): several times cheaper, but other pixels, so not
        the same flight as without it.
    physics_hz
        Physics and controller rate.
    video_fps
        Rate of :meth:`frames`.

    Examples
    --------
    >>> import asyncio
    >>> from orbitscan.sim.scene import load_scene
    >>> async def fly() -> bool:
    ...     v = SimVehicle(load_scene(), video_size=(160, 120), still_size=(160, 120))
    ...     await v.takeoff(2.0)
    ...     tel = await v.telemetry()
    ...     await v.close()
    ...     return abs(tel.height_agl_m - 2.0) < 0.2  # telemetry: the drone's own estimate
    >>> asyncio.run(fly())
    True
    """

    def __init__(
        self,
        scene: Scene,
        *,
        seed: int = 0,
        realtime: bool = False,
        video_size: tuple[int, int] = (640, 480),
        still_size: tuple[int, int] | None = None,
        physics_hz: float = 200.0,
        video_fps: float = 15.0,
        photometrics: PhotometricParams | None = None,
        quad: QuadrotorParams | None = None,
        controller: ControllerParams | None = None,
        errors: ExecutionErrorParams | None = None,
        gimbal: GimbalParams | None = None,
        estimator: EstimatorParams | None = None,
        shadow_size: int = 8192,
        params: SimVehicleParams | None = None,
        target: CarTarget | None = None,
        render_stills: bool = True,
        fast_frames: bool = False,
    ) -> None:
        self.scene = scene
        self.target = target
        self.render_stills = render_stills
        self.fast_frames = fast_frames
        self.params = params or SimVehicleParams()
        self.seed = seed
        self.realtime = realtime
        self.spec = find_camera(scene.camera)
        full = self.spec.intrinsics
        if still_size is None:
            self.intrinsics: CameraIntrinsics = full
        else:
            self.intrinsics = full.scaled(*still_size)
        self.video_intrinsics: CameraIntrinsics = full.cropped_to_aspect(*video_size)
        if video_fps <= 0:
            raise ValueError(f"video_fps must be > 0, got {video_fps}")
        self.video_fps = video_fps
        self.photometrics = photometrics or PhotometricParams()
        size = (
            max(self.intrinsics.width_px, self.video_intrinsics.width_px),
            max(self.intrinsics.height_px, self.video_intrinsics.height_px),
        )
        self.world = open_world(  # a new SimWorld, or a kept one (campaigns)
            scene,
            offscreen_size=size,
            physics_hz=physics_hz,
            quad=quad,
            shadow_size=shadow_size,
            target=target,
        )
        ss = np.random.SeedSequence([seed, 4242])
        phys_seed, cam_seed, tel_seed = ss.spawn(3)
        wind = scene.wind
        self.quad = Quadrotor(
            self.world.model,
            self.world.data,
            rng=np.random.default_rng(phys_seed),
            params=self.world.quad,
            controller=controller,
            errors=errors,
            gimbal=gimbal,
            estimator=estimator,
            battery=BatteryParams(
                capacity_wh=self.spec.battery_wh, hover_power_w=self.spec.hover_power_w
            ),
            wind_mean_in_world=wind.mean_in_world,
            control_every=max(1, round(physics_hz / 100.0)),  # flight controller at ~100 Hz
            gust_std_m_s=wind.gust_std_m_s,
            gust_time_s=wind.gust_time_s,
            gust_vertical_frac=wind.vertical_frac,
        )
        self._cam_rng = np.random.default_rng(cam_seed)
        self._tel_rng = np.random.default_rng(tel_seed)
        start = scene.start
        self.quad.place(start.position_in_world, start.yaw)
        self.quad.set_gimbal(start.gimbal_pitch)
        self.quad.s.gimbal_pitch = self.quad.s.gimbal_pitch_target
        self._dt = float(self.world.model.opt.timestep)
        self._last_photo_t = -math.inf
        self.shutter_s = self.spec.shutter_s  # the stills' exposure (set_shutter)
        self._wall0: float | None = None
        self._sim0 = 0.0
        self._closed = False

    @property
    def camera_height_landed_m(self) -> float:
        """The camera centre's height above the ground with the drone standing on it (m): the
        reported height is the airframe's above its take-off datum, 0 when landed."""
        p = self.quad.p
        return float(p.leg_height_m + p.camera_offset_in_body[2])

    # --- clock ---------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time (s) since the vehicle was created."""
        return float(self.world.data.time)

    async def _advance(self, duration_s: float) -> None:
        if duration_s <= 0:
            return
        n = round(duration_s / self._dt)
        chunk = max(1, round(0.05 / self._dt))
        done = 0
        while done < n:
            m = min(chunk, n - done)
            for _ in range(m):
                self.quad.step()
            done += m
            await self._pace()

    async def _pace(self) -> None:
        if not self.realtime:
            await asyncio.sleep(0)
            return
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._sim0 = now, self.t_s
        ahead = (self.t_s - self._sim0) - (now - self._wall0)
        await asyncio.sleep(max(0.0, ahead))

    async def _advance_until(self, done: object, timeout_s: float, step_s: float = 0.05) -> bool:
        t_end = self.t_s + timeout_s
        while self.t_s < t_end:
            if done():  # type: ignore[operator]
                return True
            await self._advance(step_s)
        return bool(done())  # type: ignore[operator]

    def _check_flyable(self, action: str) -> None:
        if self._closed:
            raise VehicleError("vehicle is closed", action=action)
        if self.quad.s.forced_landing:
            raise VehicleError("battery empty: forced landing", action=action)

    # --- Vehicle protocol ----------------------------------------------------------------
    async def takeoff(self, height_m: float) -> None:
        self._check_flyable("takeoff")
        if not 0.5 <= height_m <= 500:
            raise VehicleError(
                "height must be in [0.5, 500] m", action="takeoff", params={"height_m": height_m}
            )
        self.quad.command_takeoff(height_m)
        q = self.quad
        tol_m, slow_m_s = self.params.takeoff_tolerance_m, self.params.takeoff_speed_m_s

        def reached() -> bool:
            return abs(q.height_agl_m - height_m) < tol_m and abs(q.velocity[2]) < slow_m_s

        if not await self._advance_until(reached, timeout_s=30.0 + height_m / 1.5):
            raise VehicleError(
                "did not reach the height", action="takeoff", params={"height_m": height_m}
            )
        await self._advance(self.params.takeoff_dwell_s)

    async def land(self) -> None:
        q = self.quad
        if not q.armed:
            return
        q.command_land()
        ok = await self._advance_until(lambda: not q.armed, timeout_s=30.0 + q.height_agl_m)
        if not ok:
            raise VehicleError("did not touch down", action="land")

    async def hold(self) -> None:
        self.quad.set_setpoint(0.0, 0.0, 0.0, 0.0)

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        self.quad.set_gimbal(pitch_rad, yaw_rad)
        await self._advance_until(
            lambda: self.quad.gimbal_settled, timeout_s=self.params.gimbal_timeout_s, step_s=0.02
        )

    async def set_gimbal_rates(self, pitch_rate_rad_s: float, yaw_rate_rad_s: float) -> None:
        """The gimbal's angular-velocity feed-forward (rad/s): it pans on between commands."""
        self.quad.set_gimbal_rates(pitch_rate_rad_s, yaw_rate_rad_s)

    async def set_shutter(self, shutter_s: float) -> None:
        """The stills' exposure time (s), within the camera's fastest shutter and 1 s."""
        self.shutter_s = min(1.0, max(self.spec.fastest_shutter_s, float(shutter_s)))

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        """DJI virtual stick: ``pitch`` m/s forward, ``roll`` m/s right, ``yaw`` rad/s clockwise,
        ``throttle`` m/s up, held for ``duration_s``; then brake and hover. Returns settled."""
        self._check_flyable("send_stick")
        if duration_s < 0 or not math.isfinite(duration_s):
            raise VehicleError(
                "duration_s must be >= 0", action="send_stick", params={"duration_s": duration_s}
            )
        self.quad.set_setpoint(pitch, -roll, throttle, -yaw)
        await self._advance(duration_s)
        self.quad.set_setpoint(0.0, 0.0, 0.0, 0.0)
        q, sp = self.quad, self.params
        # Settled: slow in speed and yaw rate for a dwell, not at the first instant (a yaw
        # rate crossing zero at the peak of an overshoot, a speed dipping under the bound).
        # In gusts the drone is never that slow for long: then settled once the autopilot has
        # held its point for gust_hold_s.
        step_s = 0.02
        need = round(sp.settle_dwell_s / step_s)
        need_hold = round(sp.gust_hold_s / step_s)
        calm = held = 0

        def settled() -> bool:
            nonlocal calm, held
            speed = float(np.linalg.norm(q.velocity))
            still = speed < sp.settle_speed_m_s and abs(q.omega_body[2]) < sp.settle_yaw_rate
            calm = calm + 1 if still else 0
            held = held + 1 if q.holding and speed < sp.gust_hold_speed_m_s else 0
            return calm > need or held > need_hold

        await self._advance_until(settled, timeout_s=sp.settle_timeout_s, step_s=step_s)

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        self._check_flyable("set_velocity")
        self.quad.set_setpoint(forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)

    async def sleep(self, duration_s: float) -> None:
        await self._advance(duration_s)

    async def telemetry(self) -> Telemetry:
        return self._telemetry()

    def _telemetry(self) -> Telemetry:
        q = self.quad
        est = q.est
        rng = self._tel_rng
        pitch, roll = q.pitch_roll()
        pos = q.position_estimate + rng.normal(0.0, est.pos_noise_m, 3)
        return Telemetry(
            t_s=self.t_s,
            position_in_world=pos,
            velocity_in_world=q.velocity + rng.normal(0.0, est.velocity_noise_m_s, 3),
            yaw=float(q.yaw_estimate + rng.normal(0.0, est.yaw_noise)),
            pitch=pitch,
            roll=roll,
            yaw_rate=float(q.omega_body[2]),
            gimbal_pitch=float(q.s.gimbal_pitch + rng.normal(0.0, est.gimbal_noise)),
            gimbal_yaw=q.s.gimbal_yaw,
            height_agl_m=float(
                q.height_agl_m + q.s.pos_bias[2] + rng.normal(0.0, est.height_noise_m)
            ),
            battery_frac=q.s.battery_frac,
            armed=q.armed,
            in_air=q.in_air,
            wind_in_world=q.wind_now.copy(),
        )

    # --- camera --------------------------------------------------------------------------
    def camera_pose(self) -> NDArray[np.float64]:
        """True world_from_camera (optical frame) now: body position + gimbal, roll levelled."""
        q = self.quad
        offset = q.rotation @ np.asarray(q.p.camera_offset_in_body)
        jp, jr = q.s.gimbal_jitter
        return make_world_from_camera(
            q.position + offset,
            q.yaw,
            q.s.gimbal_pitch + jp,
            gimbal_yaw=q.s.gimbal_yaw,
            gimbal_roll=jr,
        )

    def _pose_after(self, dt_s: float, *, stabilised: bool = False) -> NDArray[np.float64]:
        """Camera pose extrapolated ``dt_s`` ahead with the current velocities (exposure end).

        The camera turns with the heading: ``stabilised`` takes the heading's own (ZYX yaw)
        rate, which a stabilised gimbal follows; without it the body's world-z rate, which also
        carries the roll/pitch wobble of a tilted body (the orbit's stills keep that one for
        now: their flights are compared byte for byte with earlier ones).
        """
        q = self.quad
        t = self.camera_pose()
        t2 = t.copy()
        t2[:3, 3] += q.velocity * dt_s
        if stabilised:
            pitch, roll = q.pitch_roll()
            _, wy, wz_body = (float(w) for w in q.omega_body)
            wz = (wy * math.sin(roll) + wz_body * math.cos(roll)) / max(1e-6, math.cos(pitch))
            g, (jp, jr) = q.s, q.s.gimbal_jitter  # the gimbal pans on through the exposure
            return make_world_from_camera(
                t[:3, 3] + q.velocity * dt_s,
                q.yaw + wz * dt_s,
                g.gimbal_pitch + jp + q.gimbal_pitch_rate * dt_s,
                gimbal_yaw=g.gimbal_yaw + q.gimbal_yaw_rate(wz) * dt_s,
                gimbal_roll=jr,
            )
        else:
            wz = float((q.rotation @ q.omega_body)[2])
        c, s = math.cos(wz * dt_s), math.sin(wz * dt_s)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        t2[:3, :3] = rz @ t[:3, :3]
        return t2

    def _sun_in_view(
        self, pose: NDArray[np.float64], k: CameraIntrinsics
    ) -> tuple[tuple[float, float] | None, float]:
        d = self.scene.sun.direction_to_sun
        d_cam = pose[:3, :3].T @ d
        off_axis = math.acos(max(-1.0, min(1.0, float(d_cam[2]))))
        if d_cam[2] <= 0:
            return None, off_axis
        uv = k.project(d_cam.reshape(1, 3) * 1e4)[0]
        return (float(uv[0]), float(uv[1])), off_axis

    def _shoot(
        self,
        pose: NDArray[np.float64],
        k: CameraIntrinsics,
        *,
        exposure_s: float,
        still: bool,
        on_drone: bool = True,
    ) -> tuple[NDArray[np.uint8], bytes, GroundTruth]:
        res = self.world.render(pose, k, fast=self.fast_frames and not still)
        image = res.image
        truth = res.truth
        if on_drone and self.target is not None and truth.target_visible:
            # Blur: the car's image motion during the exposure (the camera tracks it; a car
            # out of view is blurred like the rest of the scene, below).
            end = self._pose_after(exposure_s, stabilised=True)
            t0 = self.t_s
            d = _project(k, end, self.target.centre_at(t0 + exposure_s)) - _project(
                k, pose, self.target.centre_at(t0)
            )
            d = np.where(np.isfinite(d), d, 0.0)
            image = motion_blur(image, d)
            truth = dataclasses.replace(truth, target_image_velocity_px_s=d / exposure_s)
        elif on_drone:
            # Blur: image motion, during the exposure, of the point the camera looks at.
            end = self._pose_after(exposure_s)
            half_up = np.array([0.0, 0.0, 0.5 * self.scene.object.height_m])
            target = self.scene.object_centre_in_world + half_up
            image = motion_blur(image, blur_displacement_px(k, pose, end, target))
        sun_uv, off_axis = self._sun_in_view(pose, k)
        image, jpeg, _gain = apply_photometrics(
            image,
            self._cam_rng,
            self.photometrics,
            sun_uv=sun_uv,
            sun_off_axis=off_axis,
            still=still,
            noise_bank=self.fast_frames and not still,  # fast frames: banked sensor noise
        )
        return image, jpeg, truth

    def _skip_still(
        self, pose: NDArray[np.float64]
    ) -> tuple[NDArray[np.uint8], bytes | None, GroundTruth]:
        """A still not rendered: an empty image, the truth of its pose, and the camera's
        random draws made as :meth:`_shoot` makes them (the video frames after it get the same
        noise as in a flight that renders its stills)."""
        skip_photometrics(self._cam_rng, self.photometrics)
        truth = self.world.truth_now(pose, self.intrinsics)
        return np.zeros((0, 0, 3), np.uint8), None, truth

    async def frame(self) -> Frame:
        pose = self.camera_pose()
        k = self.video_intrinsics
        image, _jpeg, truth = self._shoot(pose, k, exposure_s=self.spec.shutter_s, still=False)
        return Frame(
            image=image, t_s=self.t_s, intrinsics=k, telemetry=self._telemetry(), truth=truth
        )

    async def frames(self) -> AsyncIterator[Frame]:
        period = 1.0 / self.video_fps
        next_t = self.t_s
        while not self._closed:
            if self.t_s < next_t:
                await self._advance(next_t - self.t_s)
            yield await self.frame()
            next_t = max(next_t + period, self.t_s)

    async def capture_photo(self) -> Photo:
        """A full-resolution still; waits on the sim clock for the camera's minimum interval."""
        if self._closed:
            raise VehicleError("vehicle is closed", action="capture_photo")
        wait = self._last_photo_t + self.spec.min_photo_interval_s - self.t_s
        if wait > 0:
            await self._advance(wait)
        pose = self.camera_pose()
        tel = self._telemetry()
        jpeg: bytes | None
        if self.render_stills:
            image, jpeg, truth = self._shoot(
                pose, self.intrinsics, exposure_s=self.shutter_s, still=True
            )
        else:
            image, jpeg, truth = self._skip_still(pose)
        self._last_photo_t = self.t_s
        return Photo(
            image=image,
            t_s=self.t_s,
            intrinsics=self.intrinsics,
            telemetry=tel,
            exposure_s=self.shutter_s,
            truth=truth,
            jpeg=jpeg,
        )

    async def reference_photo(self) -> Photo:
        """The photo of a marker taken by hand before take-off: a close view of the ball
        nearest to the start, for colour calibration (does not count as a flight photo)."""
        markers = self.scene.markers_in_world()
        if len(markers) == 0:
            raise VehicleError("the scene has no markers", action="reference_photo")
        start = self.scene.start.position_in_world
        i = int(np.argmin(np.linalg.norm(markers[:, :2] - start[:2], axis=1)))
        ball = markers[i]
        away = start[:2] - ball[:2]
        away /= max(float(np.linalg.norm(away)), 1e-9)
        r = self.scene.marker_radius_m
        eye = np.array([ball[0] + away[0] * 6 * r, ball[1] + away[1] * 6 * r, ball[2] + 4 * r])
        pose = look_at(eye, ball)
        image, jpeg, truth = self._shoot(
            pose, self.intrinsics, exposure_s=self.spec.shutter_s, still=True, on_drone=False
        )
        return Photo(
            image=image,
            t_s=self.t_s,
            intrinsics=self.intrinsics,
            telemetry=self._telemetry(),
            exposure_s=self.spec.shutter_s,
            truth=truth,
            jpeg=jpeg,
        )

    async def close(self) -> None:
        if not self._closed:
            self._closed = True
            release_world(self.world)

"""The runner's photo checks: every photo judged as it comes (core/photo_checks.py), a bad one
put aside and shot again at once (the vehicle stops first), the verdict and its figures logged,
the good one written to the dataset and counted in the mission's coverage.

A ``Capture`` with a ``gimbal_pitch`` is taken at that pitch: the gimbal tilts there right
before the shot and back to the guidance pitch right after it (within the photo interval), so
guidance keeps its view of the markers between the shots.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.execute import run_cpu
from orbitscan.app.record import FlightRecord
from orbitscan.core.frames import world_from_camera
from orbitscan.core.mission import Capture
from orbitscan.core.mission.shoot import photo_kept
from orbitscan.core.photo_checks import (
    CheckHistory,
    PhotoFigures,
    PhotoVerdict,
    judge_photo,
    measure_photo,
    overlap_from_poses,
    predicted_blur_px,
    remember_good,
)
from orbitscan.core.telemetry import Photo
from orbitscan.io.rejected import put_aside

__all__ = ["PhotoShooter"]


@dataclass(slots=True)
class PhotoShooter:
    """Takes the mission's photos for one flight and remembers the good ones' figures."""

    rec: FlightRecord
    guidance_pitch: float  # where the gimbal returns after a photo at its band pitch
    history: CheckHistory = field(default_factory=CheckHistory)
    markers_last: int = 0  # balls in the last analysed frame
    # that frame's image: what a photo without one (fly --images none) is judged on
    frame_last: NDArray[np.uint8] | None = None
    put_aside_count: int = 0
    reshots: int = 0
    marked: int = 0
    judge_s_max: float = 0.0  # the longest judgement (wall seconds)
    verdicts: list[dict[str, object]] = field(default_factory=list)

    def __post_init__(self) -> None:
        # a resumed sortie's coverage goes on from the earlier sorties' photos
        self.verdicts = [*self.rec.earlier_checks, *self.verdicts]

    async def capture(self, cmd: Capture) -> None:
        """Take the photo ``cmd`` asks for (after its delay, at its pitch), judge it, shoot
        again while a new shot can fix it, and keep the good one."""
        veh = self.rec.vehicle
        if cmd.delay_s > 0:
            await veh.sleep(cmd.delay_s)
        tilted = cmd.gimbal_pitch is not None
        if tilted:
            await veh.set_gimbal(float(cmd.gimbal_pitch))  # type: ignore[arg-type]
        try:
            await self._shoot_until_good(cmd)
        finally:
            if tilted:
                await veh.set_gimbal(self.guidance_pitch)

    async def _shoot_until_good(self, cmd: Capture) -> None:
        veh, params = self.rec.vehicle, self.rec.params
        assert params is not None
        attempt = 0
        failed: PhotoFigures | None = None
        while True:
            photo = await veh.capture_photo()
            wall0 = time.perf_counter()
            # CPU work off the event loop on a vehicle paced to the wall clock (app/execute.py)
            verdict = await run_cpu(veh, self._judge, photo, attempt, failed)
            # wall time, kept out of flight.jsonl (a seeded flight logs the same bytes)
            self.judge_s_max = max(self.judge_s_max, time.perf_counter() - wall0)
            self._log(photo, verdict, attempt)
            if verdict.action == "keep":
                await run_cpu(veh, self._keep, photo, verdict)
                return
            self.put_aside_count += 1
            await run_cpu(veh, self._put_aside, photo, verdict)
            if verdict.action == "mark":
                self.marked += 1
                return
            # a new shot from here can fix it: stop (the servo flies on otherwise) and take it
            # once the camera's interval allows; the paper loop is hovering already
            self.reshots += 1
            attempt += 1
            failed = verdict.figures
            await veh.set_velocity(0.0, 0.0, 0.0, 0.0)

    def _put_aside(self, photo: Photo, verdict: PhotoVerdict) -> None:
        if photo.image.size == 0:  # no still (--images none): its verdict is in the log only
            return
        put_aside(
            self.rec.run_dir,
            photo,
            index=self.put_aside_count,
            action=verdict.action,
            reasons="; ".join(verdict.reasons),
        )

    def _judge(self, photo: Photo, attempt: int, failed: PhotoFigures | None) -> PhotoVerdict:
        rec = self.rec
        params = rec.params
        assert params is not None
        tel = photo.telemetry
        b = rec.state.baseline
        # the aimed point: on the optical axis at the object's axis (the orbit's radius)
        radius = b.orbit_radius_m
        pitch = float(tel.gimbal_pitch)
        distance = radius / max(math.cos(pitch), 0.1) if math.isfinite(radius) else float("nan")
        blur = predicted_blur_px(
            tel.position_in_world,
            tel.velocity_in_world,
            float(tel.yaw),
            float(tel.yaw_rate),
            pitch,
            exposure_s=photo.exposure_s,
            distance_m=distance,
            camera=photo.intrinsics,
        )
        # in pixels of the full still, whatever size the photo is
        blur *= params.camera.still_fx_px / photo.intrinsics.fx
        pose = world_from_camera(np.asarray(tel.position_in_world, float), float(tel.yaw), pitch)
        prev = self.history.world_from_camera
        # the overlap on a surface at the marker trajectory (as --side-overlap plans it): on
        # the orbit the object's axis stays in the middle of every photo
        near = b.target_distance_m / max(math.cos(pitch), 0.1)
        overlap = (
            overlap_from_poses(prev, pose, photo.intrinsics, near)
            if prev is not None
            else float("nan")
        )
        est = rec.state.estimate
        offset = abs(float(getattr(est, "heading_error", float("nan"))))
        figures = measure_photo(
            self._judged_image(photo),
            blur_px=blur,
            markers=self.markers_last,
            object_offset=offset,
            overlap=overlap,
            params=params.photo,
        )
        return judge_photo(
            figures,
            self.history,
            camera=photo.intrinsics,
            reshoots=attempt,
            failed=failed,
            params=params.photo,
        )

    def _judged_image(self, photo: Photo) -> NDArray[np.uint8]:
        """The photo's image; for a photo without one (no still rendered: --images none) the
        last analysed frame's, so sharpness and exposure are judged on what exists."""
        if photo.image.size == 0 and self.frame_last is not None:
            return self.frame_last
        return photo.image

    def _keep(self, photo: Photo, verdict: PhotoVerdict) -> None:
        rec = self.rec
        params = rec.params
        assert params is not None
        tel = photo.telemetry
        rec.on_photo(photo)
        pose = world_from_camera(
            np.asarray(tel.position_in_world, float), float(tel.yaw), float(tel.gimbal_pitch)
        )
        self.history = remember_good(self.history, verdict.figures, pose, params.photo)
        state = rec.state
        rec.state = replace(
            state, shoot=photo_kept(state.shoot, state.level, float(tel.yaw), params)
        )

    def _log(self, photo: Photo, verdict: PhotoVerdict, attempt: int) -> None:
        f = verdict.figures
        row: dict[str, object] = {
            "action": verdict.action,
            "reasons": list(verdict.reasons),
            "attempt": attempt,
            "level": self.rec.state.level,
            "yaw": float(photo.telemetry.yaw),
            "gimbal_pitch": float(photo.telemetry.gimbal_pitch),
            "sharpness": f.sharpness,
            "sharpness_ratio": verdict.sharpness_ratio,
            "brightness": f.brightness,
            "brightness_ratio": verdict.brightness_ratio,
            "clipped_dark": f.clipped_dark,
            "clipped_bright": f.clipped_bright,
            "blur_px": f.blur_px,
            "markers": f.markers,
            "object_offset": f.object_offset,
            "overlap": f.overlap,
        }
        if photo.image.size == 0:  # sharpness and exposure are the last analysed frame's
            row["judged_on"] = "analysis frame"
        self.verdicts.append(row)
        self.rec.log.write("photo_check", photo.t_s, **row)

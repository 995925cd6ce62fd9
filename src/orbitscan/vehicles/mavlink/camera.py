"""Still photos over MAVLink: the camera protocol (take a photo, fetch the URL it reports), or the
newest video frame with ``MavlinkParams.stills_from_video``."""

from __future__ import annotations

import asyncio
import urllib.request

import numpy as np

from orbitscan.core.telemetry import Photo
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.video import MavlinkVideo

__all__ = ["MavlinkCamera"]


class MavlinkCamera(MavlinkVideo):
    """``capture_photo()`` on top of the link and the video."""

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

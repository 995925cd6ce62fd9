"""Live-video frames for the MAVLink backend, read with OpenCV (RTSP, HTTP MJPEG, a file).

Without ``MavlinkParams.video_url`` the frame calls raise :class:`VehicleError`: MAVLink itself
carries no video.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Any

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.telemetry import Frame
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.link import MavlinkLink
from orbitscan.vehicles.mavlink.params import MavlinkParams
from orbitscan.vehicles.video_reader import VideoReader

__all__ = ["MavlinkVideo"]


class MavlinkVideo(MavlinkLink):
    """``frame()``/``frames()`` from a video URL, with the link's telemetry."""

    def __init__(self, url: str, params: MavlinkParams | None = None) -> None:
        super().__init__(url, params)
        self._capture: VideoReader | None = None
        self._video_seq = 0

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

    async def _release(self) -> None:
        if self._capture is not None:
            self._capture.close()
            self._capture = None
        await super()._release()

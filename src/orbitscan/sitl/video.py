"""The SITL's HTTP server on loopback: the camera as an MJPEG stream
(``multipart/x-mixed-replace`` at /video.mjpg, which OpenCV's ``VideoCapture`` opens like a
drone's HTTP feed) and the camera component's stills at /images/IMG_nnnn.jpg.

Each part of the stream carries its capture time beside the JPEG, as a camera synchronised to
the autopilot's clock would give: ``X-Frame-Seq``, ``X-Capture-Time-Unix-Us`` (the vehicle's
wall clock, the one SYSTEM_TIME reports) and ``X-Time-Boot-Ms`` (the clock of ATTITUDE and the
position messages). Frames are rendered only while a client is connected; a slow client gets
the newest frame (the sequence number then skips).
"""

from __future__ import annotations

import contextlib
import http.server
import logging
import socketserver
import threading
from pathlib import Path
from typing import Any

__all__ = ["JpegFrames", "MediaServer", "MjpegServer"]

log = logging.getLogger(__name__)


class JpegFrames:
    """The newest camera frame as JPEG with its capture times, handed from the simulator
    thread to the stream's clients; counts the clients so that frames are rendered only while
    someone watches."""

    def __init__(self, stop: threading.Event) -> None:
        self._stop = stop
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._stamp: tuple[int, int] = (0, 0)  # unix us, boot ms
        self._seq = 0
        self.clients = 0

    def publish(self, image_rgb: Any, unix_us: int = 0, boot_ms: int = 0) -> None:
        import cv2

        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
        if ok:
            with self._cond:
                self._jpeg = buf.tobytes()
                self._stamp = (unix_us, boot_ms)
                self._seq += 1
                self._cond.notify_all()

    def next_after(self, after_seq: int, timeout_s: float) -> tuple[bytes | None, int]:
        """The first frame newer than ``after_seq`` (None on timeout or stop) and its number."""
        jpeg, seq, _ = self.next_stamped(after_seq, timeout_s)
        return jpeg, seq

    def next_stamped(
        self, after_seq: int, timeout_s: float
    ) -> tuple[bytes | None, int, tuple[int, int]]:
        """Like :meth:`next_after`, with the frame's (unix us, boot ms) capture times."""
        with self._cond:
            self._cond.wait_for(lambda: self._seq > after_seq or self._stop.is_set(), timeout_s)
            jpeg = self._jpeg if self._seq > after_seq else None
            return jpeg, self._seq, self._stamp

    def wake(self) -> None:
        """Wake the waiting clients (on stop)."""
        with self._cond:
            self._cond.notify_all()

    def add_client(self, n: int) -> None:
        with self._cond:
            self.clients += n

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()


class _MediaHandler(http.server.BaseHTTPRequestHandler):
    server: MediaServer

    def do_GET(self) -> None:
        path = self.path.split("?")[0]
        if path == "/video.mjpg":
            self._stream()
        elif path.startswith("/images/"):
            self._still(path[len("/images/") :])
        else:
            self.send_error(404, "the stream is at /video.mjpg, the stills at /images/")

    def _still(self, name: str) -> None:
        from orbitscan.sitl.camera import IMAGE_NAME

        media = self.server.media_dir
        f = media / name if media is not None and IMAGE_NAME.fullmatch(name) else None
        if f is None or not f.is_file():
            self.send_error(404, "no such image")
            return
        data = f.read_bytes()
        self.send_response(200)
        self.send_header("Content-Type", "image/jpeg")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        with contextlib.suppress(BrokenPipeError, ConnectionResetError):
            self.wfile.write(data)

    def _stream(self) -> None:
        frames = self.server.frames
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.send_header("Cache-Control", "no-cache")
        self.end_headers()
        frames.add_client(1)
        seq = 0
        try:
            while not frames.stopped:
                jpeg, seq, (unix_us, boot_ms) = frames.next_stamped(seq, 1.0)
                if jpeg is None:
                    continue
                head = (
                    "--frame\r\nContent-Type: image/jpeg\r\n"
                    f"Content-Length: {len(jpeg)}\r\nX-Frame-Seq: {seq}\r\n"
                    f"X-Capture-Time-Unix-Us: {unix_us}\r\nX-Time-Boot-Ms: {boot_ms}\r\n\r\n"
                )
                self.wfile.write(head.encode() + jpeg + b"\r\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            frames.add_client(-1)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("http: " + format, *args)


class MediaServer(socketserver.ThreadingMixIn, http.server.HTTPServer):
    """Serves ``frames`` at /video.mjpg and the photos in ``media_dir`` at /images/."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(
        self, address: tuple[str, int], frames: JpegFrames, media_dir: Path | None = None
    ) -> None:
        self.frames = frames
        self.media_dir = media_dir
        super().__init__(address, _MediaHandler)

    @property
    def base_url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host!s}:{port}"

    @property
    def url(self) -> str:
        """The video stream's URL."""
        return f"{self.base_url}/video.mjpg"


MjpegServer = MediaServer  # the name before stills were served too

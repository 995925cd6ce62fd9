"""The SITL camera as an HTTP MJPEG stream (``multipart/x-mixed-replace`` at /video.mjpg), which
OpenCV's ``VideoCapture`` opens like a drone's RTSP/HTTP feed. Frames are rendered only while
a client is connected."""

from __future__ import annotations

import http.server
import logging
import socketserver
import threading
from typing import Any

__all__ = ["JpegFrames", "MjpegServer"]

log = logging.getLogger(__name__)


class JpegFrames:
    """The newest camera frame as JPEG, handed from the simulator thread to the stream's
    clients; counts the clients so that frames are rendered only while someone watches."""

    def __init__(self, stop: threading.Event) -> None:
        self._stop = stop
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._seq = 0
        self.clients = 0

    def publish(self, image_rgb: Any) -> None:
        import cv2

        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
        if ok:
            with self._cond:
                self._jpeg = buf.tobytes()
                self._seq += 1
                self._cond.notify_all()

    def next_after(self, after_seq: int, timeout_s: float) -> tuple[bytes | None, int]:
        """The first frame newer than ``after_seq`` (None on timeout or stop) and its number."""
        with self._cond:
            self._cond.wait_for(lambda: self._seq > after_seq or self._stop.is_set(), timeout_s)
            return self._jpeg if self._seq > after_seq else None, self._seq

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


class _MjpegHandler(http.server.BaseHTTPRequestHandler):
    server: MjpegServer

    def do_GET(self) -> None:
        frames = self.server.frames
        if self.path.split("?")[0] != "/video.mjpg":
            self.send_error(404, "the stream is at /video.mjpg")
            return
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.send_header("Cache-Control", "no-cache")
        self.end_headers()
        frames.add_client(1)
        seq = 0
        try:
            while not frames.stopped:
                jpeg, seq = frames.next_after(seq, 1.0)
                if jpeg is None:
                    continue
                head = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
                self.wfile.write(head.encode() + jpeg + b"\r\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            frames.add_client(-1)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("video: " + format, *args)


class MjpegServer(socketserver.ThreadingMixIn, http.server.HTTPServer):
    """Serves ``frames`` to every client that opens /video.mjpg."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], frames: JpegFrames) -> None:
        self.frames = frames
        super().__init__(address, _MjpegHandler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host!s}:{port}/video.mjpg"

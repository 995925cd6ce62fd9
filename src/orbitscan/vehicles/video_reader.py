"""A video source read in a background thread that keeps only the newest frame, with the frame's
capture time when the source gives one.

Two readers behind one interface:

- HTTP(S) MJPEG (``multipart/x-mixed-replace``): the parts are parsed here, so that each part's
  own headers are read. ``X-Time-Boot-Ms`` (the autopilot's ``time_boot_ms`` clock, as the SITL
  and PTP-synchronised cameras give), ``X-Capture-Time-Unix-Us`` and ``X-Frame-Seq`` are kept
  with the frame; a source without them gives frames without a capture time.
- anything else OpenCV opens (RTSP, a file, an HTTP stream that is not multipart): no capture
  time. A file plays at its own frame rate, like a live stream.

Every frame carries ``arrival_s``, the reader's ``time.monotonic()`` when its bytes had arrived
(before decoding), so that a consumer without a capture time can still tell how old it is.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["VideoFrame", "VideoReader", "parse_part_headers"]

log = logging.getLogger(__name__)

MAX_PART_BYTES = 32 * 1024 * 1024  # one JPEG part larger than this ends the stream
MAX_HEADER_LINES = 64


@dataclass(frozen=True, kw_only=True, slots=True)
class VideoFrame:
    """One decoded frame.

    ``seq`` counts the frames this reader decoded (1, 2, ...); ``image`` is RGB uint8;
    ``arrival_s`` the reader's monotonic clock (s) when the frame had arrived; the rest come
    from the source when it gives them: its own frame number, the capture instant on the
    autopilot's boot clock (ms) and in Unix time (us).
    """

    seq: int
    image: NDArray[np.uint8]
    arrival_s: float
    source_seq: int | None = None
    time_boot_ms: int | None = None
    capture_unix_us: int | None = None


def parse_part_headers(lines: list[bytes]) -> dict[str, str]:
    """Header lines of one multipart part -> lower-case names to stripped values.

    >>> parse_part_headers([b"Content-Length: 12", b"X-Time-Boot-Ms:  345 "])
    {'content-length': '12', 'x-time-boot-ms': '345'}
    """
    out: dict[str, str] = {}
    for raw in lines:
        name, sep, value = raw.decode("latin-1").partition(":")
        if sep:
            out[name.strip().lower()] = value.strip()
    return out


def _int_header(headers: dict[str, str], name: str) -> int | None:
    value = headers.get(name)
    if value is None:
        return None
    try:
        return int(value)
    except ValueError:
        return None


def _decode_jpeg(data: bytes) -> NDArray[np.uint8] | None:
    import cv2

    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        return None
    return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


class VideoReader:
    """Reads a video source in a thread and keeps only the newest frame, so that a slow
    consumer never gets stale frames from a buffer. Build with :meth:`open`."""

    def __init__(
        self,
        produce: Callable[[Callable[[VideoFrame], None], Callable[[], bool]], None],
        release: Callable[[], None],
        interrupt: Callable[[], None] | None = None,
    ) -> None:
        self._produce = produce  # reads frames, put()s each, returns at the end or on stop
        self._release = release  # frees the source, in the reader's thread
        self._interrupt = interrupt  # wakes a blocked read from another thread
        self._cond = threading.Condition()
        self._latest: VideoFrame | None = None
        self._stop = False
        self.ended = False
        self.frames_read = 0
        self._thread = threading.Thread(target=self._run, name="mavlink-video", daemon=True)
        self._thread.start()

    @classmethod
    def open(cls, url: str, timeout_s: float = 10.0) -> VideoReader | None:
        """A reader of ``url``; None when it cannot be opened. An HTTP stream that gives no
        byte for ``timeout_s`` has ended."""
        if url.startswith(("http://", "https://")):
            opened = _open_http(url, timeout_s)
            if opened is None:
                return None
            conn, resp = opened
            ctype = resp.headers.get("Content-Type", "")
            if ctype.startswith("multipart/x-mixed-replace"):
                boundary = _boundary(ctype)
                return cls(
                    lambda put, stopped: _read_multipart(resp, boundary, put, stopped),
                    conn.close,
                    lambda: _close_http(conn),
                )
            _close_http(conn)
        return cls._open_cv(url)

    @classmethod
    def _open_cv(cls, url: str) -> VideoReader | None:
        import cv2

        cap = cv2.VideoCapture(url)
        if not cap.isOpened():
            cap.release()
            return None
        period_s = 0.0
        if os.path.exists(url):
            fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
            period_s = 1.0 / fps if 0 < fps < 1000 else 0.04
        return cls(lambda put, stopped: _read_cv(cap, period_s, put, stopped), cap.release)

    def _put(self, frame: VideoFrame) -> None:
        with self._cond:
            self._latest = frame
            self.frames_read = frame.seq
            self._cond.notify_all()

    def _run(self) -> None:
        try:
            self._produce(self._put, lambda: self._stop)
        except Exception as exc:  # a broken stream ends the reader; the consumer is told
            log.info("video stream ended: %s: %s", type(exc).__name__, exc)
        finally:
            with self._cond:
                self.ended = True
                self._cond.notify_all()
            self._release()

    def next_after(self, seq: int, timeout_s: float) -> VideoFrame | None:
        """The newest frame with a ``seq`` above ``seq``; None after ``timeout_s`` or at the end."""
        with self._cond:
            self._cond.wait_for(
                lambda: (self._latest is not None and self._latest.seq > seq) or self.ended,
                timeout_s,
            )
            if self._latest is not None and self._latest.seq > seq:
                return self._latest
            return None

    def close(self) -> None:
        """Stop the thread: the stream is closed under it, so a blocked read ends at once."""
        self._stop = True
        if self._interrupt is not None:
            self._interrupt()
        self._thread.join(timeout=5.0)


def _open_http(url: str, timeout_s: float) -> tuple[Any, Any] | None:
    """An HTTP GET of ``url``: (connection, response), None on any failure or a non-200."""
    import http.client
    import urllib.parse

    u = urllib.parse.urlsplit(url)
    kind = http.client.HTTPSConnection if u.scheme == "https" else http.client.HTTPConnection
    try:
        conn = kind(u.hostname or "", u.port, timeout=timeout_s)
        path = (u.path or "/") + (f"?{u.query}" if u.query else "")
        conn.request("GET", path)
        resp = conn.getresponse()
    except (OSError, ValueError, http.client.HTTPException) as exc:
        log.debug("video %s: %s", url, exc)
        return None
    if resp.status != 200:
        conn.close()
        return None
    return conn, resp


def _close_http(conn: Any) -> None:
    """Close the stream's socket; shutting it down first wakes a reader blocked on it."""
    import socket

    sock = getattr(conn, "sock", None)
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_RDWR)
    conn.close()


def _boundary(content_type: str) -> bytes:
    for piece in content_type.split(";"):
        name, _, value = piece.strip().partition("=")
        if name.lower() == "boundary" and value:
            value = value.strip('"')
            return (value if value.startswith("--") else "--" + value).encode("latin-1")
    return b"--"


def _read_multipart(
    resp: Any, boundary: bytes, put: Callable[[VideoFrame], None], stopped: Callable[[], bool]
) -> None:
    """Parse ``multipart/x-mixed-replace`` JPEG parts until the stream ends or ``stopped()``."""
    fp = resp.fp if getattr(resp, "fp", None) is not None else resp
    seq = 0
    while not stopped():
        line = fp.readline(1024)
        if not line:
            return  # the server closed the stream
        if not line.strip().startswith(boundary):
            continue
        lines: list[bytes] = []
        while len(lines) < MAX_HEADER_LINES:
            h = fp.readline(1024).rstrip(b"\r\n")
            if not h:
                break
            lines.append(h)
        headers = parse_part_headers(lines)
        n = _int_header(headers, "content-length")
        if n is None or not 0 < n <= MAX_PART_BYTES:
            raise ValueError(f"MJPEG part without a usable Content-Length ({n})")
        data = fp.read(n)
        if len(data) < n:
            return
        arrival = time.monotonic()
        image = _decode_jpeg(data)
        if image is None:
            continue  # a corrupt part: wait for the next one
        seq += 1
        put(
            VideoFrame(
                seq=seq,
                image=image,
                arrival_s=arrival,
                source_seq=_int_header(headers, "x-frame-seq"),
                time_boot_ms=_int_header(headers, "x-time-boot-ms"),
                capture_unix_us=_int_header(headers, "x-capture-time-unix-us"),
            )
        )


def _read_cv(
    cap: Any, period_s: float, put: Callable[[VideoFrame], None], stopped: Callable[[], bool]
) -> None:
    import cv2

    seq = 0
    next_t = time.monotonic()
    while not stopped():
        ok, bgr = cap.read()
        if not ok or bgr is None:
            return
        if period_s:
            next_t += period_s
            time.sleep(max(0.0, next_t - time.monotonic()))
        arrival = time.monotonic()
        seq += 1
        rgb = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        put(VideoFrame(seq=seq, image=rgb, arrival_s=arrival))

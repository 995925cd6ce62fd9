"""A video source (RTSP, HTTP MJPEG, a file: anything OpenCV opens) read in a background
thread that keeps only the newest frame."""

from __future__ import annotations

import os
import threading
import time
from typing import Any

import numpy as np

__all__ = ["VideoReader"]


class VideoReader:
    """Reads a video source in a thread and keeps only the newest frame (RGB), so that a slow
    consumer never gets stale frames from OpenCV's buffer. A file plays at its own frame rate,
    like a live stream."""

    def __init__(self, cap: Any, is_file: bool) -> None:
        self._cap = cap
        self._period_s = 0.0
        if is_file:
            import cv2

            fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
            self._period_s = 1.0 / fps if 0 < fps < 1000 else 0.04
        self._cond = threading.Condition()
        self._latest: tuple[int, Any] | None = None
        self._stop = False
        self.ended = False
        self._thread = threading.Thread(target=self._run, name="mavlink-video", daemon=True)
        self._thread.start()

    @classmethod
    def open(cls, url: str) -> VideoReader | None:
        import cv2

        cap = cv2.VideoCapture(url)
        if not cap.isOpened():
            cap.release()
            return None
        return cls(cap, is_file=os.path.exists(url))

    def _run(self) -> None:
        import cv2

        seq = 0
        next_t = time.monotonic()
        try:
            while not self._stop:
                ok, bgr = self._cap.read()
                if not ok or bgr is None:
                    break
                if self._period_s:
                    next_t += self._period_s
                    time.sleep(max(0.0, next_t - time.monotonic()))
                seq += 1
                rgb = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                with self._cond:
                    self._latest = (seq, rgb)
                    self._cond.notify_all()
        finally:
            with self._cond:
                self.ended = True
                self._cond.notify_all()
            self._cap.release()

    def next_after(self, seq: int, timeout_s: float) -> tuple[int, Any] | None:
        with self._cond:
            self._cond.wait_for(
                lambda: (self._latest is not None and self._latest[0] > seq) or self.ended,
                timeout_s,
            )
            if self._latest is not None and self._latest[0] > seq:
                return self._latest
            return None

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)

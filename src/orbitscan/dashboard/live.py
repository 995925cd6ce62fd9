"""One dashboard flight as the page sees it: built from the frames and the run's flight.jsonl.

The frames the mission takes arrive through the vehicle wrapper (:meth:`LiveFlight.on_frame`),
the analysis of each through flight.jsonl, tailed after every frame (:meth:`LiveFlight.ingest`):
its ``frame`` records carry the marker centres, alpha, y_T and the decision, its ``command`` and
``photo`` records are the history. A view is published only when a frame's record has arrived,
so image and overlays always match.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.config import FlyConfig
from orbitscan.core.telemetry import Frame, Telemetry
from orbitscan.dashboard.present import (
    command_entry,
    encode_jpeg_bytes,
    frame_overlay,
    num,
    telemetry_view,
)

__all__ = ["LiveFlight", "View"]


@dataclass(slots=True)
class View:
    """One analysed live frame: the image and what the mission saw in it."""

    seq: int
    t_s: float
    image: np.ndarray
    overlay: dict[str, Any]
    jpeg_data: bytes | None = None
    captured_ms: float | None = None  # wall clock (epoch ms) when the vehicle handed it over

    def jpeg(self) -> bytes:
        """The image as JPEG bytes, encoded once however many clients get it."""
        if self.jpeg_data is None:
            self.jpeg_data = encode_jpeg_bytes(self.image)
        return self.jpeg_data


@dataclass(slots=True)
class LiveFlight:
    """Everything that belongs to one flight (reset by each start)."""

    number: int
    cfg: FlyConfig
    run_dir: Path
    wall0: float = field(default_factory=time.monotonic)
    wall1: float | None = None
    phase: str = "preparing"
    progress: dict[str, Any] = field(default_factory=dict)
    telemetry: dict[str, Any] = field(default_factory=dict)
    decision: str = ""
    commands: list[dict[str, Any]] = field(default_factory=list)
    photos: list[dict[str, Any]] = field(default_factory=list)
    path: list[list[float]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    frames_analysed: int = 0
    lost_frames: int = 0
    y_t0: float | None = None
    view: View | None = None
    recent: deque[tuple[int, Frame, float]] = field(default_factory=lambda: deque(maxlen=12))
    on_view: Callable[[], None] | None = None  # told when a new view is published
    frame_seq: int = 0
    summary: dict[str, Any] | None = None
    error: str | None = None
    outcome: str | None = None
    log_offset: int = 0
    log_tail: bytes = b""

    # --- from the vehicle wrapper and the runner ------------------------------------------
    def on_frame(self, frame: Frame) -> None:
        self.frame_seq += 1
        self.recent.append((self.frame_seq, frame, time.time() * 1000.0))
        self.on_telemetry(frame.telemetry)

    def on_telemetry(self, t: Telemetry) -> None:
        self.telemetry = telemetry_view(t)
        p = np.asarray(t.position_in_world, float)
        last = self.path[-1] if self.path else None
        if last is None or math.hypot(p[0] - last[0], p[1] - last[1]) > 0.03:
            self.path.append([round(float(p[0]), 3), round(float(p[1]), 3), round(t.yaw, 4)])

    def on_progress(self, p: dict[str, Any]) -> None:
        self.progress = dict(p)
        self.phase = str(p.get("phase", self.phase))
        self.ingest()

    # --- flight.jsonl tail ----------------------------------------------------------------
    def ingest(self) -> None:
        """Read the records flight.jsonl gained since the last call."""
        path = self.run_dir / "flight.jsonl"
        try:
            with path.open("rb") as fh:
                fh.seek(self.log_offset)
                chunk = fh.read()
        except FileNotFoundError:
            return
        self.log_offset += len(chunk)
        data = self.log_tail + chunk
        lines = data.split(b"\n")
        self.log_tail = lines.pop()  # an incomplete last line waits for the next read
        for line in lines:
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            self._record(rec)

    def _record(self, rec: dict[str, Any]) -> None:
        kind = rec.get("kind")
        t_s = num(rec.get("t_s"), 2)
        if kind == "frame":
            self.frames_analysed += 1
            self.decision = str(rec.get("decision") or "")
            phase = str(rec.get("phase"))
            if phase in ("start", "climb"):
                self.y_t0 = None  # a new baseline follows (each level has its own)
            elif self.y_t0 is None and phase != "lost" and rec.get("y_t") is not None:
                self.y_t0 = float(rec["y_t"])  # the first analysed frame after the baseline
            if phase == "lost":
                self.lost_frames += 1
            self._publish_view(rec)
        elif kind == "command":
            self.commands.append(command_entry(rec, len(self.commands), len(self.photos) + 1))
        elif kind == "photo":
            pos = rec.get("telemetry_position") or rec.get("position_in_world") or [None, None]
            self.photos.append(
                {
                    "i": len(self.photos),
                    "t_s": t_s,
                    "image": rec.get("image"),
                    "xy": [num(pos[0], 3), num(pos[1], 3)],
                    "verdict": rec.get("verdict"),  # an in-flight photo check, where one ran
                }
            )
        elif kind == "event":
            msg = str(rec.get("message", ""))
            if msg == "summary":
                return
            self.events.append({"t_s": t_s, "message": msg, "error": rec.get("error")})

    def _publish_view(self, rec: dict[str, Any]) -> None:
        t = float(rec.get("t_s") or 0.0)
        match = next((sf for sf in reversed(self.recent) if abs(sf[1].t_s - t) < 2e-3), None)
        if match is None:
            return
        seq, frame, captured_ms = match
        overlay = frame_overlay(rec, frame, self.y_t0)
        self.view = View(
            seq=seq, t_s=round(t, 3), image=frame.image, overlay=overlay, captured_ms=captured_ms
        )
        if self.on_view is not None:
            self.on_view()

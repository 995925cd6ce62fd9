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
    shrink_image,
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
    light_data: dict[int, bytes] = field(default_factory=dict)  # width px -> the light JPEG

    def jpeg(self, width_px: int | None = None) -> bytes:
        """The image as JPEG bytes, encoded once however many clients get it; ``width_px``:
        the light stream's copy, shrunk to that width (never enlarged), also encoded once."""
        if width_px is not None and width_px < self.image.shape[1]:
            data = self.light_data.get(width_px)
            if data is None:
                data = self.light_data[width_px] = encode_jpeg_bytes(
                    shrink_image(self.image, width_px)
                )
            return data
        if self.jpeg_data is None:
            self.jpeg_data = encode_jpeg_bytes(self.image)
        return self.jpeg_data

    def encoded(self, width_px: int | None = None) -> bool:
        """Whether :meth:`jpeg` with ``width_px`` would return without encoding."""
        if width_px is not None and width_px < self.image.shape[1]:
            return width_px in self.light_data
        return self.jpeg_data is not None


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
    rejected: list[dict[str, Any]] = field(default_factory=list)  # photos the checks put aside
    last_check: dict[str, Any] | None = None  # the newest photo_check record (its photo follows)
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
        elif kind == "photo_check":
            self._photo_check(rec, t_s)
        elif kind == "photo":
            pos = rec.get("telemetry_position") or rec.get("position_in_world") or [None, None]
            check = self.last_check
            self.last_check = None
            kept = check is not None and check.get("t_s") == t_s
            self.photos.append(
                {
                    "i": len(self.photos),
                    "t_s": t_s,
                    "image": rec.get("image"),
                    "xy": [num(pos[0], 3), num(pos[1], 3)],
                    # the in-flight photo check, where one ran (its record precedes the photo's)
                    "verdict": check["verdict"] if kept and check else rec.get("verdict"),
                    "reasons": check["reasons"] if kept and check else [],
                }
            )
        elif kind == "event":
            msg = str(rec.get("message", ""))
            if msg == "summary":
                return
            self.events.append({"t_s": t_s, "message": msg, "error": rec.get("error")})

    def _photo_check(self, rec: dict[str, Any], t_s: float | None) -> None:
        """A ``photo_check`` record (app/shoot.py): a kept photo's verdict waits for its
        ``photo`` record; a photo put aside is in ``images/rejected/REJ_<n>.jpg``, n counting
        the photos put aside (io/rejected.py)."""
        action = str(rec.get("action") or "")
        reasons = [str(r) for r in rec.get("reasons") or []]
        if action == "keep":
            self.last_check = {"t_s": t_s, "verdict": "keep", "reasons": reasons}
            return
        self.rejected.append(
            {
                "i": len(self.rejected),
                "t_s": t_s,
                "image": f"rejected/REJ_{len(self.rejected) + 1:04d}.jpg",
                "verdict": action or "rejected",
                "reasons": reasons,
                "attempt": rec.get("attempt"),
            }
        )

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

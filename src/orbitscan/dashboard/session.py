"""One dashboard flight: runs the mission as an asyncio task and keeps what the page shows.

:class:`FlightSession` owns the operator's state machine::

    idle --start--> flying --pause--> pausing --(vehicle holds)--> paused --resume--> flying
    flying | pausing | paused --abort--> aborting --(touch-down)--> landed
    flying --(round complete, landed)--> landed;   any exception --> error
    landed | error --start--> flying (a new run folder)

The flight itself is :func:`orbitscan.app.fly.run_flight`, unchanged: pause goes through the
:class:`~orbitscan.vehicles.observed.ObservedVehicle` wrapper (the vehicle holds at the next
frame or motion call), abort through the runner's ``abort`` poll (the mission lands). What the
page shows comes from two sources: the frames the mission takes (via the wrapper) and the run's
flight.jsonl (tailed after every frame), whose ``frame`` records carry the marker centres, alpha,
y_T and the decision, and whose ``command`` and ``photo`` records are the command history. A view
is published only when a frame's analysis record has arrived, so image and overlays always match.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from orbitscan.app.config import FlyConfig
from orbitscan.app.fly import open_sim_vehicle
from orbitscan.core.frames import heading_deg_from_yaw
from orbitscan.core.guidance import YtEstimate, estimate_yt
from orbitscan.core.telemetry import Frame, Telemetry
from orbitscan.io.jsonable import to_jsonable
from orbitscan.vehicles.base import Vehicle
from orbitscan.vehicles.observed import ObservedVehicle

__all__ = ["Cursor", "FlightSession", "SessionError", "State", "format_command"]

log = logging.getLogger(__name__)

State = Literal["idle", "flying", "pausing", "paused", "aborting", "landed", "error"]
ACTIVE: frozenset[str] = frozenset({"flying", "pausing", "paused", "aborting"})
VehicleFactory = Callable[[FlyConfig, Any], Vehicle]


class SessionError(ValueError):
    """An operator action that the current state does not allow (HTTP 409)."""


@dataclass(slots=True)
class Cursor:
    """What one client has already received (see :meth:`FlightSession.updates`)."""

    flight: int = -1
    commands: int = 0
    path: int = 0
    photos: int = 0
    view: int = 0


@dataclass(slots=True)
class _View:
    """One analysed live frame: the image and what the mission saw in it."""

    seq: int
    t_s: float
    image: np.ndarray
    overlay: dict[str, Any]
    jpeg_b64: str | None = None


@dataclass(slots=True)
class _Flight:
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
    view: _View | None = None
    recent: deque[tuple[int, Frame]] = field(default_factory=lambda: deque(maxlen=12))
    frame_seq: int = 0
    summary: dict[str, Any] | None = None
    error: str | None = None
    outcome: str | None = None
    log_offset: int = 0
    log_tail: bytes = b""


def _num(x: Any, nd: int = 3) -> float | None:
    """A finite float rounded for the page, or None."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return round(v, nd) if math.isfinite(v) else None


def format_command(rec: dict[str, Any]) -> tuple[str, str]:
    """A one-line label and a kind (move, photo, gimbal, land, warn, hover) of a command record.

    >>> format_command({"command": "Stick", "pitch": 0.3, "roll": 0.0, "yaw": 0.0,
    ...                 "throttle": 0.0, "duration_s": 1.5})
    ('STICK pitch +0.30 m/s, 1.50 s', 'move')
    >>> format_command({"command": "Land", "reason": "operator abort"})
    ('LAND: operator abort', 'land')
    """
    name = str(rec.get("command", "?"))

    def sgn(key: str, unit: str, scale: float = 1.0, nd: int = 2) -> str | None:
        v = rec.get(key)
        if v is None or abs(float(v)) < 1e-9:
            return None
        return f"{float(v) * scale:+.{nd}f} {unit}"

    if name == "Stick":
        parts = [
            f"{label} {text}"
            for label, text in (
                ("pitch", sgn("pitch", "m/s")),
                ("roll", sgn("roll", "m/s")),
                ("yaw", sgn("yaw", "deg/s", 180 / math.pi, 1)),
                ("throttle", sgn("throttle", "m/s")),
            )
            if text is not None
        ]
        body = " ".join(parts) if parts else "neutral"
        return f"STICK {body}, {float(rec.get('duration_s') or 0.0):.2f} s", "move"
    if name == "Velocity":
        parts = [
            f"{label} {text}"
            for label, text in (
                ("fwd", sgn("forward_m_s", "m/s")),
                ("left", sgn("left_m_s", "m/s")),
                ("up", sgn("up_m_s", "m/s")),
                ("yaw", sgn("yaw_rate_rad_s", "deg/s", 180 / math.pi, 1)),
            )
            if text is not None
        ]
        return "VEL " + (" ".join(parts) if parts else "zero"), "move"
    if name == "Hover":
        return "HOVER", "hover"
    if name == "Capture":
        return "CAPTURE", "photo"
    if name == "SetGimbal":
        return f"GIMBAL pitch {math.degrees(float(rec.get('pitch') or 0.0)):+.1f} deg", "gimbal"
    if name == "Land":
        reason = rec.get("reason") or ""
        return ("LAND: " + reason) if reason else "LAND", "land"
    if name == "Warn":
        return f"WARN {rec.get('message', '')}", "warn"
    return name.upper(), "other"


class FlightSession:
    """The dashboard's flight: operator actions, live view, history (lives in the server loop).

    Parameters
    ----------
    cfg
        The flight configuration; ``cfg.out`` is the first run folder, later starts use
        ``<out>-2``, ``<out>-3`` ...
    scene
        The resolved scene (default: ``cfg.scene`` or the shipped default).
    vehicle_factory
        Builds the vehicle of one flight (default: the simulator with the config's seed,
        pacing and image sizes).
    history
        Command-history entries kept for the page.
    """

    def __init__(
        self,
        cfg: FlyConfig,
        *,
        scene: Any = None,
        vehicle_factory: VehicleFactory | None = None,
        history: int = 500,
    ) -> None:
        from orbitscan.sim.scene import load_scene

        self.cfg = cfg
        self.scene = scene if scene is not None else load_scene(cfg.scene)
        self.vehicle_factory: VehicleFactory = vehicle_factory or open_sim_vehicle
        self.history = history
        self.runs: dict[str, Path] = {}
        self.flight: _Flight | None = None
        self.vehicle: ObservedVehicle | None = None
        self._task: asyncio.Task[None] | None = None
        self._abort = False
        self._pause_wanted = False
        self._count = 0

    # --- operator actions -----------------------------------------------------------------
    @property
    def state(self) -> State:
        f = self.flight
        if f is None:
            return "idle"
        if self._task is not None and not self._task.done():
            if self._abort:
                return "aborting"
            if self._pause_wanted:
                return "paused" if self.vehicle is not None and self.vehicle.holding else "pausing"
            return "flying"
        return "error" if f.error is not None else "landed"

    async def start(self) -> dict[str, Any]:
        """Start a new flight (idle, landed or error); returns the new state."""
        if self.state in ACTIVE:
            raise SessionError(f"cannot start: the drone is {self.state}")
        self._count += 1
        out = Path(self.cfg.out)
        if self._count > 1:
            out = out.with_name(f"{out.name}-{self._count}")
        if out.name in self.runs and self.runs[out.name] != out:
            raise SessionError(f"run name {out.name!r} already used by {self.runs[out.name]}")
        cfg = replace(self.cfg, out=out)
        out.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileNotFoundError):
            (out / "flight.jsonl").unlink()  # the runner does too; we must not tail a stale one
        self.runs[out.name] = out
        self._abort = False
        self._pause_wanted = False
        self.vehicle = None
        self.flight = _Flight(number=self._count, cfg=cfg, run_dir=out)
        self._task = asyncio.get_running_loop().create_task(self._fly(self.flight))
        return self.snapshot()

    def pause(self) -> dict[str, Any]:
        """Hold in place at the next frame or motion call."""
        if self.state not in ("flying", "pausing", "paused"):
            raise SessionError(f"cannot pause: the drone is {self.state}")
        self._pause_wanted = True
        if self.vehicle is not None:
            self.vehicle.request_pause()
        return self.snapshot()

    def resume(self) -> dict[str, Any]:
        """Go on with the mission after a pause."""
        if self.state not in ("pausing", "paused"):
            raise SessionError(f"cannot resume: the drone is {self.state}")
        self._pause_wanted = False
        if self.vehicle is not None:
            self.vehicle.resume()
        return self.snapshot()

    def abort(self) -> dict[str, Any]:
        """Land now (the mission's land command, at its next frame)."""
        if self.state not in ACTIVE:
            raise SessionError(f"cannot abort: the drone is {self.state}")
        self._abort = True
        self._pause_wanted = False
        if self.vehicle is not None:
            self.vehicle.release()
        return self.snapshot()

    async def wait(self, timeout_s: float | None = None) -> None:
        """Until the current flight task ends (for tests and shutdown)."""
        if self._task is not None:
            await asyncio.wait_for(asyncio.shield(self._task), timeout_s)

    async def shutdown(self, timeout_s: float = 60.0) -> None:
        """Server stopping: abort and wait for the landing, cancel if it takes too long."""
        if self._task is None or self._task.done():
            return
        if self.state in ACTIVE and not self._abort:
            self.abort()
        try:
            await asyncio.wait_for(asyncio.shield(self._task), timeout_s)
        except TimeoutError:
            self._task.cancel()
            with contextlib.suppress(BaseException):
                await self._task

    # --- the flight task ------------------------------------------------------------------
    async def _fly(self, f: _Flight) -> None:
        from orbitscan.app.fly import run_flight

        inner: Vehicle | None = None
        try:
            await asyncio.sleep(0)  # let the start request answer before the scene is built
            inner = self.vehicle_factory(f.cfg, self.scene)
            self.vehicle = ObservedVehicle(
                inner,
                on_frame=lambda fr: self._on_frame(f, fr),
                on_telemetry=lambda t: self._telemetry(f, t),
            )
            if self._pause_wanted:
                self.vehicle.request_pause()
            f.phase = "takeoff"
            result = await run_flight(
                f.cfg,
                vehicle=self.vehicle,
                scene=self.scene,
                progress=lambda p: self._on_progress(f, p),
                abort=lambda: self._abort,
            )
            f.summary = result.summary
            f.outcome = "aborted" if self._abort else "completed"
            f.phase = "done"
        except asyncio.CancelledError:
            f.error = "cancelled (server stopped)"
            f.outcome = "failed"
            raise
        except Exception as exc:
            log.exception("flight failed")
            f.error = f"{type(exc).__name__}: {exc}"
            f.outcome = "failed"
            f.phase = "error"
        finally:
            f.wall1 = time.monotonic()
            self._ingest(f)
            if inner is not None:
                try:
                    self._telemetry(f, await inner.telemetry())  # on the ground now
                except Exception as exc:
                    log.warning("no telemetry after the flight: %s", exc)
                try:
                    await inner.close()
                except Exception as exc:
                    log.warning("closing the vehicle: %s", exc)

    def _on_frame(self, f: _Flight, frame: Frame) -> None:
        f.frame_seq += 1
        f.recent.append((f.frame_seq, frame))
        self._telemetry(f, frame.telemetry)

    def _telemetry(self, f: _Flight, t: Telemetry) -> None:
        p = np.asarray(t.position_in_world, float)
        v = np.asarray(t.velocity_in_world, float)
        wind = np.asarray(t.wind_in_world, float)
        f.telemetry = {
            "t_s": _num(t.t_s, 2),
            "position_m": [_num(x, 2) for x in p[:3]],
            "height_m": _num(t.height_agl_m, 2),
            "heading_deg": _num(heading_deg_from_yaw(t.yaw), 1),
            "gimbal_pitch_deg": _num(math.degrees(t.gimbal_pitch), 1),
            "speed_m_s": _num(float(np.linalg.norm(v[:2])), 2),
            "climb_m_s": _num(v[2], 2),
            "battery_frac": _num(t.battery_frac, 4),
            "wind_m_s": _num(float(np.linalg.norm(wind[:2])), 1),
            "in_air": bool(t.in_air),
        }
        last = f.path[-1] if f.path else None
        if last is None or math.hypot(p[0] - last[0], p[1] - last[1]) > 0.03:
            f.path.append([round(float(p[0]), 3), round(float(p[1]), 3), round(t.yaw, 4)])

    def _on_progress(self, f: _Flight, p: dict[str, Any]) -> None:
        f.progress = dict(p)
        f.phase = str(p.get("phase", f.phase))
        self._ingest(f)

    # --- flight.jsonl tail ----------------------------------------------------------------
    def _ingest(self, f: _Flight) -> None:
        path = f.run_dir / "flight.jsonl"
        try:
            with path.open("rb") as fh:
                fh.seek(f.log_offset)
                chunk = fh.read()
        except FileNotFoundError:
            return
        f.log_offset += len(chunk)
        data = f.log_tail + chunk
        lines = data.split(b"\n")
        f.log_tail = lines.pop()  # an incomplete last line waits for the next read
        import json

        for line in lines:
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            self._record(f, rec)

    def _record(self, f: _Flight, rec: dict[str, Any]) -> None:
        kind = rec.get("kind")
        t_s = _num(rec.get("t_s"), 2)
        if kind == "frame":
            f.frames_analysed += 1
            f.decision = str(rec.get("decision") or "")
            phase = str(rec.get("phase"))
            if phase in ("start", "climb"):
                f.y_t0 = None  # a new baseline follows (each level has its own)
            elif f.y_t0 is None and phase != "lost" and rec.get("y_t") is not None:
                f.y_t0 = float(rec["y_t"])  # the first analysed frame after the baseline
            if phase == "lost":
                f.lost_frames += 1
            self._publish_view(f, rec)
        elif kind == "command":
            label, ckind = format_command(rec)
            if ckind == "photo":
                label = f"CAPTURE #{len(f.photos) + 1}"
            f.commands.append(
                {"i": len(f.commands), "t_s": t_s, "label": label, "kind": ckind, **_raw(rec)}
            )
        elif kind == "photo":
            pos = rec.get("telemetry_position") or rec.get("position_in_world") or [None, None]
            f.photos.append(
                {
                    "i": len(f.photos),
                    "t_s": t_s,
                    "image": rec.get("image"),
                    "xy": [_num(pos[0], 3), _num(pos[1], 3)],
                }
            )
        elif kind == "event":
            msg = str(rec.get("message", ""))
            if msg == "summary":
                return
            f.events.append({"t_s": t_s, "message": msg, "error": rec.get("error")})

    def _publish_view(self, f: _Flight, rec: dict[str, Any]) -> None:
        t = float(rec.get("t_s") or 0.0)
        match = next((sf for sf in reversed(f.recent) if abs(sf[1].t_s - t) < 2e-3), None)
        if match is None:
            return
        seq, frame = match
        uv = np.asarray(rec.get("markers_uv") or [], float).reshape(-1, 2)
        k = frame.intrinsics
        pair = estimate_yt(uv, k)
        seg = None
        if isinstance(pair, YtEstimate):
            seg = [list(pair.left_uv), list(pair.right_uv)]
        alpha = rec.get("alpha")
        overlay = {
            "width": int(frame.image.shape[1]),
            "height": int(frame.image.shape[0]),
            "cx": round(k.cx, 2),
            "cy": round(k.cy, 2),
            "markers_uv": uv.round(1).tolist(),
            "rejected": [int(i) for i in rec.get("rejected") or []],
            "segment": seg,
            "y_t": _num(rec.get("y_t"), 1),
            "y_t0": _num(f.y_t0, 1),
            "alpha_deg": _num(math.degrees(alpha), 2) if alpha is not None else None,
            "heading_error_deg": (
                _num(math.degrees(rec["heading_error"]), 2)
                if rec.get("heading_error") is not None
                else None
            ),
            "distance_error_m": _num(rec.get("distance_error_m"), 3),
            "phase": rec.get("phase"),
            "decision": rec.get("decision") or "",
            "failure": rec.get("failure"),
        }
        f.view = _View(seq=seq, t_s=round(t, 3), image=frame.image, overlay=overlay)

    # --- what the page gets ---------------------------------------------------------------
    def scene_info(self) -> dict[str, Any]:
        """Static top-view context: markers, object, start (simulator truth)."""
        sc = self.scene
        markers = np.asarray(sc.markers_in_world(), float).reshape(-1, 3)
        centre = np.asarray(sc.object_centre_in_world, float)
        start = sc.start
        return {
            "name": sc.name,
            "markers_xy": markers[:, :2].round(3).tolist(),
            "centre_xy": [round(float(centre[0]), 3), round(float(centre[1]), 3)],
            "object_radius_m": _num(sc.object.radius_m, 3),
            "start_xy": np.asarray(start.position_in_world, float)[:2].round(3).tolist(),
        }

    def snapshot(self, *, commands: int = 20) -> dict[str, Any]:
        """The whole status as plain JSON (GET /api/state); ``commands`` latest history items."""
        f = self.flight
        cfg = f.cfg if f is not None else self.cfg
        out: dict[str, Any] = {
            "state": self.state,
            "config": {
                "controller": cfg.controller,
                "shots_per_round": cfg.shots_per_round,
                "levels": cfg.levels,
                "realtime": cfg.realtime,
                "detector": cfg.detector,
                "scene": self.scene.name,
                "video_size": list(cfg.video_size),
            },
        }
        if f is None:
            out.update(
                flight=0, phase="idle", run=None, telemetry={}, progress={}, counts={},
                last_commands=[], decision="", summary=None, error=None, outcome=None,
            )  # fmt: skip
            return out
        p = f.progress
        planned = cfg.shots_per_round * cfg.levels
        rounds = _num(p.get("rounds"), 3) or 0.0
        out.update(
            flight=f.number,
            phase=f.phase,
            run={
                "name": f.run_dir.name,
                "dir": str(f.run_dir),
                "report": f"/runs/{f.run_dir.name}/report.html"
                if (f.run_dir / "report.html").is_file() and self.state not in ACTIVE
                else None,
            },
            telemetry=f.telemetry,
            progress={
                "images": int(p.get("images", len(f.photos))),
                "images_planned": planned,
                "rounds": rounds,
                "levels": int(p.get("levels", cfg.levels)),
                "fraction": min(1.0, rounds / max(1, cfg.levels)),
            },
            counts={
                "frames": f.frames_analysed,
                "commands": len(f.commands),
                "photos": len(f.photos),
                "lost_frames": f.lost_frames,
                "pauses": self.vehicle.pauses if self.vehicle is not None else 0,
            },
            last_commands=f.commands[-commands:] if commands > 0 else [],
            decision=f.decision,
            summary=to_jsonable(f.summary) if f.summary is not None else None,
            error=f.error,
            outcome=f.outcome,
            elapsed_s=round((f.wall1 or time.monotonic()) - f.wall0, 1),
        )
        return out

    def updates(self, cursor: Cursor) -> dict[str, Any]:
        """What a client lacks since ``cursor`` (which is advanced): status, new history items,
        new path points and photos, and the newest view if it is newer than the client's."""
        f = self.flight
        msg: dict[str, Any] = {"type": "update", "status": self.snapshot(commands=0)}
        number = f.number if f is not None else 0
        if cursor.flight != number:
            cursor.flight, cursor.commands, cursor.path, cursor.photos, cursor.view = (
                number, 0, 0, 0, 0,
            )  # fmt: skip
            msg["reset"] = True
            msg["scene"] = self.scene_info()
        if f is None:
            return msg
        msg["commands"] = f.commands[cursor.commands :][-self.history :]
        msg["path"] = f.path[cursor.path :]
        msg["photos"] = f.photos[cursor.photos :]
        cursor.commands, cursor.path, cursor.photos = len(f.commands), len(f.path), len(f.photos)
        view = f.view
        if view is not None and view.seq > cursor.view:
            cursor.view = view.seq
            msg["frame"] = {
                "seq": view.seq,
                "t_s": view.t_s,
                "jpeg_b64": self._jpeg(view),
                **view.overlay,
            }
        return msg

    @staticmethod
    def _jpeg(view: _View) -> str:
        if view.jpeg_b64 is None:
            import cv2

            ok, buf = cv2.imencode(
                ".jpg", cv2.cvtColor(view.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 82]
            )
            if not ok:
                raise RuntimeError("JPEG encoding of the live frame failed")
            view.jpeg_b64 = base64.b64encode(buf.tobytes()).decode("ascii")
        return view.jpeg_b64


def _raw(rec: dict[str, Any]) -> dict[str, Any]:
    skip = {"kind", "t_s", "command"}
    return {"command": rec.get("command"), "args": {k: v for k, v in rec.items() if k not in skip}}

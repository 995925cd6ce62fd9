"""One dashboard flight: runs the mission as an asyncio task and keeps what the page shows.

:class:`FlightSession` owns the operator's state machine::

    idle --start--> flying --pause--> pausing --(vehicle holds)--> paused --resume--> flying
    flying | pausing | paused --abort--> aborting --(touch-down)--> landed
    flying --(round complete, landed)--> landed;   any exception --> error
    landed | error --start--> flying (a new run folder)

The flight itself is :func:`orbitscan.app.runner.run_flight`, unchanged: pause goes through the
:class:`~orbitscan.vehicles.observed.ObservedVehicle` wrapper (the vehicle holds at the next
frame or motion call), abort through the runner's ``abort`` poll (the mission lands). What the
page shows is a :class:`~orbitscan.dashboard.live.LiveFlight`, built from the frames the mission
takes (via the wrapper) and the run's flight.jsonl; dashboard/present.py encodes it as JSON.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from orbitscan.app.config import FlyConfig
from orbitscan.app.prepare import open_run_folder, open_sim_vehicle
from orbitscan.dashboard.groundwork import CalibrationStep, ReconstructionJob
from orbitscan.dashboard.live import LiveFlight
from orbitscan.dashboard.preflight import PreflightChecks
from orbitscan.dashboard.present import format_command, num, scene_view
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
    rejected: int = 0
    view: int = 0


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
    runs_dir
        Where finished runs are listed for replay (default: the folder holding ``cfg.out``).
    mavlink
        The MAVLink backend's timeouts and limits when the settings name a MAVLink vehicle
        (its video URL and camera come from the settings and the scene).
    track
        Tracking mode: each flight is a tracking run (app/track/) of this configuration (its
        ``out`` replaced by the flight's run folder) instead of the marker orbit; in the
        simulator the route's car drives the scene.
    """

    def __init__(
        self,
        cfg: FlyConfig,
        *,
        scene: Any = None,
        vehicle_factory: VehicleFactory | None = None,
        history: int = 500,
        runs_dir: Path | None = None,
        mavlink: Any = None,
        track: Any = None,
    ) -> None:
        from orbitscan.sim.scene import load_scene

        self.cfg = cfg
        self.scene = scene if scene is not None else load_scene(cfg.scene)
        self.vehicle_factory: VehicleFactory = vehicle_factory or open_sim_vehicle
        self.history = history
        self.runs: dict[str, Path] = {}
        self.runs_dir = Path(runs_dir) if runs_dir is not None else Path(cfg.out).parent
        self.flight: LiveFlight | None = None
        self.vehicle: ObservedVehicle | None = None
        self._task: asyncio.Task[None] | None = None
        self._abort = False
        self._pause_wanted = False
        self._count = 0
        self._jobs: set[asyncio.Task[None]] = set()
        self._changed = asyncio.Event()
        self.options: dict[str, Any] = {"vehicle": "simulator", "video": None, "force": ()}
        self.mavlink = mavlink  # MavlinkParams | None (imported only when a drone is flown)
        self.track = track  # TrackConfig | None: tracking mode
        self.checks = PreflightChecks()
        self.calibration = CalibrationStep(folder=self.runs_dir / ".dashboard")
        self.reconstruction: ReconstructionJob | None = None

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
        url = self.options["vehicle"]
        if url != "simulator":
            refusal = self.checks.refusal(url, self.options["force"])
            if refusal is not None:
                log.warning("refused start: %s", refusal)
                raise SessionError(f"cannot start: {refusal}")
        self._count += 1
        out = Path(self.cfg.out)
        if self._count > 1:
            out = out.with_name(f"{out.name}-{self._count}")
        if out.name in self.runs and self.runs[out.name] != out:
            raise SessionError(f"run name {out.name!r} already used by {self.runs[out.name]}")
        cfg = replace(self.cfg, out=out, run_folder="replace")
        # an earlier run there (a dashboard started again) is replaced whole, here, before the
        # page tails the log: deleting only its flight.jsonl once made the runner keep its
        # photos and poses.csv, and two flights mixed in one dataset
        open_run_folder(out, "replace")
        self.runs[out.name] = out
        self._abort = False
        self._pause_wanted = False
        self.vehicle = None
        self.flight = LiveFlight(number=self._count, cfg=cfg, run_dir=out, on_view=self._notify)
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

    def configure(self, settings: dict[str, Any]) -> dict[str, Any]:
        """Set what the next flight uses (validated by dashboard/settings.py); not in flight."""
        if self.state in ACTIVE:
            raise SessionError(f"cannot change the settings: the drone is {self.state}")
        from orbitscan.sim.scene import load_scene

        cfg = self.cfg
        changes: dict[str, Any] = {
            k: settings[k]
            for k in ("controller", "detector", "levels")
            if settings.get(k) is not None
        }
        if settings.get("shots") is not None:
            changes.update(shots_per_round=settings["shots"], side_overlap=None)
        if settings.get("side_overlap") is not None:
            changes.update(side_overlap=settings["side_overlap"])
        if settings.get("scene") is not None and settings["scene"] != cfg.scene:
            self.scene = load_scene(settings["scene"])
            changes["scene"] = settings["scene"]
        self.cfg = replace(cfg, **changes)
        for key in ("vehicle", "video"):
            if key in settings:
                self.options[key] = settings[key]
        if "force" in settings:
            self.options["force"] = tuple(settings["force"])
        log.info("settings for the next flight: %s", settings)
        return self.snapshot()

    async def encode_view(self, width_px: int | None = None) -> None:
        """JPEG-encode the newest view in a worker thread (not in the loop the flight runs in),
        at full size or shrunk to ``width_px`` (the light stream)."""
        f = self.flight
        view = f.view if f is not None else None
        if view is not None and not view.encoded(width_px):
            await asyncio.to_thread(view.jpeg, width_px)

    def _notify(self) -> None:
        """A new view: wake every feed waiting in :meth:`wait_change`."""
        event, self._changed = self._changed, asyncio.Event()
        event.set()

    async def wait_change(self, timeout_s: float) -> None:
        """Until a new view is published, or ``timeout_s`` passed."""
        try:
            await asyncio.wait_for(self._changed.wait(), timeout_s)
        except TimeoutError:
            pass
        except RuntimeError:  # a client served by another event loop (test clients): poll
            await asyncio.sleep(timeout_s)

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

    async def _open_vehicle(self, cfg: FlyConfig) -> Vehicle:
        """The simulator (or the given factory), or the MAVLink drone the settings name."""
        url = self.options["vehicle"]
        if url == "simulator" and self.track is not None:
            from orbitscan.app.track.runner import open_sim_vehicle as open_tracking_sim
            from orbitscan.io.routes import load_route

            return open_tracking_sim(self.track, self.scene, load_route(self.track.route))
        if url == "simulator":
            return self.vehicle_factory(cfg, self.scene)
        from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

        base = self.mavlink if self.mavlink is not None else MavlinkParams()
        params = replace(base, video_url=self.options["video"], camera=self.scene.camera)
        return await MavlinkVehicle.connect(url, params)

    async def run_checks(self) -> dict[str, Any]:
        """Connect to the MAVLink vehicle the settings name, run the pre-flight checks
        (app/vehicle_checks.py), close the link; the results are in the snapshot's ``checks``."""
        from orbitscan.app.vehicle_checks import run_vehicle_checks

        url = self.options["vehicle"]
        if url == "simulator":
            raise SessionError("the simulator has no pre-flight checks: choose a MAVLink vehicle")
        if self.state in ACTIVE:
            raise SessionError(f"cannot run the pre-flight checks: the drone is {self.state}")
        if self.checks.state == "running":
            raise SessionError("the pre-flight checks are already running")
        self.checks.begin(url)
        try:
            vehicle = await self._open_vehicle(self.cfg)
        except Exception as exc:
            self.checks.fail(f"{type(exc).__name__}: {exc}")
            log.warning("pre-flight checks of %s: %s", url, exc)
            return self.snapshot()
        try:
            results = await run_vehicle_checks(vehicle)
            self.checks.finish(results)
            for r in results:
                log.info("pre-flight %s", r.line)
        except Exception as exc:
            self.checks.fail(f"{type(exc).__name__}: {exc}")
        finally:
            await vehicle.close()
        return self.snapshot()

    async def reference_photo(self) -> dict[str, Any]:
        """Take the reference photo of one ball (before the flight) for the calibration."""
        if self.state in ACTIVE:
            raise SessionError(f"cannot take a reference photo: the drone is {self.state}")
        vehicle = await self._open_vehicle(self.cfg)
        try:
            take = getattr(vehicle, "reference_photo", None)
            if take is None:
                raise SessionError("this vehicle takes no reference photo: give a calibration file")
            photo = await take()
        finally:
            await vehicle.close()
        return self.calibration.set_photo(photo.image)

    async def reconstruct(self, name: str) -> dict[str, Any]:
        """Start the reconstruction of the finished run ``name`` (one at a time, on the ground)."""
        job = self.reconstruction
        if job is not None and job.state == "running":
            raise SessionError(f"the reconstruction of {job.run} is still running")
        if self.state in ACTIVE:
            raise SessionError(f"not while the drone is {self.state} (the flight needs the CPU)")
        root = self.run_folder(name)
        if root is None or not (root / "images").is_dir():
            raise SessionError(f"no run {name!r} with images to reconstruct")
        self.reconstruction = ReconstructionJob(run=name, run_dir=root)
        task = asyncio.get_running_loop().create_task(self.reconstruction.run_job())
        self._jobs.add(task)
        task.add_done_callback(self._jobs.discard)
        return self.reconstruction.view()

    def run_folder(self, name: str) -> Path | None:
        """The run folder called ``name``: one of this session's, or one under ``runs_dir``."""
        from orbitscan.dashboard.replay import RUN_NAME

        if name in self.runs:
            return self.runs[name]
        if not RUN_NAME.fullmatch(name):
            return None
        root = self.runs_dir.resolve()
        d = (root / name).resolve()
        return d if d.parent == root and d.is_dir() else None

    # --- the flight task ------------------------------------------------------------------
    async def _fly(self, f: LiveFlight) -> None:
        from orbitscan.app.runner import run_flight

        inner: Vehicle | None = None
        try:
            await asyncio.sleep(0)  # let the start request answer before the scene is built
            inner = await self._open_vehicle(f.cfg)
            if self.options["vehicle"] != "simulator":
                await self._check_again(inner)
            self.vehicle = ObservedVehicle(inner, on_frame=f.on_frame, on_telemetry=f.on_telemetry)
            if self._pause_wanted:
                self.vehicle.request_pause()
            f.phase = "takeoff"
            if self.track is not None:
                from orbitscan.app.track.runner import run_track

                tracked = await run_track(
                    replace(self.track, out=str(f.run_dir)),
                    vehicle=self.vehicle,
                    progress=f.on_progress,
                    abort=lambda: self._abort,
                )
                f.summary = tracked.summary
            else:
                result = await run_flight(
                    f.cfg,
                    vehicle=self.vehicle,
                    scene=self.scene,
                    progress=f.on_progress,
                    abort=lambda: self._abort,
                    calibration=self.calibration.file,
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
            f.ingest()
            if inner is not None:
                try:
                    f.on_telemetry(await inner.telemetry())  # on the ground now
                except Exception as exc:
                    log.warning("no telemetry after the flight: %s", exc)
                try:
                    await inner.close()
                except Exception as exc:
                    log.warning("closing the vehicle: %s", exc)

    async def _check_again(self, vehicle: Vehicle) -> None:
        """The pre-flight checks once more, on the flight's own connection, before arming:
        VehicleChecksFailed (the flight ends in error, nothing armed) unless passed or forced."""
        from orbitscan.app.vehicle_checks import refuse_unless_forced, run_vehicle_checks

        results = await run_vehicle_checks(vehicle)
        self.checks.begin(self.options["vehicle"])
        self.checks.finish(results)
        refuse_unless_forced(results, self.options["force"])

    # --- what the page gets ---------------------------------------------------------------
    def scene_info(self) -> dict[str, Any]:
        """Static top-view context: markers, object, start (simulator truth)."""
        return scene_view(self.scene)

    def snapshot(self, *, commands: int = 20) -> dict[str, Any]:
        """The whole status as plain JSON (GET /api/state); ``commands`` latest history items."""
        f = self.flight
        cfg = f.cfg if f is not None else self.cfg
        out: dict[str, Any] = {
            "state": self.state,
            "config": {
                "mode": "track" if self.track is not None else "orbit",
                "route": self.track.route if self.track is not None else None,
                "controller": cfg.controller,
                "shots_per_round": cfg.shots_per_round,
                "levels": cfg.levels,
                "realtime": cfg.realtime,
                "detector": cfg.detector,
                "scene": self.scene.name,
                "scene_file": str(cfg.scene) if cfg.scene is not None else "default",
                "video_size": list(cfg.video_size),
                "side_overlap": cfg.side_overlap,
                "vehicle": self.options["vehicle"],
                "video": self.options["video"],
                "force": list(self.options["force"]),
                "calibration": "page" if self.calibration.file is not None else "reference photo",
            },
            "reconstruction": self.reconstruction.view() if self.reconstruction else None,
            "checks": None
            if self.options["vehicle"] == "simulator"
            else self.checks.view(self.options["vehicle"], self.options["force"]),
        }
        if f is None:
            out.update(
                flight=0, phase="idle", run=None, telemetry={}, progress={}, counts={},
                last_commands=[], decision="", summary=None, error=None, outcome=None,
            )  # fmt: skip
            return out
        p = f.progress
        planned = cfg.shots_per_round * cfg.levels
        rounds = num(p.get("rounds"), 3) or 0.0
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

    def updates(
        self, cursor: Cursor, *, frame: bool = True, width_px: int | None = None
    ) -> dict[str, Any]:
        """What a client lacks since ``cursor`` (which is advanced): status, new history items,
        new path points and photos, and (``frame``) the newest view if it is newer than the
        client's (its JPEG, shrunk to ``width_px`` if given, as ``frame["jpeg"]`` bytes, which
        the feed sends as a binary message after it)."""
        f = self.flight
        msg: dict[str, Any] = {"type": "update", "status": self.snapshot(commands=0)}
        number = f.number if f is not None else 0
        if cursor.flight != number:
            cursor.flight, cursor.commands, cursor.path, cursor.photos, cursor.view = (
                number, 0, 0, 0, 0,
            )  # fmt: skip
            cursor.rejected = 0
            msg["reset"] = True
            msg["scene"] = self.scene_info()
        if f is None:
            return msg
        msg["commands"] = f.commands[cursor.commands :][-self.history :]
        msg["path"] = f.path[cursor.path :]
        msg["photos"] = f.photos[cursor.photos :]
        msg["rejected"] = f.rejected[cursor.rejected :]
        cursor.rejected = len(f.rejected)
        cursor.commands, cursor.path, cursor.photos = len(f.commands), len(f.path), len(f.photos)
        view = f.view
        if frame and view is not None and view.seq > cursor.view:
            cursor.view = view.seq
            msg["frame"] = {
                "seq": view.seq,
                "t_s": view.t_s,
                "jpeg": view.jpeg(width_px),
                "captured_ms": view.captured_ms,
                **view.overlay,
            }
        return msg

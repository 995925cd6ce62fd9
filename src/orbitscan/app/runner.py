"""The flight runner: wires a vehicle, the marker-orbit mission and the run folder together.

:func:`run_flight` is the flight's outline. It prepares the outputs (app/prepare.py), calibrates
the marker colour from a reference photo (app/detector.py), takes off to the start pose
(app/preflight.py), then loops: newest video frame -> (modelled analysis latency) -> marker
detection -> :func:`orbitscan.core.mission.step` -> execute the commands (app/loop.py); every
frame and command goes to flight.jsonl, every photo to the dataset writer (app/record.py). On
any exception it holds, lands, and only then logs and closes what it wrote, so the run folder
stays valid and a failing log (a full disk) never keeps the drone in the air (app/summary.py
writes the summary either way).

The operator's ``abort`` acts in every phase: before the loop (take-off, the return above the
take-off spot, the probes) it stops the pre-flight at the next vehicle call, or at once on a
vehicle paced to the wall clock, then holds and lands; in the frame loop the mission lands on it
at its next frame, and a call that keeps the loop waiting longer than ``abort_grace_s`` (a slow
camera) is cancelled, then hold and land.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from orbitscan.app.config import FlyConfig
from orbitscan.app.detector import make_detector
from orbitscan.app.loop import ProgressFn, fly_loop
from orbitscan.app.params import RunnerParams
from orbitscan.app.preflight import preflight
from orbitscan.app.prepare import prepare_flight
from orbitscan.app.record import FlightRecord
from orbitscan.app.summary import finish_flight
from orbitscan.vehicles.base import Vehicle
from orbitscan.vehicles.guarded import AbortGuard, FlightAborted

__all__ = ["FlightResult", "run_flight"]

log = logging.getLogger(__name__)

T = TypeVar("T")


@dataclass(frozen=True, kw_only=True, slots=True)
class FlightResult:
    run_dir: Path
    summary: dict[str, Any]


async def run_flight(
    cfg: FlyConfig,
    *,
    vehicle: Vehicle | None = None,
    scene: Any = None,
    progress: ProgressFn | None = None,
    abort: Callable[[], bool] | None = None,
    calibration: str | Path | None = None,
    runner: RunnerParams | None = None,
) -> FlightResult:
    """Fly one marker-guided mission and write the run folder ``cfg.out``.

    ``vehicle`` defaults to the simulator on ``scene`` (default: ``cfg.scene`` or the shipped
    default scene). ``progress`` is called after each frame with a small status dict. ``abort``
    is polled in every phase; when it returns True the drone lands (in the frame loop the
    mission lands; before it, the pre-flight stops, holds and lands). ``calibration`` is a
    marker calibration file (:func:`orbitscan.io.calibration.save_calibration`) used instead of
    a reference photo: a MAVLink drone has none, so it needs one. ``runner`` tunes the runner
    itself (default :class:`RunnerParams`).
    """
    runner = runner if runner is not None else RunnerParams()
    rec = prepare_flight(cfg, vehicle=vehicle, scene=scene, calibration=calibration)
    try:
        detector = await make_detector(rec, runner)
        first = await _abortable(rec, abort, runner, lambda: preflight(rec, detector, runner))
        await _abortable(
            rec,
            abort,
            runner,
            lambda: fly_loop(rec, first, detector, runner, progress=progress, abort=abort),
            guard=False,  # the mission sees the abort at its next frame and lands ...
            grace_s=runner.abort_grace_s,  # ... unless a call keeps it waiting longer
            landing=lambda: rec.landed or rec.state.phase in ("landing", "done"),
        )
        rec.t_end = (await rec.vehicle.telemetry()).t_s
    except FlightAborted as exc:
        await _hold_and_land(rec, exc, message="operator abort: hold and land")
    except BaseException as exc:
        await _hold_and_land(rec, exc)
        raise
    finally:
        summary = await finish_flight(rec)
    return FlightResult(run_dir=rec.run_dir, summary=summary)


async def _abortable(
    rec: FlightRecord,
    abort: Callable[[], bool] | None,
    runner: RunnerParams,
    make: Callable[[], Coroutine[Any, Any, T]],
    *,
    guard: bool = True,
    grace_s: float = 0.0,
    landing: Callable[[], bool] = lambda: False,
) -> T:
    """Run ``make()`` so that ``abort`` stops it; FlightAborted when it does.

    With ``guard`` every vehicle call checks ``abort`` first (a simulator that never yields is
    stopped between calls). A watcher polls ``abort`` every ``runner.abort_poll_s`` of wall
    time and cancels a call in progress (a real take-off waits tens of seconds in one call)
    once the abort has stood for ``grace_s`` and the drone is not ``landing()`` already.
    """
    if abort is None:
        return await make()
    inner = rec.vehicle
    if guard:
        rec.vehicle = AbortGuard(inner, abort)
    task = asyncio.ensure_future(make())
    fired = False

    async def watch() -> None:
        nonlocal fired
        since: float | None = None
        while not task.done():
            if not abort():
                since = None
            else:
                since = time.monotonic() if since is None else since
                if time.monotonic() - since >= grace_s and not landing():
                    fired = True
                    task.cancel()
                    return
            await asyncio.sleep(runner.abort_poll_s)

    watcher = asyncio.ensure_future(watch())
    try:
        return await task
    except asyncio.CancelledError:
        if fired:
            raise FlightAborted("operator abort: the flight did not answer it in time") from None
        raise
    finally:
        watcher.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await watcher
        rec.vehicle = inner


async def _hold_and_land(
    rec: FlightRecord, exc: BaseException, *, message: str = "error: hold and land"
) -> None:
    """A flight never ends in the air: on any exception hold, then land, then log.

    Each step is tried whatever the one before did (a lost link fails the hold; the land is
    still sent). Logging comes last and its own failure (a full disk) is only logged.
    """
    rec.error = error = f"{type(exc).__name__}: {exc}"
    veh = rec.vehicle
    failures: list[str] = []
    try:
        await veh.hold()
    except Exception as exc2:
        failures.append(f"hold: {exc2}")
    if not rec.landed:
        try:
            await veh.land()
            rec.landed = True
        except Exception as exc2:
            failures.append(f"land: {exc2}")
    with contextlib.suppress(Exception):
        rec.t_end = (await veh.telemetry()).t_s
    for failure in failures:
        log.error("after %s, %s", error, failure)
    try:
        rec.log.write("event", rec.t_end, message=message, error=error, failures=failures)
    except Exception as exc2:
        log.error("flight log not written after %s: %s", error, exc2)

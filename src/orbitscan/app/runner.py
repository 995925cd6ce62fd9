"""The flight runner: wires a vehicle, the marker-orbit mission and the run folder together.

:func:`run_flight` is the flight's outline. It prepares the outputs (app/prepare.py), calibrates
the marker colour from a reference photo (app/detector.py), takes off to the start pose
(app/preflight.py), then loops: newest video frame -> (modelled analysis latency) -> marker
detection -> :func:`orbitscan.core.mission.step` -> execute the commands (app/loop.py); every
frame and command goes to flight.jsonl, every photo to the dataset writer (app/record.py). On
any exception it holds, lands, and closes what it wrote so the run folder stays valid
(app/summary.py writes the summary either way).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orbitscan.app.config import FlyConfig
from orbitscan.app.detector import make_detector
from orbitscan.app.loop import ProgressFn, fly_loop
from orbitscan.app.params import RunnerParams
from orbitscan.app.preflight import preflight
from orbitscan.app.prepare import prepare_flight
from orbitscan.app.record import FlightRecord
from orbitscan.app.summary import finish_flight
from orbitscan.vehicles.base import Vehicle

__all__ = ["FlightResult", "run_flight"]

log = logging.getLogger(__name__)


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
    is polled every frame; when it returns True the mission lands. ``calibration`` is a marker
    calibration file (:func:`orbitscan.io.calibration.save_calibration`) used instead of a
    reference photo: a MAVLink drone has none, so it needs one. ``runner`` tunes the runner
    itself (default :class:`RunnerParams`).
    """
    runner = runner if runner is not None else RunnerParams()
    rec = prepare_flight(cfg, vehicle=vehicle, scene=scene, calibration=calibration)
    try:
        detector = await make_detector(rec, runner)
        first = await preflight(rec, detector, runner)
        await fly_loop(rec, first, detector, runner, progress=progress, abort=abort)
        rec.t_end = (await rec.vehicle.telemetry()).t_s
    except BaseException as exc:
        await _hold_and_land(rec, exc)
        raise
    finally:
        summary = await finish_flight(rec)
    return FlightResult(run_dir=rec.run_dir, summary=summary)


async def _hold_and_land(rec: FlightRecord, exc: BaseException) -> None:
    """A flight never ends in the air: on any exception hold, then land (errors here logged)."""
    rec.error = error = f"{type(exc).__name__}: {exc}"
    rec.log.write("event", float("nan"), message="error: hold and land", error=error)
    try:
        await rec.vehicle.hold()
        if not rec.landed:
            await rec.vehicle.land()
            rec.landed = True
        rec.t_end = (await rec.vehicle.telemetry()).t_s
    except Exception as exc2:
        log.error("could not land after %s: %s", error, exc2)

"""A tracking run on a real MAVLink drone: connect, pre-flight checks, track with the landing
signals watched, close the link (what app/mavlink_flight.py is to `fly --connect`)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

from orbitscan.app.signals import any_abort, landing_on_signals
from orbitscan.app.track.config import TrackConfig
from orbitscan.app.track.runner import ProgressFn, TrackResult, run_track
from orbitscan.app.vehicle_checks import (
    CheckResult,
    check_force_names,
    refuse_unless_forced,
    run_vehicle_checks,
)
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

__all__ = ["track_mavlink"]

log = logging.getLogger(__name__)


async def track_mavlink(
    cfg: TrackConfig,
    url: str,
    *,
    params: MavlinkParams,
    progress: ProgressFn | None = None,
    force: Iterable[str] = (),
    report: Callable[[CheckResult], None] | None = None,
    abort: Callable[[], bool] | None = None,
) -> TrackResult:
    """Connect to ``url``, check the vehicle, track the car with it, close the link.

    ``report`` gets every pre-flight check (pass, fail or forced) before the decision. Raises
    ValueError (one line) for a failed connection or failed checks: nothing armed. SIGTERM and
    SIGHUP end the run as an abort does: hold, land, report.
    """
    forced = check_force_names(force)
    try:
        veh = await MavlinkVehicle.connect(url, params)
    except VehicleError as exc:
        raise ValueError(f"--connect {url}: {exc}") from exc
    try:
        results = await run_vehicle_checks(veh)
        for r in _as_reported(results, forced):
            if report is not None:
                report(r)
            log.info("pre-flight %s", r.line)
        refuse_unless_forced(results, forced)
        with landing_on_signals() as signalled:
            return await run_track(
                cfg, vehicle=veh, progress=progress, abort=any_abort(signalled, abort)
            )
    finally:
        await veh.close()


def _as_reported(results: list[CheckResult], forced: tuple[str, ...]) -> list[CheckResult]:
    """The results as they are reported: a failure that ``forced`` names marked forced."""
    return [
        r if r.ok or r.name not in forced
        else CheckResult(name=r.name, ok=False, value=r.value, need=r.need, forced=True)
        for r in results
    ]  # fmt: skip

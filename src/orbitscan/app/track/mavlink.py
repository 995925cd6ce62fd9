"""A tracking run on a real MAVLink drone: connect, pre-flight checks, track with the landing
signals watched, close the link (what app/mavlink_flight.py is to `fly --connect`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from orbitscan.app.signals import any_abort, landing_on_signals
from orbitscan.app.track.config import TrackConfig
from orbitscan.app.track.runner import ProgressFn, TrackResult, run_track
from orbitscan.app.vehicle_checks import CheckResult, connect_checked
from orbitscan.vehicles.mavlink import MavlinkParams

__all__ = ["track_mavlink"]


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
    veh = await connect_checked(url, params, force=force, report=report)
    try:
        with landing_on_signals() as signalled:
            return await run_track(
                cfg, vehicle=veh, progress=progress, abort=any_abort(signalled, abort)
            )
    finally:
        await veh.close()

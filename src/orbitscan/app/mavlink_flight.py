"""A flight on a real MAVLink drone: connect, pre-flight checks, fly with the landing signals
watched, close the link.

The checks (app/vehicle_checks.py) run before anything arms; a failed one refuses the flight in
one line unless ``force`` names it. SIGTERM and SIGHUP land (app/signals.py). A lost link that
comes back is offered to continue or land (app/reconnect.py: a prompt on a terminal, land
without one).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from orbitscan.app.config import FlyConfig
from orbitscan.app.loop import ProgressFn
from orbitscan.app.reconnect import Decide, LinkRecovery, ask_on_terminal
from orbitscan.app.runner import FlightResult, run_flight
from orbitscan.app.signals import any_abort, landing_on_signals
from orbitscan.app.vehicle_checks import CheckResult, connect_checked
from orbitscan.core.geofence import Geofence
from orbitscan.vehicles.mavlink import MavlinkParams

__all__ = ["fly_mavlink", "parse_geofence"]

_FENCE_KEYS = {  # --geofence KEY -> (Geofence field, factor to SI)
    "max-distance": ("max_distance_m", 1.0),
    "max-height": ("max_height_m", 1.0),
    "min-height": ("min_height_m", 1.0),
    "max-speed": ("max_speed_m_s", 1.0),
    "max-yaw-rate": ("max_yaw_rate", math.pi / 180.0),
}


def parse_geofence(text: str | None, base: Geofence | None = None) -> Geofence:
    """``max-distance=50,max-height=60,min-height=2,max-speed=3,max-yaw-rate=45`` (metres,
    m/s, deg/s) over ``base`` (default :class:`Geofence`); ValueError in one line otherwise.

    >>> parse_geofence("max-height=60,max-yaw-rate=45").max_height_m
    60.0
    """
    fence = base if base is not None else Geofence()
    if not text:
        return fence
    accepted = "accepted: KEY=NUMBER,... with KEY one of " + ", ".join(_FENCE_KEYS)
    changes: dict[str, float] = {}
    for item in text.split(","):
        key, sep, value = item.strip().partition("=")
        if not sep or key not in _FENCE_KEYS:
            raise ValueError(f"--geofence {item.strip()!r} is not KEY=NUMBER; {accepted}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"--geofence {key}={value!r} is not a number; {accepted}") from None
        name, factor = _FENCE_KEYS[key]
        changes[name] = number * factor
    try:
        return dataclasses.replace(fence, **changes)
    except ValueError as exc:
        raise ValueError(f"--geofence {text}: {exc}") from None


async def fly_mavlink(
    cfg: FlyConfig,
    url: str,
    *,
    params: MavlinkParams,
    scene: Any = None,
    calibration: str | Path | None = None,
    progress: ProgressFn | None = None,
    force: Iterable[str] = (),
    report: Callable[[CheckResult], None] | None = None,
    abort: Callable[[], bool] | None = None,
    on_link_back: Decide = ask_on_terminal,
) -> FlightResult:
    """Connect to ``url``, check the vehicle, fly the mission on it, close the link.

    ``report`` gets every pre-flight check (pass, fail or forced) before the decision.
    ``on_link_back(what)`` decides after a lost link came back: True continues, False lands.
    Raises ValueError (one line) for a failed connection or failed checks: nothing armed.
    """
    veh = await connect_checked(url, params, force=force, report=report)
    try:
        with landing_on_signals() as signalled:
            return await run_flight(
                cfg,
                vehicle=LinkRecovery(veh, on_link_back),
                scene=scene,
                progress=progress,
                calibration=calibration,
                abort=any_abort(signalled, abort),
            )
    finally:
        await veh.close()

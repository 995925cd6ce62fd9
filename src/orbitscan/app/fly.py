"""`fly` as a library call: the synchronous entry and the runner's names importers use.

The flight itself is :func:`orbitscan.app.runner.run_flight` (the outline) over app/prepare.py,
app/detector.py, app/preflight.py, app/loop.py, app/execute.py, app/odometry.py, app/record.py
and app/summary.py.
"""

from __future__ import annotations

import asyncio
from typing import Any

from orbitscan.app.config import FlyConfig
from orbitscan.app.odometry import odometry_since
from orbitscan.app.odometry import travel_during as _travel_during
from orbitscan.app.params import RunnerParams
from orbitscan.app.prepare import open_sim_vehicle
from orbitscan.app.runner import FlightResult, run_flight

__all__ = [
    "FlightResult",
    "RunnerParams",
    "_travel_during",
    "fly",
    "odometry_since",
    "open_sim_vehicle",
    "run_flight",
]


def fly(cfg: FlyConfig, **kwargs: Any) -> FlightResult:
    """Synchronous wrapper of :func:`run_flight`."""
    return asyncio.run(run_flight(cfg, **kwargs))

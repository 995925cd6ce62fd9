"""What a planner returns: a validated route or a falsy failure with its reason, and the trace of
its stages for plots."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.grid import OccupancyGrid
from orbitscan.core.planning.avoid.validate import RouteCheck
from orbitscan.core.planning.route import Route

__all__ = ["AvoidResult", "AvoidTrace"]


@dataclass(frozen=True, kw_only=True, slots=True)
class AvoidTrace:
    """What a planner did, for plots: named polylines (N, 3) and an optional grid."""

    stages: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    grid: OccupancyGrid | None = None
    notes: tuple[str, ...] = ()
    corner_radii_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True, kw_only=True, slots=True)
class AvoidResult:
    """A planner's answer: a validated route, or a failure with its reason (falsy). ``route`` is
    None whenever ``ok`` is False: an invalid path is never returned as a route."""

    ok: bool
    reason: str
    planner: str
    route: Route | None
    check: RouteCheck | None
    trace: AvoidTrace

    def __bool__(self) -> bool:
        return self.ok

    @classmethod
    def failed(
        cls,
        reason: str,
        planner: str,
        *,
        check: RouteCheck | None = None,
        trace: AvoidTrace | None = None,
    ) -> AvoidResult:
        """A failure (falsy, no route) with its reason, the check that rejected the path if one
        did and what the planner did.

        >>> r = AvoidResult.failed("apf: goal not reached", "apf")
        >>> bool(r), r.route, r.trace.stages
        (False, None, {})
        """
        return cls(
            ok=False,
            reason=reason,
            planner=planner,
            route=None,
            check=check,
            trace=trace if trace is not None else AvoidTrace(),
        )

    @property
    def length_m(self) -> float:
        return self.route.length_m if self.route is not None else math.nan

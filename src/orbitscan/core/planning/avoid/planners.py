"""Planners by name: the registry the CLI and :func:`plan_route` use."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from orbitscan.core.planning.avoid.aco import plan_avoid_aco
from orbitscan.core.planning.avoid.apf import plan_avoid_apf
from orbitscan.core.planning.avoid.default import plan_avoid
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.result import AvoidResult
from orbitscan.core.planning.avoid.rrt3d import plan_avoid_3d
from orbitscan.core.planning.avoid.world import World

__all__ = ["PLANNERS", "plan_route"]

Planner = Callable[[World, Sequence[float], Sequence[float], AvoidParams | None], AvoidResult]


def _default_with_fallback(
    world: World, start: Sequence[float], goal: Sequence[float], params: AvoidParams | None
) -> AvoidResult:
    """The default planner; OMPL in full 3D (which may fly over obstacles) when it finds no
    2.5D route."""
    result = plan_avoid(world, start, goal, params)
    if result:
        return result
    fallback = plan_avoid_3d(world, start, goal, params)
    if fallback:
        return fallback
    return AvoidResult.failed(
        f"{result.reason}; 3D fallback: {fallback.reason}",
        "default",
        check=result.check,
        trace=result.trace,
    )


_BY_NAME: dict[str, Planner] = {
    "default": _default_with_fallback,
    "apf": plan_avoid_apf,
    "aco": plan_avoid_aco,
    "rrt": plan_avoid_3d,
}
PLANNERS = tuple(_BY_NAME)


def plan_route(
    world: World,
    start: Sequence[float],
    goal: Sequence[float],
    *,
    planner: str = "default",
    params: AvoidParams | None = None,
) -> AvoidResult:
    """Run one planner by name: ``default`` (any-angle grid planner, 2.5D; falls back to OMPL in
    full 3D, which may fly over obstacles, when no 2.5D route exists), ``apf`` (seed 003 §7.1
    potential field), ``aco`` (seed 003 appendix ant colony) or ``rrt`` (OMPL BIT* / RRT-Connect,
    full 3D)."""
    if planner not in _BY_NAME:
        raise ValueError(f"unknown planner {planner!r}; accepted: {', '.join(PLANNERS)}")
    return _BY_NAME[planner](world, start, goal, params)

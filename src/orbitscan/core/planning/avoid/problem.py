"""The 2.5D planning problem the planar planners share: checked endpoints, the obstacles that
matter at the flight altitudes, their compiled form, the bounds and the lift back to 3D."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles
from orbitscan.core.planning.avoid.validate import check_endpoints
from orbitscan.core.planning.avoid.world import Obstacle, World

__all__ = ["PlanarProblem", "planar_problem", "relevant_obstacles"]


def relevant_obstacles(world: World, z_lo: float, z_hi: float) -> tuple[Obstacle, ...]:
    """Obstacles that matter for a flight in the altitude band [z_lo, z_hi]: those whose top is
    within the margin of the band's bottom or higher."""
    return tuple(o for o in world.obstacles if o.height_m + world.margin_m > z_lo)


@dataclass(frozen=True, slots=True)
class PlanarProblem:
    """A 2.5D planning problem: endpoints, the obstacles that matter at the flight altitudes,
    their compiled form and the horizontal bounds."""

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    obstacles: tuple[Obstacle, ...]
    comp: CompiledObstacles
    bounds: tuple[float, float, float, float]

    def lift(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Planar points (N, 2) to 3D with the altitude interpolated along the path length."""
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        frac = cum / cum[-1] if cum[-1] > 0 else np.zeros_like(cum)
        z = self.start[2] + frac * (self.goal[2] - self.start[2])
        return np.column_stack([xy, z])


def planar_problem(world: World, start: Sequence[float], goal: Sequence[float]) -> PlanarProblem:
    """Check the endpoints (ValueError if inside an obstacle's margin or outside the altitude
    band) and set up a 2.5D problem."""
    check_endpoints(world, start, goal)
    s = np.asarray(start, dtype=float)
    g = np.asarray(goal, dtype=float)
    obstacles = relevant_obstacles(world, min(s[2], g[2]), max(s[2], g[2]))
    return PlanarProblem(
        s, g, obstacles, CompiledObstacles.of(obstacles), world.bounds_for(np.stack([s, g]))
    )

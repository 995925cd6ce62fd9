"""Paper-faithful artificial potential field planner (seed 003 §7.1).

Attractive potential U_att = k_att * d^2 / 2 towards the goal (force -k_att * (X - X_g)),
repulsive potential of each obstacle within its range of influence rho0, with the force of the
paper's eq. (4-6): F_rep = k_rep * (1/rho - 1/rho0) * (1/rho^2) * grad(rho), where rho is the
distance to the obstacle (here: to its surface inflated by the safety margin). The drone is a
single integrator (eq. 4-9) moving a fixed step along the total force.

The paper mentions "the method of solving the local minimum value proposed in this section" but
does not spell it out; this module uses the common escape: when the drone has not progressed for
a number of steps (a local minimum, where attraction and repulsion cancel), it walks along the
obstacle boundary (perpendicular to the repulsion, on the side facing the goal) for a while, then
resumes descending the potential. Classic potential fields still get trapped in concave pockets;
the planner then reports failure. Gains: k_rep (eta) = 4 and k_att = 12 as in the paper's
simulation; rho0 and the step are not given there and are chosen for metre-scale worlds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.clearance import CompiledObstacles
from orbitscan.core.planning.avoid.finish import finish_path
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.problem import PlanarProblem, planar_problem
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.world import World

__all__ = ["ApfParams", "plan_avoid_apf"]


@dataclass(frozen=True, kw_only=True, slots=True)
class ApfParams:
    """Artificial potential field settings."""

    k_att: float = 12.0  # seed 003 §7.1 simulation: gravitational gain k = 12
    k_rep: float = 4.0  # seed 003 §7.1 simulation: repulsion gain eta = 4
    rho0_m: float = 6.0  # range of influence (not given in the paper)
    step_m: float = 0.5  # fixed step of the single integrator
    goal_tolerance_m: float = 0.5
    max_steps: int = 3000
    stall_window: int = 20  # steps over which progress is measured
    stall_progress_m: float = 1.0  # less net motion than this over the window = local minimum
    escape_steps: int = 20  # boundary-following steps per escape
    max_escapes: int = 30
    escape_push_off: float = 0.3  # share of the outward normal added while following a boundary
    gradient_step_m: float = 1e-3  # finite-difference step of grad(rho)

    def __post_init__(self) -> None:
        for name in (
            "k_att",
            "k_rep",
            "rho0_m",
            "step_m",
            "goal_tolerance_m",
            "stall_progress_m",
            "gradient_step_m",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0 (and finite), got {v}")
        for name in ("max_steps", "stall_window", "escape_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.max_escapes < 0:
            raise ValueError("max_escapes must be >= 0")
        if not (math.isfinite(self.escape_push_off) and self.escape_push_off >= 0):
            raise ValueError(f"escape_push_off must be >= 0, got {self.escape_push_off}")


def plan_avoid_apf(
    world: World,
    start: Sequence[float],
    goal: Sequence[float],
    params: AvoidParams | None = None,
    apf: ApfParams | None = None,
) -> AvoidResult:
    """Plan with the artificial potential field (2.5D, altitude interpolated along the path).

    Returns a failed result when the field traps the drone, or when the trajectory does not
    validate against the true obstacles (potential fields have no hard clearance guarantee).
    """
    params = params or AvoidParams()
    apf = apf or ApfParams()
    prob = planar_problem(world, start, goal)
    # the obstacle surface the field sees: inflated by the margin plus the smoothing buffer
    margin = world.margin_m + params.smoothing_buffer_m
    path_xy, escapes, reason = _descend(prob, margin, apf)
    notes = (f"local-minimum escapes: {escapes}",)
    goal_xy = prob.goal[:2]
    if not reason and np.hypot(*(path_xy[-1] - goal_xy)) > apf.goal_tolerance_m:
        reason = "apf: goal not reached"
    if reason:
        return AvoidResult.failed(
            reason, "apf", trace=AvoidTrace(stages={"apf": prob.lift(path_xy)}, notes=notes)
        )
    path_xy[-1] = goal_xy
    pts = prob.lift(path_xy)
    return finish_path(
        world,
        pts,
        params=params,
        planner="apf",
        stages={"apf": pts},
        bounds=prob.bounds,
        notes=notes,
    )


def _forces(
    p: NDArray[np.float64],
    comp: CompiledObstacles,
    goal_xy: NDArray[np.float64],
    margin_m: float,
    apf: ApfParams,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Attractive and repulsive force (2,) at ``p``; grad(rho) by forward differences."""
    f_att = -apf.k_att * (p - goal_xy)
    if comp.boxes.size == 0:
        return f_att, np.zeros(2)
    h = apf.gradient_step_m
    probe = p + np.array([[0.0, 0.0], [h, 0.0], [0.0, h]])
    d = comp.per_obstacle_planar(probe) - margin_m  # rho per obstacle
    rho = np.maximum(d[0], 1e-3)
    grad = np.stack([(d[1] - d[0]) / h, (d[2] - d[0]) / h], axis=1)  # (K, 2)
    near = rho <= apf.rho0_m
    mag = np.where(near, apf.k_rep * (1.0 / rho - 1.0 / apf.rho0_m) / rho**2, 0.0)
    f_rep = (mag[:, None] * grad).sum(axis=0)
    return f_att, f_rep


def _follow_boundary(
    f_rep: NDArray[np.float64], escape_dir: NDArray[np.float64], apf: ApfParams
) -> NDArray[np.float64]:
    """The escape direction re-projected on the current boundary tangent, pushed a little off
    the obstacle (unchanged where there is no repulsion)."""
    if not np.hypot(*f_rep) > 1e-9:
        return escape_dir
    n = f_rep / np.hypot(*f_rep)
    t = np.array([-n[1], n[0]])
    direction = t if np.dot(t, escape_dir) >= 0 else -t
    direction = direction + apf.escape_push_off * n  # stay off the obstacle
    direction /= np.hypot(*direction)
    return direction


def _escape_direction(
    f_rep: NDArray[np.float64], to_goal: NDArray[np.float64], escapes: int
) -> NDArray[np.float64]:
    """Along the boundary, on the side facing the goal; alternate sides on repeated escapes so
    a pocket is tried both ways."""
    n = f_rep / max(float(np.hypot(*f_rep)), 1e-12)
    t = np.array([-n[1], n[0]])
    side = 1.0 if np.dot(t, to_goal) >= 0 else -1.0
    if escapes % 2 == 0:
        side = -side
    return side * t


def _descend(
    prob: PlanarProblem, margin_m: float, apf: ApfParams
) -> tuple[NDArray[np.float64], int, str]:
    """Move the single integrator down the potential with boundary-following escapes from local
    minima. Returns the trajectory (N, 2), the number of escapes and the failure reason ("" when
    the goal was reached)."""
    goal_xy = prob.goal[:2]
    b = prob.bounds
    x = prob.start[:2].copy()
    traj = [x.copy()]
    escapes = 0
    escape_left = 0
    escape_dir = np.zeros(2)
    reason = ""
    for _ in range(apf.max_steps):
        if np.hypot(*(x - goal_xy)) <= apf.goal_tolerance_m:
            break
        f_att, f_rep = _forces(x, prob.comp, goal_xy, margin_m, apf)
        if escape_left > 0:
            # keep following the boundary: re-project on the current tangent
            direction = escape_dir = _follow_boundary(f_rep, escape_dir, apf)
            escape_left -= 1
        else:
            f = f_att + f_rep
            nf = np.hypot(*f)
            direction = f / nf if nf > 1e-12 else np.zeros(2)
        step = min(apf.step_m, float(np.hypot(*(x - goal_xy))))
        x = x + step * direction
        x[0] = min(max(x[0], b[0]), b[2])
        x[1] = min(max(x[1], b[1]), b[3])
        traj.append(x.copy())
        w = apf.stall_window
        if (
            escape_left == 0
            and len(traj) > w
            and np.hypot(*(traj[-1] - traj[-1 - w])) < apf.stall_progress_m
        ):
            if escapes >= apf.max_escapes:
                reason = f"apf: trapped in a local minimum after {escapes} escapes"
                break
            escapes += 1
            escape_dir = _escape_direction(f_rep, goal_xy - x, escapes)
            escape_left = apf.escape_steps * (1 + escapes // 2)
    else:
        reason = f"apf: goal not reached within {apf.max_steps} steps"
    return np.array(traj), escapes, reason

"""Paper-faithful ant colony optimiser on an 8-connected grid (seed 003, appendix code).

Each of K iterations sends M ants from the start cell. An ant moves to a neighbouring free cell
it has not visited (tabu list), chosen by roulette wheel with probability proportional to
tau^alpha * eta^beta, where eta is the reciprocal of the straight-line distance to the goal
(100 at the goal itself) and tau the pheromone on the edge (initially 8). An ant that reaches a
dead end dies. After each iteration the pheromone evaporates and every ant that reached the goal
deposits Q / L on the edges of its path (both directions): tau = (1 - rho) tau + sum(Q / L).
The best path over all iterations is the answer. Diagonal moves are allowed between two blocked
cells as in the appendix's adjacency (G2D); the grid is inflated so that such moves keep the
safety margin. The ants run vectorised (all M of an iteration step together).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.finish import finish_path
from orbitscan.core.planning.avoid.grid import SQRT2, nearest_free_visible, occupancy_grid
from orbitscan.core.planning.avoid.params import AvoidParams
from orbitscan.core.planning.avoid.problem import planar_problem
from orbitscan.core.planning.avoid.result import AvoidResult, AvoidTrace
from orbitscan.core.planning.avoid.world import World

__all__ = ["AcoParams", "plan_avoid_aco", "run_colony"]

# opposite directions have indices k and 7 - k
_DIRS = ((1, 0), (0, 1), (1, 1), (1, -1), (-1, 1), (-1, -1), (0, -1), (-1, 0))


@dataclass(frozen=True, kw_only=True, slots=True)
class AcoParams:
    """Ant colony settings; defaults are the appendix's values."""

    iterations: int = 100  # K
    ants: int = 50  # M
    alpha: float = 1.0  # pheromone importance
    beta: float = 7.0  # heuristic importance
    rho: float = 0.3  # evaporation
    q: float = 1.0  # deposit intensity
    tau0: float = 8.0  # initial pheromone (Tau = 8 .* ones)
    eta_goal: float = 100.0  # heuristic value of the goal cell
    # Grid cell. The appendix uses a = 1 on a map of a few dozen cells; on a 100 m world 1 m
    # cells make eta = 1/distance nearly flat between neighbours and the ants random-walk, so the
    # default is 2 m (50 x 50 cells for 100 x 100 m).
    cell_m: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.ants < 1:
            raise ValueError("iterations and ants must be >= 1")
        if not (math.isfinite(self.alpha) and self.alpha >= 0 and math.isfinite(self.beta)
                and self.beta >= 0):  # fmt: skip
            raise ValueError("alpha and beta must be >= 0")
        if not 0 < self.rho <= 1:
            raise ValueError(f"rho must be in (0, 1], got {self.rho}")
        if not all(
            math.isfinite(v) and v > 0 for v in (self.q, self.tau0, self.eta_goal, self.cell_m)
        ):
            raise ValueError("q, tau0, eta_goal and cell_m must be > 0")


def _neighbour_table(free: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(N, 8) flat index of each cell's neighbour per direction, -1 if blocked or outside."""
    rows, cols = free.shape
    r, c = np.divmod(np.arange(rows * cols), cols)
    table = np.full((rows * cols, 8), -1, dtype=np.int64)
    flat = free.ravel()
    for k, (dr, dc) in enumerate(_DIRS):
        nr, nc = r + dr, c + dc
        ok = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        idx = np.where(ok, nr * cols + nc, 0)
        ok &= flat[idx] & flat
        table[:, k] = np.where(ok, idx, -1)
    return table


def run_colony(
    free: NDArray[np.bool_], start: int, goal: int, aco: AcoParams
) -> tuple[list[int] | None, float, NDArray[np.float64], NDArray[np.float64]]:
    """Run the colony on a grid. Returns the best path (flat cell indices) or None, its length in
    cells, and per iteration the best length and the fraction of ants that arrived."""
    rows, cols = free.shape
    n = rows * cols
    rng = np.random.default_rng(aco.seed)
    nbr = _neighbour_table(free)
    step_len = np.array([SQRT2 if dr and dc else 1.0 for dr, dc in _DIRS])
    r, c = np.divmod(np.arange(n), cols)
    gr, gc = divmod(goal, cols)
    with np.errstate(divide="ignore"):
        eta = 1.0 / np.hypot(r - gr, c - gc)
    eta[goal] = aco.eta_goal
    eta_b = eta**aco.beta
    tau = np.full((n, 8), aco.tau0)
    best_path: list[int] | None = None
    best_len = math.inf
    best_per_iter = np.full(aco.iterations, np.inf)
    arrived = np.zeros(aco.iterations)
    m = aco.ants
    ants = np.arange(m)
    for it in range(aco.iterations):
        visited = np.zeros((m, n), dtype=bool)
        pos = np.full(m, start)
        visited[:, start] = True
        alive = np.ones(m, dtype=bool)
        done = np.zeros(m, dtype=bool)
        length = np.zeros(m)
        mv_ant: list[NDArray[np.int64]] = []
        mv_cur: list[NDArray[np.int64]] = []
        mv_dir: list[NDArray[np.int64]] = []
        while alive.any():
            a = ants[alive]
            here = pos[a]
            cand = nbr[here]  # (A, 8)
            valid = cand >= 0
            safe = np.where(valid, cand, 0)
            valid &= ~visited[a[:, None], safe]
            w = np.where(valid, tau[here] ** aco.alpha * eta_b[safe], 0.0)
            tot = w.sum(axis=1)
            stuck = tot <= 0
            if stuck.any():
                alive[a[stuck]] = False
                keep = ~stuck
                a, w, cand, tot, here = a[keep], w[keep], cand[keep], tot[keep], here[keep]
            if len(a) == 0:
                break
            cum = np.cumsum(w, axis=1)
            u = rng.random(len(a)) * tot
            k = np.minimum((cum < u[:, None]).sum(axis=1), 7)
            rows_a = np.arange(len(a))
            # guard against rounding: pick a valid direction
            k = np.where(w[rows_a, k] > 0, k, np.argmax(w, axis=1))
            nxt = cand[rows_a, k]
            mv_ant.append(a)
            mv_cur.append(here)
            mv_dir.append(k)
            length[a] += step_len[k]
            pos[a] = nxt
            visited[a, nxt] = True
            at_goal = nxt == goal
            if at_goal.any():
                done[a[at_goal]] = True
                alive[a[at_goal]] = False
        arrived[it] = done.mean()
        if not done.any():
            tau *= 1 - aco.rho
            continue
        ant_all = np.concatenate(mv_ant)
        cur_all = np.concatenate(mv_cur)
        dir_all = np.concatenate(mv_dir)
        ok = done[ant_all]
        amount = aco.q / length[ant_all[ok]]
        delta = np.zeros_like(tau)
        np.add.at(delta, (cur_all[ok], dir_all[ok]), amount)
        np.add.at(delta, (nbr[cur_all[ok], dir_all[ok]], 7 - dir_all[ok]), amount)
        tau = (1 - aco.rho) * tau + delta
        lengths_done = np.where(done, length, np.inf)
        i_best = int(np.argmin(lengths_done))
        best_per_iter[it] = length[i_best]
        if length[i_best] < best_len:
            best_len = float(length[i_best])
            mine = ant_all == i_best  # moves in step order
            best_path = [start, *nbr[cur_all[mine], dir_all[mine]].tolist()]
    return best_path, best_len, best_per_iter, arrived


def plan_avoid_aco(
    world: World,
    start: Sequence[float],
    goal: Sequence[float],
    params: AvoidParams | None = None,
    aco: AcoParams | None = None,
) -> AvoidResult:
    """Plan with the ant colony optimiser on the inflated occupancy grid (2.5D, altitude
    interpolated). The best ant path is smoothed with the shared corner fillets and validated;
    no shortcutting is applied (the paper's path is kept as found)."""
    params = params or AvoidParams()
    aco = aco or AcoParams()
    prob = planar_problem(world, start, goal)
    inflate = world.margin_m + params.smoothing_buffer_m
    grid = occupancy_grid(
        prob.obstacles, prob.bounds, aco.cell_m, inflate, max_cells=params.max_grid_cells
    )
    sc = nearest_free_visible(grid, prob.comp, prob.start[:2], inflate, params.check_step_m)
    gc = nearest_free_visible(grid, prob.comp, prob.goal[:2], inflate, params.check_step_m)
    if sc is None or gc is None:
        return AvoidResult.failed(
            "aco: start or goal cannot reach a free grid cell", "aco", trace=AvoidTrace(grid=grid)
        )
    cols = grid.free.shape[1]
    path, _length, per_iter, arrived = run_colony(
        grid.free, sc[0] * cols + sc[1], gc[0] * cols + gc[1], aco
    )
    notes = (
        f"ants arriving per iteration: first {arrived[0]:.0%}, last {arrived[-1]:.0%}",
        f"best length per iteration (cells): first {per_iter[0]:.1f}, last {per_iter[-1]:.1f}",
    )
    if path is None:
        return AvoidResult.failed(
            f"aco: no ant reached the goal in {aco.iterations} iterations",
            "aco",
            trace=AvoidTrace(grid=grid, notes=notes),
        )
    centers = np.array([grid.center(divmod(i, cols)) for i in path])
    xy = np.vstack([prob.start[:2], centers, prob.goal[:2]])
    pts = prob.lift(xy)
    return finish_path(
        world,
        pts,
        params=params,
        planner="aco",
        stages={"aco": pts},
        grid=grid,
        bounds=prob.bounds,
        notes=notes,
    )

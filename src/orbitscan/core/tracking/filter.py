"""The target's state on the ground plane: a constant turn rate and velocity (CTRV) EKF.

State ``[x, y, v, heading, turn_rate]`` (m, m, m/s, rad ENU, rad/s); measurements are ground
positions (m). The motion kind of the trajectory segmentation (eq. 6-1) sets the turn rate's
process noise (small on a straight, large in a turn, so a turn is picked up within a few
frames) and how the state is carried over the latency (:func:`predict_target`: a straight is
predicted straight, a turn with the estimated turn rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.frames import wrap_angle

__all__ = [
    "FilterParams",
    "TargetEstimate",
    "init_filter",
    "predict_filter",
    "predict_target",
    "update_filter",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class FilterParams:
    """Process and start noise of the CTRV filter (tuned on the shipped routes)."""

    accel_std_m_s2: float = 3.0  # a car starting, braking for a turn (2 m/s^2 on the routes)
    turn_accel_std_straight: float = 0.05  # rad/s^2: turn rate drift on a straight
    turn_accel_std_turn: float = 1.0  # rad/s^2: entering or leaving a turn
    init_speed_std_m_s: float = 8.0
    init_turn_rate_std: float = 0.3
    gate_sigmas: float = 5.0  # a measurement further than this from the prediction is refused
    # what a refused measurement adds to the spread (a manoeuvre may have begun)
    manoeuvre_speed_std_m_s: float = 1.0
    manoeuvre_heading_std: float = 0.2
    manoeuvre_turn_rate_std: float = 0.5

    def __post_init__(self) -> None:
        for name in self.__slots__:  # type: ignore[attr-defined]
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, kw_only=True, slots=True)
class TargetEstimate:
    """Filter state at ``t_s``: mean (5,), covariance (5, 5), updates so far, motion kind."""

    t_s: float
    mean: NDArray[np.float64]
    cov: NDArray[np.float64]
    updates: int = 1
    turning: bool = False

    @property
    def position_in_world(self) -> NDArray[np.float64]:
        return self.mean[:2].copy()

    @property
    def velocity_in_world(self) -> NDArray[np.float64]:
        v, h = self.mean[2], self.mean[3]
        return np.array([v * math.cos(h), v * math.sin(h)])


def init_filter(
    t_s: float,
    position_in_world: NDArray[np.float64],
    position_std_m: float,
    params: FilterParams | None = None,
    heading: float = 0.0,
) -> TargetEstimate:
    """A filter started at one measured position, speed 0 with a wide spread, heading unknown."""
    p = params or FilterParams()
    mean = np.array([position_in_world[0], position_in_world[1], 0.0, heading, 0.0])
    cov = np.diag(
        [
            position_std_m**2,
            position_std_m**2,
            p.init_speed_std_m_s**2,
            math.pi**2,
            p.init_turn_rate_std**2,
        ]
    )
    return TargetEstimate(t_s=t_s, mean=mean, cov=cov)


def _motion(x: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """CTRV step of ``dt`` and its Jacobian."""
    px, py, v, h, w = x
    jac = np.eye(5)
    if abs(w) < 1e-4:
        c, s = math.cos(h), math.sin(h)
        out = np.array([px + v * c * dt, py + v * s * dt, v, h + w * dt, w])
        jac[0, 2], jac[0, 3] = c * dt, -v * s * dt
        jac[1, 2], jac[1, 3] = s * dt, v * c * dt
        jac[3, 4] = dt
        return out, jac
    h1 = h + w * dt
    s0, c0, s1, c1 = math.sin(h), math.cos(h), math.sin(h1), math.cos(h1)
    out = np.array([px + v / w * (s1 - s0), py + v / w * (c0 - c1), v, h1, w])
    jac[0, 2], jac[0, 3] = (s1 - s0) / w, v / w * (c1 - c0)
    jac[0, 4] = v * dt * c1 / w - v / (w * w) * (s1 - s0)
    jac[1, 2], jac[1, 3] = (c0 - c1) / w, v / w * (s1 - s0)
    jac[1, 4] = v * dt * s1 / w - v / (w * w) * (c0 - c1)
    jac[3, 4] = dt
    return out, jac


def predict_filter(
    est: TargetEstimate,
    t_s: float,
    params: FilterParams | None = None,
) -> TargetEstimate:
    """The estimate carried forward to ``t_s`` (EKF prediction)."""
    p = params or FilterParams()
    dt = float(t_s) - est.t_s
    if dt <= 0:
        return est
    x, jac = _motion(est.mean, dt)
    x[3] = wrap_angle(x[3])
    sw = p.turn_accel_std_turn if est.turning else p.turn_accel_std_straight
    h = est.mean[3]
    g = np.array(
        [
            [0.5 * dt * dt * math.cos(h), 0.0],
            [0.5 * dt * dt * math.sin(h), 0.0],
            [dt, 0.0],
            [0.0, 0.5 * dt * dt],
            [0.0, dt],
        ]
    )
    q = g @ np.diag([p.accel_std_m_s2**2, sw**2]) @ g.T
    cov = jac @ est.cov @ jac.T + q
    return replace(est, t_s=float(t_s), mean=x, cov=0.5 * (cov + cov.T))


def update_filter(
    est: TargetEstimate,
    position_in_world: NDArray[np.float64],
    position_std_m: float,
    params: FilterParams | None = None,
) -> tuple[TargetEstimate, bool]:
    """Fuse one measured ground position; returns the estimate and whether it was accepted
    (a measurement outside the gate leaves the mean as it was and widens the spread)."""
    p = params or FilterParams()
    z = np.asarray(position_in_world, float)[:2]
    hm = np.zeros((2, 5))
    hm[0, 0] = hm[1, 1] = 1.0
    r = np.eye(2) * position_std_m**2
    innov = z - est.mean[:2]
    s = hm @ est.cov @ hm.T + r
    d2 = float(innov @ np.linalg.solve(s, innov))
    if est.updates > 2 and d2 > p.gate_sigmas**2:
        # Refused, but a measurement this far off on a straight is what the start of a turn
        # (or a hard brake) looks like: widen the speed, heading and turn-rate spread so the
        # next one is judged against a manoeuvre, not against a straight line.
        cov = est.cov.copy()
        cov[2, 2] += p.manoeuvre_speed_std_m_s**2
        cov[3, 3] += p.manoeuvre_heading_std**2
        cov[4, 4] += p.manoeuvre_turn_rate_std**2
        return replace(est, cov=cov), False
    k = est.cov @ hm.T @ np.linalg.inv(s)
    mean = est.mean + k @ innov
    if mean[2] < 0:  # a car drives forwards: a negative speed is the heading turned round
        mean[2], mean[3] = -mean[2], mean[3] + math.pi
    mean[3] = wrap_angle(mean[3])
    cov = (np.eye(5) - k @ hm) @ est.cov
    return replace(est, mean=mean, cov=0.5 * (cov + cov.T), updates=est.updates + 1), True


def predict_target(est: TargetEstimate, dt_s: float) -> NDArray[np.float64]:
    """Ground position (2,) ``dt_s`` ahead of the estimate: straight on a straight segment, on
    the estimated turn rate in a turn (the segmentation's use in the prediction)."""
    x = est.mean.copy()
    if not est.turning:
        x[4] = 0.0
    out, _ = _motion(x, max(0.0, float(dt_s)))
    return out[:2]

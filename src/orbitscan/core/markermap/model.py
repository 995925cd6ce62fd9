"""The marker map's memory: the balls (information form), the drone's bias, the views kept for
the batch refinement.

Frames: the *map frame* is the world frame of the drone's own estimate at the start (east,
north, metres; yaw counter-clockwise from east). A frame's *pose correction* ``(t_e, t_n,
theta)`` moves its camera from where the drone's position estimate puts it by ``t`` and turns
its compass heading by ``theta``: a ball cast at ``q`` in the heading frame (x forward, y left)
lies at ``c + t + s R(yaw + theta) q`` in the map, where ``s`` is the frame's *cast scale*: the
cast scales with the height it is made from (``q`` is proportional to the height above the ball
centres), so a drifting height estimate (its bias wanders by centimetres over a flight) scales
every cast; ``s`` takes it out against the map, whose size the start view fixes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["Ball", "MarkerMap", "empty_map", "map_from_balls"]


def _f(shape: tuple[int, ...]) -> NDArray[np.float64]:
    return np.zeros(shape)


def _i() -> NDArray[np.int64]:
    return np.zeros(0, dtype=np.int64)


@dataclass(frozen=True, kw_only=True, slots=True)
class Ball:
    """One mapped ball: position (m, map frame) and its one-sigma radius (m)."""

    x_m: float
    y_m: float
    sigma_m: float
    sightings: int


@dataclass(frozen=True, kw_only=True, slots=True)
class MarkerMap:
    """The balls seen so far and the drone's bias; immutable, each frame makes a new one.

    Ball ``j``'s position is ``solve(info[j], vec[j])``; ``info`` (J, 2, 2) is the sum of its
    sightings' inverse covariances (1/m^2). Views (one row per sighting) keep, for the batch
    refinement, the frame index, the ball, the cast ``q`` (heading frame, m) and its information;
    frames keep the camera position estimate, compass yaw, pose correction and cast scale.
    """

    info: NDArray[np.float64] = field(default_factory=lambda: _f((0, 2, 2)))
    vec: NDArray[np.float64] = field(default_factory=lambda: _f((0, 2)))
    sightings: NDArray[np.int64] = field(default_factory=_i)
    first_frame: NDArray[np.int64] = field(default_factory=_i)
    last_frame: NDArray[np.int64] = field(default_factory=_i)
    frames: int = 0  # frames analysed
    correction: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (t_e m, t_n m, theta rad)
    scale: float = 1.0  # the last frame's cast scale (the height's drift since the start)
    closures: int = 0  # times the first balls came back into view
    ring_closed: bool = False  # the mapped balls go all round their centroid (no open gap)
    loaded: bool = False  # started from saved balls: they, not the first frame, fix the frame
    view_frame: NDArray[np.int64] = field(default_factory=_i)
    view_ball: NDArray[np.int64] = field(default_factory=_i)
    view_q: NDArray[np.float64] = field(default_factory=lambda: _f((0, 2)))
    view_info: NDArray[np.float64] = field(default_factory=lambda: _f((0, 2, 2)))
    frame_pose: NDArray[np.float64] = field(default_factory=lambda: _f((0, 3)))  # e, n, yaw
    frame_correction: NDArray[np.float64] = field(default_factory=lambda: _f((0, 3)))
    frame_scale: NDArray[np.float64] = field(default_factory=lambda: _f((0,)))

    @property
    def positions(self) -> NDArray[np.float64]:
        """(J, 2) ball positions in the map frame (m)."""
        if len(self.info) == 0:
            return np.empty((0, 2))
        return np.asarray(np.linalg.solve(self.info, self.vec[:, :, None])[:, :, 0], float)

    @property
    def covariances(self) -> NDArray[np.float64]:
        """(J, 2, 2) ball position covariances (m^2)."""
        if len(self.info) == 0:
            return np.empty((0, 2, 2))
        return np.asarray(np.linalg.inv(self.info), float)

    def confirmed(self, sightings: int) -> NDArray[np.bool_]:
        return self.sightings >= sightings

    def ring(self, sightings: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The balls seen at least ``sightings`` times (K, 2) and their centroid (2,), the point
        they are ordered around (inside the hull of any convex arc of them, and the ring's
        middle once it closes; NaN without balls)."""
        p = self.positions[self.confirmed(sightings)]
        c = p.mean(axis=0) if len(p) else np.full(2, math.nan)
        return p, c

    def balls(self, sightings: int = 1) -> list[Ball]:
        """The balls seen at least ``sightings`` times, with the radius of their covariance
        (square root of its largest eigenvalue)."""
        p, cov = self.positions, self.covariances
        out = []
        for j in np.flatnonzero(self.sightings >= sightings):
            s = math.sqrt(float(np.linalg.eigvalsh(cov[j])[-1]))
            out.append(
                Ball(
                    x_m=float(p[j, 0]),
                    y_m=float(p[j, 1]),
                    sigma_m=s,
                    sightings=int(self.sightings[j]),
                )
            )
        return out


def empty_map() -> MarkerMap:
    return MarkerMap()


def map_from_balls(balls: list[Ball], *, sightings: int = 1000) -> MarkerMap:
    """A map holding known balls (a saved map, loaded on resume): each with the information
    of its sigma, counted as seen ``sightings`` times (confirmed); no views kept."""
    n = len(balls)
    info = np.zeros((n, 2, 2))
    vec = np.zeros((n, 2))
    for j, b in enumerate(balls):
        if not b.sigma_m > 0:
            raise ValueError(f"ball {j}: sigma_m must be > 0 m, got {b.sigma_m}")
        w = 1.0 / b.sigma_m**2
        info[j] = np.eye(2) * w
        vec[j] = w * np.array([b.x_m, b.y_m])
    z = np.zeros(n, dtype=np.int64)
    m = MarkerMap(
        info=info,
        vec=vec,
        sightings=z + sightings,
        first_frame=z - 10**6,
        last_frame=z - 10**6,
        loaded=True,
    )
    return m

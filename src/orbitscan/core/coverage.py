"""The coverage map of an orbit: heading sectors x levels, each covered by a good photo.

A level's round is cut into ``sectors`` equal heading sectors (one per planned shot), sector
``k`` centred on the level's origin heading plus ``k`` steps (counter-clockwise, the way the
orbit turns). A sector is covered when a kept photo's camera heading falls in it: photos one
step apart then overlap as planned, and a missing sector is a gap of two steps. The same map
serves the mission (which sectors to fly again before the round ends), the report (the ring)
and a resumed flight (where to start): from the photos' headings and levels, nothing else.

>>> import math
>>> m = coverage_map([0.0, math.pi / 2, math.pi], [1, 1, 1], sectors=4, levels_total=1)
>>> m.missing, m.complete
(((1, 3),), False)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CoverageMap",
    "coverage_map",
    "next_missing",
    "sector_centre",
    "sector_of",
    "sectors_covered",
]


def sector_of(yaw: float, origin_yaw: float, sectors: int) -> int:
    """The sector (0..sectors-1) a camera heading ``yaw`` (ENU rad) falls in.

    >>> sector_of(0.1, 0.0, 4), sector_of(-0.1, 0.0, 4), sector_of(3.0, 0.0, 4)
    (0, 0, 2)
    """
    step = 2.0 * math.pi / sectors
    return math.floor((yaw - origin_yaw) / step + 0.5) % sectors


def sectors_covered(
    yaw: float, origin_yaw: float, sectors: int, tolerance: float = 0.5
) -> tuple[int, ...]:
    """The sectors a photo at heading ``yaw`` covers: those whose centre is within
    ``tolerance`` steps of it (0.5: its own sector; 0.75: a photo near a border covers both).

    >>> sectors_covered(0.0, 0.0, 8), sectors_covered(0.5, 0.0, 8, 0.75)
    ((0,), (0, 1))
    """
    off = (yaw - origin_yaw) * sectors / (2.0 * math.pi)
    out = []
    for k in range(sectors):
        d = (off - k + sectors / 2.0) % sectors - sectors / 2.0  # steps from k's centre
        if abs(d) <= tolerance:
            out.append(k)
    return tuple(out)


def sector_centre(origin_yaw: float, sector: int, sectors: int) -> float:
    """The heading (ENU rad, wrapped to (-pi, pi]) at the centre of ``sector``."""
    a = origin_yaw + sector * 2.0 * math.pi / sectors
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True, kw_only=True, slots=True)
class CoverageMap:
    """Good photos per sector and level, and which sectors needed a re-shot photo.

    ``good[level - 1, sector]`` counts kept photos; ``reshot`` marks sectors where a photo was
    put aside (whether or not a later one covered it); ``origin_yaw[level - 1]`` is the level's
    sector 0 (NaN for a level with no photo).
    """

    good: NDArray[np.int64]
    reshot: NDArray[np.bool_]
    origin_yaw: NDArray[np.float64]

    @property
    def sectors(self) -> int:
        return int(self.good.shape[1])

    @property
    def missing(self) -> tuple[tuple[int, int], ...]:
        """(level, sector) of every sector without a good photo, levels from 1."""
        lv, sec = np.nonzero(self.good == 0)
        return tuple((int(a) + 1, int(b)) for a, b in zip(lv, sec, strict=True))

    @property
    def complete(self) -> bool:
        return bool((self.good > 0).all())

    @property
    def covered_fraction(self) -> float:
        return float((self.good > 0).mean()) if self.good.size else 0.0

    def level_missing(self, level: int) -> tuple[int, ...]:
        """Sectors of ``level`` (from 1) without a good photo."""
        return tuple(int(k) for k in np.nonzero(self.good[level - 1] == 0)[0])


def coverage_map(
    yaws: ArrayLike,
    levels: ArrayLike,
    *,
    sectors: int,
    levels_total: int | None = None,
    kept: ArrayLike | None = None,
    origins: Sequence[float] | None = None,
    tolerance: float = 0.5,
) -> CoverageMap:
    """The coverage map of photos at camera headings ``yaws`` (ENU rad) on ``levels`` (from 1).

    Parameters
    ----------
    yaws, levels : (N,) array_like
        Each photo's camera heading and level.
    sectors : int
        Sectors per level (the planned shots per round).
    levels_total : int, optional
        Levels of the plan (default the highest level seen).
    kept : (N,) array_like of bool, optional
        Which photos were kept (default all); a photo not kept marks its sector re-shot.
    origins : sequence of float, optional
        Each level's sector-0 heading (default: the level's first kept photo).
    tolerance : float
        A photo covers the sectors whose centre is within this many steps of its heading
        (:func:`sectors_covered`).
    """
    y = np.asarray(yaws, float).reshape(-1)
    lv = np.asarray(levels, int).reshape(-1)
    ok = np.ones(len(y), bool) if kept is None else np.asarray(kept, bool).reshape(-1)
    if not (len(y) == len(lv) == len(ok)):
        raise ValueError(f"yaws, levels and kept differ in length: {len(y)}, {len(lv)}, {len(ok)}")
    if not 1 <= sectors <= 10_000:
        raise ValueError(f"sectors must be in 1..10000, got {sectors}")
    n_levels = int(levels_total if levels_total is not None else (lv.max() if len(lv) else 1))
    if n_levels < 1 or (len(lv) and (lv.min() < 1 or lv.max() > n_levels)):
        raise ValueError(f"levels must be in 1..{n_levels}, got {sorted(set(lv.tolist()))}")
    good = np.zeros((n_levels, sectors), np.int64)
    reshot = np.zeros((n_levels, sectors), bool)
    origin = np.full(n_levels, np.nan)
    for level in range(1, n_levels + 1):
        on = lv == level
        if origins is not None and level <= len(origins):
            origin[level - 1] = origins[level - 1]
        elif (on & ok).any():
            origin[level - 1] = y[on & ok][0]
        elif on.any():
            origin[level - 1] = y[on][0]
        if not math.isfinite(origin[level - 1]):
            continue
        for yaw, good_photo in zip(y[on], ok[on], strict=True):
            if not good_photo:
                reshot[level - 1, sector_of(float(yaw), float(origin[level - 1]), sectors)] = True
                continue
            for k in sectors_covered(float(yaw), float(origin[level - 1]), sectors, tolerance):
                good[level - 1, k] += 1
    return CoverageMap(good=good, reshot=reshot, origin_yaw=origin)


def next_missing(
    covered: Sequence[bool], yaw: float, origin_yaw: float
) -> tuple[int, float] | None:
    """The next uncovered sector ahead of heading ``yaw`` the way the orbit turns (CCW), and
    the heading left to turn to its centre (rad, >= minus half a step: a sector whose centre
    was just passed still counts as reachable); None when every sector is covered.

    >>> k, ahead = next_missing([True, False, True, True], 0.2, 0.0)
    >>> k, round(ahead, 3)
    (1, 1.371)
    """
    n = len(covered)
    if all(covered):
        return None
    step = 2.0 * math.pi / n
    best: tuple[int, float] | None = None
    for k, done in enumerate(covered):
        if done:
            continue
        ahead = (origin_yaw + k * step - yaw + 0.5 * step) % (2.0 * math.pi) - 0.5 * step
        if best is None or ahead < best[1]:
            best = (k, ahead)
    return best

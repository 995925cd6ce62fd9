"""Which image pairs to match: orbit neighbours (cyclic within each level, closing its loop),
the nearest by recorded position, each photo with the ones above and below it on the next level
(:func:`level_pairs`), or every pair."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

__all__ = ["exhaustive_pairs", "level_pairs", "levels_by_height", "orbit_pairs"]


def orbit_pairs(
    names: list[str],
    *,
    overlap: int,
    positions: dict[str, NDArray[np.float64]] | None = None,
    spatial_neighbours: int = 0,
) -> list[tuple[str, str]]:
    """Image pairs to match: each image with the next ``overlap`` ones, wrapping around (an
    orbit's last photos meet its first), plus the ``spatial_neighbours`` nearest by position.

    >>> orbit_pairs(["a", "b", "c", "d", "e"], overlap=1)
    [('a', 'b'), ('b', 'c'), ('c', 'd'), ('d', 'e'), ('a', 'e')]
    """
    n = len(names)
    seen: set[tuple[int, int]] = set()
    pairs: list[tuple[int, int]] = []

    def add(i: int, j: int) -> None:
        key = (min(i, j), max(i, j))
        if i != j and key not in seen:
            seen.add(key)
            pairs.append(key)

    for i in range(n):
        for k in range(1, min(overlap, n - 1) + 1):
            add(i, (i + k) % n)
    if positions and spatial_neighbours > 0:
        for i, j in _spatial(names, positions, spatial_neighbours):
            add(i, j)
    return [(names[i], names[j]) for i, j in pairs]


def _spatial(
    names: list[str], positions: dict[str, NDArray[np.float64]], k: int
) -> list[tuple[int, int]]:
    """Index pairs of each positioned image with its ``k`` nearest by position."""
    idx = [i for i, nm in enumerate(names) if nm in positions]
    if len(idx) < 2:
        return []
    from scipy.spatial import cKDTree

    xyz = np.array([positions[names[i]] for i in idx])
    _, nn = cKDTree(xyz).query(xyz, k=min(k + 1, len(idx)))
    return [(idx[a], idx[int(b)]) for a, row in enumerate(np.atleast_2d(nn)) for b in row[1:]]


def exhaustive_pairs(names: list[str]) -> list[tuple[str, str]]:
    return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]


def levels_by_height(heights: NDArray[np.float64], gap_m: float) -> NDArray[np.intp]:
    """The level (0 = lowest) of each photo from its recorded height (m): a new level wherever
    the sorted heights jump by more than ``gap_m``.

    >>> levels_by_height(np.array([6.1, 13.4, 5.9, 20.8, 13.3]), 2.0).tolist()
    [0, 1, 0, 2, 1]
    """
    h = np.asarray(heights, float)
    order = np.argsort(h, kind="stable")
    out = np.zeros(len(h), dtype=np.intp)
    level = 0
    for a, b in pairwise(order):
        if h[b] - h[a] > gap_m:
            level += 1
        out[b] = level
    return out


def level_pairs(
    names: list[str],
    positions: dict[str, NDArray[np.float64]],
    *,
    overlap: int,
    across: int,
    gap_m: float,
    spatial_neighbours: int = 0,
) -> list[tuple[str, str]]:
    """The pairs of a multi-level orbit from the recorded positions (m, ENU): each level's
    photos (in name order) with their next ``overlap``, cyclically within the level (its
    round's last photos meet its first, not the next level's), and each photo with the
    ``across`` photos of the level above nearest to it in azimuth about the lowest level's
    centre (by position alone a cap on a smaller circle meets no ring), plus the
    ``spatial_neighbours`` nearest by position. Photos without a position are paired in order
    with their neighbours only.

    >>> ring = [(np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, 4, endpoint=False)]
    >>> pos = {f"{i}": np.array([*ring[i % 4], 5.0 * (i // 4)]) for i in range(8)}
    >>> sorted(level_pairs(list(pos), pos, overlap=1, across=1, gap_m=2.0))[:6]
    [('0', '1'), ('0', '3'), ('0', '4'), ('1', '2'), ('1', '5'), ('2', '3')]
    """
    known = [n for n in names if n in positions]
    if len(known) < 2:
        return orbit_pairs(names, overlap=overlap)
    xyz = np.array([positions[n] for n in known])
    level = levels_by_height(xyz[:, 2], gap_m)
    centre = xyz[level == 0, :2].mean(axis=0)
    azimuth = np.arctan2(xyz[:, 1] - centre[1], xyz[:, 0] - centre[0])
    order = {n: i for i, n in enumerate(names)}
    out: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()

    def add(a: str, b: str) -> None:
        key = (a, b) if order[a] < order[b] else (b, a)
        if a != b and key not in seen:
            seen.add(key)
            out.append(key)

    for lv in range(int(level.max()) + 1):
        ring = [known[i] for i in np.flatnonzero(level == lv)]
        for a, b in orbit_pairs(ring, overlap=overlap):
            add(a, b)
        above = np.flatnonzero(level == lv + 1)
        if across <= 0 or len(above) == 0:
            continue
        for i in np.flatnonzero(level == lv):
            gap = np.abs(np.angle(np.exp(1j * (azimuth[above] - azimuth[i]))))
            for j in above[np.argsort(gap, kind="stable")[:across]]:
                add(known[int(i)], known[int(j)])
    for p, q in _spatial(names, positions, spatial_neighbours) if spatial_neighbours else []:
        add(names[p], names[q])
    for n in (n for n in names if n not in positions):
        k = order[n]
        for m in names[max(0, k - overlap) : k + overlap + 1]:
            add(n, m)
    return out

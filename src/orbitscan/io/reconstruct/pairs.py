"""Which image pairs to match: orbit neighbours (cyclic, closing the loop) plus the nearest by
recorded position, or every pair."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["exhaustive_pairs", "orbit_pairs"]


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
        idx = [i for i, nm in enumerate(names) if nm in positions]
        if len(idx) > 1:
            from scipy.spatial import cKDTree

            xyz = np.array([positions[names[i]] for i in idx])
            kk = min(spatial_neighbours + 1, len(idx))
            _, nn = cKDTree(xyz).query(xyz, k=kk)
            for a, row in enumerate(np.atleast_2d(nn)):
                for b in row[1:]:
                    add(idx[a], idx[int(b)])
    return [(names[i], names[j]) for i, j in pairs]


def exhaustive_pairs(names: list[str]) -> list[tuple[str, str]]:
    return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]

"""Experimental designs for campaigns: full factorial, orthogonal arrays, seeded random draws.

A design is a list of runs; each run gives, for every factor, the index of its level. Factors
are given by their level counts, in order. The orthogonal arrays are the standard strength-2
arrays built over a Galois field GF(p) (p = 2 or 3): the run index's k base-p digits are the
basic columns, and every other column is a linear combination of them (mod p), one per nonzero
coefficient vector up to a scalar. In such an array every pair of columns holds every pair of
levels equally often, so each factor's main effect is measured over balanced levels of the
others with far fewer runs than the full factorial (L9: four 3-level factors in 9 runs, not 81).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ARRAYS",
    "OrthogonalArray",
    "cross_runs",
    "full_factorial",
    "is_orthogonal",
    "orthogonal_array",
    "orthogonal_design",
    "random_design",
]


@dataclass(frozen=True, kw_only=True, slots=True)
class OrthogonalArray:
    """A standard orthogonal array ``L<runs>(<levels>^<columns>)``."""

    name: str
    levels: int  # levels of every column
    runs: int
    columns: int

    def __post_init__(self) -> None:
        if self.levels not in (2, 3):
            raise ValueError(f"levels {self.levels}: accepted 2 or 3 (GF(2), GF(3))")
        k = round(math.log(self.runs, self.levels))
        if self.levels**k != self.runs or k < 2:
            raise ValueError(f"runs {self.runs}: accepted a power levels^k with k >= 2")
        if self.columns != (self.runs - 1) // (self.levels - 1):
            raise ValueError(f"columns {self.columns}: must be (runs - 1) / (levels - 1)")


ARRAYS: dict[str, OrthogonalArray] = {
    a.name: a
    for a in (
        OrthogonalArray(name="L4", levels=2, runs=4, columns=3),
        OrthogonalArray(name="L8", levels=2, runs=8, columns=7),
        OrthogonalArray(name="L9", levels=3, runs=9, columns=4),
        OrthogonalArray(name="L16", levels=2, runs=16, columns=15),
        OrthogonalArray(name="L27", levels=3, runs=27, columns=13),
        OrthogonalArray(name="L32", levels=2, runs=32, columns=31),
    )
}


def _coefficients(p: int, k: int) -> list[tuple[int, ...]]:
    """Nonzero vectors of GF(p)^k whose first nonzero entry is 1 (one per line through 0),
    the basic columns (a single 1) first, then by number of nonzero entries."""
    vectors = []
    for v in itertools.product(range(p), repeat=k):
        nonzero = [x for x in v if x]
        if nonzero and nonzero[0] == 1:
            vectors.append(v)
    return sorted(vectors, key=lambda v: (sum(x != 0 for x in v), [-x for x in v]))


def orthogonal_array(name: str) -> NDArray[np.int64]:
    """The array ``name`` (a key of :data:`ARRAYS`) as (runs, columns) level indices.

    >>> orthogonal_array("L4").tolist()
    [[0, 0, 0], [0, 1, 1], [1, 0, 1], [1, 1, 0]]
    >>> orthogonal_array("L9").shape
    (9, 4)
    """
    if name not in ARRAYS:
        raise ValueError(f"orthogonal array {name!r}; accepted: {', '.join(ARRAYS)}")
    spec = ARRAYS[name]
    p = spec.levels
    k = round(math.log(spec.runs, p))
    digits = np.array(list(itertools.product(range(p), repeat=k)), dtype=np.int64)  # (runs, k)
    coeffs = np.array(_coefficients(p, k), dtype=np.int64).T  # (k, columns)
    return (digits @ coeffs) % p


def is_orthogonal(array: NDArray[np.int64]) -> bool:
    """Strength 2: in every pair of columns every pair of levels appears equally often.

    >>> is_orthogonal(orthogonal_array("L8"))
    True
    >>> is_orthogonal(np.array([[0, 0], [0, 1], [1, 1], [1, 1]]))
    False
    """
    a = np.asarray(array)
    runs, cols = a.shape
    for i, j in itertools.combinations(range(cols), 2):
        li, lj = np.unique(a[:, i]), np.unique(a[:, j])
        expected = runs / (len(li) * len(lj))
        pairs = a[:, i] * (int(a.max()) + 1) + a[:, j]
        _, counts = np.unique(pairs, return_counts=True)
        if len(counts) != len(li) * len(lj) or not np.all(counts == expected):
            return False
    return True


def full_factorial(level_counts: Sequence[int]) -> list[tuple[int, ...]]:
    """Every combination of levels, the last factor varying fastest.

    >>> full_factorial([2, 3])
    [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]
    """
    _check_counts(level_counts)
    return list(itertools.product(*(range(n) for n in level_counts)))


def orthogonal_design(
    level_counts: Sequence[int], array: str | None = None
) -> tuple[str, list[tuple[int, ...]]]:
    """The factors on the first columns of an orthogonal array: ``(array name, runs)``.

    Factors with one level are constant (index 0) and take no column; every other factor must
    have the array's number of levels. Without ``array`` the smallest array that holds the
    factors is taken.

    >>> name, runs = orthogonal_design([3, 3, 1, 3])
    >>> name, len(runs), runs[1]
    ('L9', 9, (0, 1, 0, 2))
    """
    _check_counts(level_counts)
    if array is not None and array not in ARRAYS:
        raise ValueError(f"orthogonal array {array!r}; accepted: {', '.join(ARRAYS)}")
    varied = [i for i, n in enumerate(level_counts) if n > 1]
    levels = sorted({level_counts[i] for i in varied})
    if len(levels) > 1:
        raise ValueError(
            f"an orthogonal array needs every varied factor at the same number of levels, not "
            f"{levels}; accepted: all at 2 levels (L4, L8, L16, L32) or all at 3 (L9, L27), "
            "the others crossed with the array (design.crossed) or fixed (one level)"
        )
    if not varied:
        return "", [tuple(0 for _ in level_counts)]
    s = levels[0]
    if array is None:
        fits = [a for a in ARRAYS.values() if a.levels == s and a.columns >= len(varied)]
        if not fits:
            raise ValueError(
                f"no standard orthogonal array holds {len(varied)} factors at {s} levels; "
                f"accepted: up to {max(a.columns for a in ARRAYS.values() if a.levels == s)}"
                if s in (2, 3)
                else f"orthogonal arrays have 2 or 3 levels per factor, not {s}"
            )
        array = min(fits, key=lambda a: a.runs).name
    spec = ARRAYS[array]
    if spec.levels != s or spec.columns < len(varied):
        raise ValueError(
            f"{array} holds up to {spec.columns} factors at {spec.levels} levels, not "
            f"{len(varied)} at {s}"
        )
    table = orthogonal_array(array)
    runs = []
    for row in table:
        run = [0] * len(level_counts)
        for col, i in enumerate(varied):
            run[i] = int(row[col])
        runs.append(tuple(run))
    return array, runs


def random_design(level_counts: Sequence[int], draws: int, seed: int) -> list[tuple[int, ...]]:
    """``draws`` distinct runs drawn uniformly from the full factorial (seeded, repeatable).

    >>> random_design([2, 2], 4, seed=0) == random_design([2, 2], 4, seed=0)
    True
    >>> sorted(random_design([2, 2], 4, seed=1)) == full_factorial([2, 2])
    True
    """
    _check_counts(level_counts)
    total = math.prod(level_counts)
    if not 1 <= draws <= total:
        raise ValueError(f"design.draws {draws}: accepted 1 to {total} (the full factorial)")
    if total > 2**62:
        raise ValueError(f"{total} combinations of levels; accepted: at most 2^62")
    rng = np.random.default_rng(seed)
    picks = rng.choice(total, size=draws, replace=False)
    runs = []
    for flat in picks.tolist():
        run = []
        for n in reversed(level_counts):
            flat, digit = divmod(flat, n)
            run.append(digit)
        runs.append(tuple(reversed(run)))
    return runs


def cross_runs(
    inner: Sequence[tuple[int, ...]], outer: Sequence[tuple[int, ...]]
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Every inner run with every outer run (outer varying slowest).

    >>> cross_runs([(0,), (1,)], [(0,), (1,)])
    [((0,), (0,)), ((1,), (0,)), ((0,), (1,)), ((1,), (1,))]
    """
    return [(i, o) for o in outer for i in inner]


def _check_counts(level_counts: Sequence[int]) -> None:
    for n in level_counts:
        if n < 1:
            raise ValueError(f"a factor with {n} levels; accepted: 1 or more levels")

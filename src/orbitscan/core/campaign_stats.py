"""Statistics of a campaign's missions: a success rate with its Wilson confidence interval, the
main effects of the factors, percentiles that ignore missing values."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "LevelEffect",
    "Proportion",
    "main_effects",
    "nan_percentile",
    "sorted_levels",
    "success_rate",
    "wilson_interval",
]

Level = float | str


def wilson_interval(successes: int, n: int, *, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927; Newcombe 1998's method 3).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n
    successes, which a campaign where every mission landed needs.

    Parameters
    ----------
    successes, n : int
        Successes out of ``n`` trials (0 <= successes <= n, n >= 1).
    confidence : float
        Two-sided confidence level, in (0, 1).

    Returns
    -------
    (low, high) : tuple of float
        Bounds of the proportion, fractions in [0, 1].

    >>> lo, hi = wilson_interval(81, 263)  # Newcombe 1998, table I: 0.2553 to 0.3662
    >>> round(lo, 4), round(hi, 4)
    (0.2553, 0.3662)
    """
    if n < 1:
        raise ValueError(f"n is {n}; accepted: at least 1 trial")
    if not 0 <= successes <= n:
        raise ValueError(f"successes is {successes}; accepted: 0 to n ({n})")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence is {confidence}; accepted: strictly between 0 and 1")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2) / (1 + z2n)
    half = z * math.sqrt(p * (1 - p) / n + z2n / (4 * n)) / (1 + z2n)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True, kw_only=True, slots=True)
class Proportion:
    """``successes`` of ``n``, the rate and its Wilson interval (fractions; NaN when n is 0)."""

    successes: int
    n: int
    rate: float
    low: float
    high: float


def success_rate(ok: ArrayLike, *, confidence: float = 0.95) -> Proportion:
    """The share of true values in ``ok`` (bool, shape (N,)) with its Wilson interval."""
    flags = np.asarray(ok, bool).ravel()
    n, k = len(flags), int(flags.sum())
    if n == 0:
        return Proportion(successes=0, n=0, rate=math.nan, low=math.nan, high=math.nan)
    lo, hi = wilson_interval(k, n, confidence=confidence)
    return Proportion(successes=k, n=n, rate=k / n, low=lo, high=hi)


@dataclass(frozen=True, kw_only=True, slots=True)
class LevelEffect:
    """One level of a factor: its rows with a finite value (``n``), their mean and the main
    effect (that mean minus the grand mean of all finite values; NaN when ``n`` is 0)."""

    level: Level
    n: int
    mean: float
    effect: float


def sorted_levels(levels: Sequence[Level]) -> list[Level]:
    """The distinct levels, numbers in ascending order, then texts in alphabetical order."""
    distinct = set(levels)
    numbers = sorted(v for v in distinct if not isinstance(v, str))
    texts = sorted(v for v in distinct if isinstance(v, str))
    return [*numbers, *texts]


def main_effects(levels: Sequence[Level], values: ArrayLike) -> list[LevelEffect]:
    """The main effect of one factor on one response: per level, the mean response minus the
    grand mean (the effects of a balanced design sum to zero).

    Parameters
    ----------
    levels : sequence of float or str, length N
        The factor's level of each row.
    values : array_like, shape (N,)
        The response of each row (a success as 1.0, an error in its unit); NaN rows are left
        out of both the level's mean and the grand mean.

    >>> [round(e.effect, 6) for e in main_effects(["a", "a", "b", "b"], [1.0, 3.0, 5.0, 7.0])]
    [-2.0, 2.0]
    """
    v = np.asarray(values, float).ravel()
    if len(v) != len(levels):
        raise ValueError(f"values has {len(v)} rows; accepted: one per level ({len(levels)})")
    finite = np.isfinite(v)
    grand = float(v[finite].mean()) if finite.any() else math.nan
    lv = np.array(levels, dtype=object)
    out = []
    for level in sorted_levels(list(levels)):
        pick = (lv == level) & finite
        n = int(pick.sum())
        mean = float(v[pick].mean()) if n else math.nan
        out.append(LevelEffect(level=level, n=n, mean=mean, effect=mean - grand))
    return out


def nan_percentile(values: ArrayLike, q: float) -> float:
    """The ``q``-th percentile (0-100, linear interpolation) of the finite values; NaN when
    there are none."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if len(v) else math.nan

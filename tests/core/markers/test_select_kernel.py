"""The compiled order statistics of the marker kernels give numpy's exactly: the median of a
coverage window's chroma (``median_of``, as ``np.median``) and the k-th smallest of a split
window's (``rank_value``, as ``np.partition``), on spread, repeated, clustered and extreme
values, and leave the caller's values alone."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.core.markers.kernels.common import median_of, rank_value

_FINITE = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(_FINITE, min_size=1, max_size=400), st.integers(min_value=0, max_value=5))
def test_median_of_is_numpys(values: list[float], pad: int) -> None:
    buf = np.array(values + [7.0] * pad)  # values past n are not read
    before = buf.copy()
    assert median_of(buf, len(values)) == np.median(np.array(values))
    assert np.array_equal(buf, before)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=6), min_size=1, max_size=600))
def test_median_of_repeated_values(levels: list[int]) -> None:
    """Chroma of 8-bit pixels takes few distinct values: long runs of equal ones."""
    buf = np.array(levels, float) * 0.013 - 0.02
    assert median_of(buf, buf.size) == np.median(buf)


def test_median_of_large_windows() -> None:
    rng = np.random.default_rng(5)
    for n in (33, 1000, 2500, 4001):
        for buf in (
            rng.normal(size=n),
            np.round(rng.normal(size=n), 2),
            np.concatenate([rng.normal(size=n // 3), np.full(n - n // 3, 0.25)]),
            rng.exponential(size=n) ** 6,  # most values in the lowest bins
            np.where(rng.random(n) < 0.5, 1e-9, 1e9) + rng.normal(size=n) * 1e-12,
        ):
            assert median_of(buf, n) == np.median(buf)


def test_median_of_edge_cases() -> None:
    assert math.isnan(median_of(np.array([1.0, 2.0]), 0))
    assert math.isnan(median_of(np.array([1.0, math.nan, 3.0]), 3))
    assert median_of(np.array([1.0, math.inf, 2.0]), 3) == 2.0
    assert math.isnan(median_of(np.array([-math.inf, math.inf]), 2))  # as np.median's
    assert median_of(np.array([4.0]), 1) == 4.0
    # infinities and a span that overflows (no bin width): sorted, as numpy's
    spread = np.array([-1e308, 1e308, 3.0, -2.0] * 10 + [math.inf, -math.inf] * 20)
    for n in (40, 41, 80):
        assert median_of(spread, n) == np.median(spread[:n])
        assert rank_value(spread[:n].copy(), n, n // 3) == np.partition(spread[:n], n // 3)[n // 3]
    assert median_of(np.full(100, 0.3), 100) == 0.3
    assert median_of(np.array([5e-324, 0.0, 1e-323, 5e-324]), 4) == np.median(
        [5e-324, 0.0, 1e-323, 5e-324]
    )


@settings(max_examples=300, deadline=None)
@given(st.lists(_FINITE, min_size=1, max_size=400), st.data())
def test_rank_value_is_partitions(values: list[float], data: st.DataObject) -> None:
    k = data.draw(st.integers(min_value=0, max_value=len(values) - 1))
    a = np.array(values)
    assert rank_value(a.copy(), a.size, k) == np.partition(a, k)[k]

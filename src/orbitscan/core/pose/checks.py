"""Input checks shared by the pose estimators: array shapes, finiteness, collinearity."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["as_array", "collinear", "rms"]

_COLLINEAR_RATIO = 1e-6  # second / first singular value of the centred points


def as_array(values: ArrayLike, what: str, *trailing: int) -> NDArray[np.float64]:
    """``values`` as float64 of shape (N, *trailing); ValueError naming ``what`` otherwise.

    >>> as_array([[1, 2]], "uv", 2).shape
    (1, 2)
    >>> as_array([[1, float("nan")]], "uv", 2)
    Traceback (most recent call last):
    ...
    ValueError: uv has a value that is not finite (row 0); accepted: finite numbers
    """
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 + len(trailing) or tuple(a.shape[1:]) != trailing:
        shape = ", ".join(["N", *map(str, trailing)])
        raise ValueError(f"{what} must have shape ({shape}), got {a.shape}")
    bad = ~np.isfinite(a.reshape(len(a), -1)).all(axis=1)
    if bad.any():
        raise ValueError(
            f"{what} has a value that is not finite (row {int(np.argmax(bad))}); "
            "accepted: finite numbers"
        )
    return np.ascontiguousarray(a)


def collinear(points: NDArray[np.float64]) -> bool:
    """Whether points (N, D) lie on one line (or one point), relative to their spread.

    >>> collinear(np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2.0]]))
    True
    """
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    return bool(len(s) < 2 or s[0] == 0 or s[1] <= _COLLINEAR_RATIO * s[0])


def rms(values: NDArray[np.float64]) -> float:
    """Root mean square (NaN for none)."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")

"""Similarity transforms between point sets: the model frame onto the world (Umeyama 1991)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["Similarity", "align_similarity"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Similarity:
    """``p_dst = scale * rotation @ p_src + translation``; falsy with a reason on failure."""

    scale: float = float("nan")
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    translation: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    reason: str = ""

    def __bool__(self) -> bool:
        return not self.reason

    def apply(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return self.scale * p @ self.rotation.T + self.translation


def align_similarity(src: NDArray[np.float64], dst: NDArray[np.float64]) -> Similarity:
    """Least-squares similarity taking points ``src`` (N, 3) onto ``dst`` (N, 3) (Umeyama 1991).

    >>> rng = np.random.default_rng(0)
    >>> a = rng.normal(size=(10, 3))
    >>> r = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> s = align_similarity(a, 2.0 * a @ r.T + [1, 2, 3])
    >>> round(s.scale, 9), np.allclose(s.rotation, r), np.round(s.translation, 9).tolist()
    (2.0, True, [1.0, 2.0, 3.0])
    """
    a = np.asarray(src, dtype=float).reshape(-1, 3)
    b = np.asarray(dst, dtype=float).reshape(-1, 3)
    if len(a) != len(b):
        return Similarity(reason=f"{len(a)} source points but {len(b)} target points")
    if len(a) < 3:
        return Similarity(reason=f"need >= 3 point pairs to align, got {len(a)}")
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    da, db = a - mu_a, b - mu_b
    var_a = float((da**2).sum() / len(a))
    if var_a < 1e-18:
        return Similarity(reason="source points coincide")
    cov = db.T @ da / len(a)
    u, d, vt = np.linalg.svd(cov)
    if d[1] < 1e-12 * max(d[0], 1e-300):
        return Similarity(reason="points are collinear; rotation about their line is undefined")
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1.0
    rot = u @ s @ vt
    scale = float(np.trace(np.diag(d) @ s) / var_a)
    return Similarity(scale=scale, rotation=rot, translation=mu_b - scale * rot @ mu_a)

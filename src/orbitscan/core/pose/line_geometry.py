"""The geometry of pose from lines: viewing planes, the seed's orthogonal iteration on the
coplanarity error (§4.2, eq. 4-9 to 4-14), linear starts and the image-space residual.

Line i has two world points ``P_i1, P_i2`` (N, 2, 3) and direction ``n_i``; its image line and
the optical centre span the viewing plane with unit normal ``N_i`` in the camera frame. A correct
pose puts every point and direction in its plane (eq. 4-9): ``N_i^T (R P + t) = 0`` and
``N_i^T R n_i = 0``. ``C_i = I - N_i N_i^T`` projects onto the plane (the seed's ``s s^T + m m^T``
with (s, m) an orthonormal basis of the plane, eq. 4-10/4-11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics

__all__ = [
    "OrthogonalIterationResult",
    "dlt_general",
    "dlt_planar",
    "is_planar",
    "line_residuals_px",
    "orthogonal_iteration",
    "translation_for_rotation",
    "undistorted_pixels",
    "viewing_plane_normals",
]

_PLANAR_RATIO = 1e-3  # third / first singular value of the centred 3D points


def viewing_plane_normals(
    lines_uv: NDArray[np.float64], intrinsics: CameraIntrinsics
) -> NDArray[np.float64]:
    """Unit normals (N, 3, camera frame) of the planes through the optical centre and each image
    line (N, 2, 2 pixels; distortion removed); a zero row where the two pixels coincide."""
    rays = intrinsics.ray(lines_uv.reshape(-1, 2)).reshape(-1, 2, 3)
    n = np.cross(rays[:, 0], rays[:, 1])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 1e-12, n / norm, 0.0)


def undistorted_pixels(
    lines_uv: NDArray[np.float64], intrinsics: CameraIntrinsics
) -> NDArray[np.float64]:
    """The image points (N, 2, 2) with the lens distortion removed, in pixels of the pinhole."""
    rays = intrinsics.ray(lines_uv.reshape(-1, 2))
    u = intrinsics.fx * rays[:, 0] / rays[:, 2] + intrinsics.cx
    v = intrinsics.fy * rays[:, 1] / rays[:, 2] + intrinsics.cy
    return np.stack([u, v], axis=1).reshape(-1, 2, 2)


def line_residuals_px(
    rotation: NDArray[np.float64],
    translation: NDArray[np.float64],
    ends: NDArray[np.float64],
    image_px: NDArray[np.float64],
    intrinsics: CameraIntrinsics,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Signed distance (px, (N, 2)) of each measured image point (undistorted, (N, 2, 2)) to the
    image of its world line (the line through the projections of its two world points), and
    whether both world points lie in front of the camera (N,).

    The measured points carry the detection noise, so this is the error their noise explains:
    measured from the two world points' projections instead, a short detected segment would be
    extrapolated and its noise magnified.
    """
    cam = ends @ rotation.T + translation  # (N, 2, 3)
    front = np.asarray((cam[..., 2] > 0).all(axis=1), dtype=bool)
    k = np.array([intrinsics.fx, intrinsics.fy, 1.0])
    c = np.array([intrinsics.cx, intrinsics.cy, 0.0])
    h = cam * k + c * cam[..., 2:3]  # homogeneous pixels K X
    line = np.cross(h[:, 0], h[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        line = line / np.linalg.norm(line[:, :2], axis=1, keepdims=True)
        d = line[:, None, 0] * image_px[..., 0] + line[:, None, 1] * image_px[..., 1]
        d = d + line[:, None, 2]
    return np.asarray(np.where(np.isfinite(d), d, np.inf), dtype=float), front


def is_planar(ends: NDArray[np.float64]) -> bool:
    """Whether the world points of the lines lie in one plane."""
    pts = ends.reshape(-1, 3)
    s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(s[2] <= _PLANAR_RATIO * s[0])


def translation_for_rotation(
    rotation: NDArray[np.float64], ends: NDArray[np.float64], projectors: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The t minimising the coplanarity error for a given R (eq. 4-14, with its sign):
    ``t = -(sum (I - C_i))^-1 sum (I - C_i) R P_i`` over both points of every line."""
    m = projectors  # (N, 3, 3) = N_i N_i^T = I - C_i
    f = 2.0 * m.sum(axis=0)
    rhs = np.einsum("nij,nkj->i", m, ends @ rotation.T)
    return -np.linalg.solve(f, rhs)


@dataclass(frozen=True, kw_only=True, slots=True)
class OrthogonalIterationResult:
    rotation: NDArray[np.float64]  # camera_from_world
    translation: NDArray[np.float64]
    error: float  # coplanarity error (m^2) at the end
    iterations: int


def orthogonal_iteration(
    rotation0: NDArray[np.float64],
    ends: NDArray[np.float64],
    directions: NDArray[np.float64],
    normals: NDArray[np.float64],
    *,
    direction_weight: float,
    max_iterations: int,
    tolerance: float,
) -> OrthogonalIterationResult:
    """The seed's orthogonal iteration from ``rotation0`` (camera_from_world).

    Each step takes the optimal t for the current R (eq. 4-14), projects the points and
    directions in the camera frame onto their viewing planes (``C_i (R P + t)``, ``C_i R n``),
    and solves the absolute orientation onto those projections by SVD with the determinant
    correction of eq. 4-13, so R stays a rotation. The error minimised is the seed's E(R, t)
    over both points of every line plus ``direction_weight`` times E(R) over the directions
    (eq. 4-12); it decreases at every step. Stops when it falls by less than ``tolerance``
    (relative) or after ``max_iterations``.
    """
    m = normals[:, :, None] * normals[:, None, :]  # (N, 3, 3) = I - C_i
    c = np.eye(3) - m
    pts = ends.reshape(-1, 3)
    pts_centred = pts - pts.mean(axis=0)
    c_pts = np.repeat(c, 2, axis=0)
    w = direction_weight * float(np.mean(np.sum(pts_centred**2, axis=1)))
    r = rotation0
    previous = np.inf
    err = np.inf
    it = 0
    for it in range(1, max_iterations + 1):
        t = translation_for_rotation(r, ends, m)
        cam = pts @ r.T + t
        rn = directions @ r.T
        q = np.einsum("nij,nj->ni", c_pts, cam)
        d = np.einsum("nij,nj->ni", c, rn)
        err = float(np.sum((cam - q) ** 2) + w * np.sum((rn - d) ** 2))
        if previous - err <= tolerance * max(previous, 1e-300) and it > 1:
            break
        previous = err
        b = (q - q.mean(axis=0)).T @ pts_centred + w * d.T @ directions
        u, _, vt = np.linalg.svd(b)
        s = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
        r = u @ s @ vt
    t = translation_for_rotation(r, ends, m)
    return OrthogonalIterationResult(rotation=r, translation=t, error=err, iterations=it)


def _rotation_from_matrix(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation nearest to ``a`` (polar decomposition)."""
    u, _, vt = np.linalg.svd(a)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0]) @ vt


def _normalise(pts: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    centre = pts.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((pts - centre) ** 2, axis=1)))) or 1.0
    return centre, scale


def dlt_general(
    ends: NDArray[np.float64], normals: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """A linear pose from >= 6 lines in general position: ``N^T [A | b] [P; 1] = 0`` for both
    points of every line, solved for the 12 entries by SVD (points centred and scaled), then A
    made a rotation. Returns (R, t) camera_from_world, or None when the system is degenerate."""
    pts = ends.reshape(-1, 3)
    nrm = np.repeat(normals, 2, axis=0)
    centre, scale = _normalise(pts)
    p = (pts - centre) / scale
    rows = np.concatenate([(nrm[:, :, None] * p[:, None, :]).reshape(-1, 9), nrm], axis=1)
    if len(rows) < 11:
        return None
    _, _, vt = np.linalg.svd(rows)
    sol = vt[-1]
    a, b = sol[:9].reshape(3, 3), sol[9:]
    det = np.linalg.det(a)
    if abs(det) < 1e-12:
        return None
    if det < 0:
        a, b = -a, -b
    lam = float(np.mean(np.linalg.svd(a, compute_uv=False)))
    r = _rotation_from_matrix(a)
    # camera point = scale R p + R centre + t, so b / lam = (R centre + t) / scale
    t = scale * b / lam - r @ centre
    return r, t


def dlt_planar(
    ends: NDArray[np.float64], normals: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """A linear pose from >= 4 lines whose points lie in one plane (the seed's P = [X, Y, 0] of
    eq. 4-5): ``N^T (X a1 + Y a2 + b) = 0`` with ``a1, a2 = lam R e1, lam R e2`` in the plane's
    frame (e1, e2), solved by SVD; the sign puts the points in front of the camera."""
    pts = ends.reshape(-1, 3)
    nrm = np.repeat(normals, 2, axis=0)
    centre, scale = _normalise(pts)
    _, _, frame = np.linalg.svd(pts - centre)
    e1, e2 = frame[0], frame[1]
    e3 = np.cross(e1, e2)
    xy = (pts - centre) @ np.stack([e1, e2], axis=1) / scale
    rows = np.concatenate([nrm * xy[:, :1], nrm * xy[:, 1:], nrm], axis=1)
    _, _, vt = np.linalg.svd(rows)
    sol = vt[-1]
    a1, a2, b = sol[:3], sol[3:6], sol[6:]
    lam = (np.linalg.norm(a1) + np.linalg.norm(a2)) / 2.0
    if lam < 1e-12:
        return None
    if b[2] < 0:  # the points' centre, R c + t = scale b / lam, must be in front
        lam = -lam
    r1, r2 = a1 / lam, a2 / lam
    basis = np.stack([e1, e2, e3], axis=1)
    r = _rotation_from_matrix(np.stack([r1, r2, np.cross(r1, r2)], axis=1)) @ basis.T
    t = scale * b / lam - r @ centre
    return r, t

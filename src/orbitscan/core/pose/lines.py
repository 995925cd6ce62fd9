"""Absolute camera pose from known world lines and image lines: the seed's orthogonal iteration
on the coplanarity error (§4.2), started from a linear solution inside RANSAC (or from many
rotations when there are too few lines for one), then refined in the image."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.pose.attitude import rotation_angle_deg
from orbitscan.core.pose.checks import as_array, rms
from orbitscan.core.pose.line_geometry import (
    OrthogonalIterationResult,
    dlt_general,
    dlt_planar,
    is_planar,
    line_residuals_px,
    orthogonal_iteration,
    undistorted_pixels,
    viewing_plane_normals,
)
from orbitscan.core.pose.results import CameraPose, PoseFailure

__all__ = ["MIN_LINES", "LinePoseParams", "estimate_pose_from_lines"]

MIN_LINES = 3  # three viewing planes fix the translation; P3L has up to 8 solutions


@dataclass(frozen=True, kw_only=True, slots=True)
class LinePoseParams:
    """Tuning of :func:`estimate_pose_from_lines`."""

    inlier_threshold_px: float = 2.0  # image point to the imaged world line; 4 sigma of 0.5 px
    ransac_confidence: float = 0.9999
    ransac_iterations: int = 500
    oi_max_iterations: int = 500
    oi_tolerance: float = 1e-12  # relative fall of the coplanarity error that ends OI
    direction_weight: float = 1.0  # E(R) of the directions against E(R, t), per scene size^2
    starts: int = 64  # rotations OI starts from when there are too few lines for RANSAC
    start_iterations: int = 30  # OI steps from each start before the best are polished
    polished_starts: int = 8  # starts run to convergence
    distinct_deg: float = 1.0  # two fitting poses further apart than this are ambiguous
    refine_rounds: int = 3  # image-space LM, re-select inliers, LM ...
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.inlier_threshold_px > 0:
            raise ValueError(f"inlier_threshold_px must be > 0, got {self.inlier_threshold_px}")
        if not 0 < self.ransac_confidence < 1:
            raise ValueError(f"ransac_confidence must be in (0, 1), got {self.ransac_confidence}")
        for name in (
            "ransac_iterations",
            "oi_max_iterations",
            "starts",
            "start_iterations",
            "polished_starts",
            "refine_rounds",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.oi_tolerance > 0:
            raise ValueError(f"oi_tolerance must be > 0, got {self.oi_tolerance}")
        if not self.direction_weight >= 0:
            raise ValueError(f"direction_weight must be >= 0, got {self.direction_weight}")


_Fit = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]  # R, t, inliers


@dataclass(frozen=True, kw_only=True, slots=True)
class _Lines:
    """The correspondences in the forms the steps use."""

    ends: NDArray[np.float64]  # (N, 2, 3) world points
    directions: NDArray[np.float64]  # (N, 3) unit, world
    normals: NDArray[np.float64]  # (N, 3) unit viewing-plane normals, camera
    image_px: NDArray[np.float64]  # (N, 2, 2) image points, undistorted pixels
    intrinsics: CameraIntrinsics

    def subset(self, idx: NDArray[np.int_] | NDArray[np.bool_]) -> _Lines:
        return _Lines(
            ends=self.ends[idx],
            directions=self.directions[idx],
            normals=self.normals[idx],
            image_px=self.image_px[idx],
            intrinsics=self.intrinsics,
        )

    def score(
        self, r: NDArray[np.float64], t: NDArray[np.float64], threshold_px: float
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Inlier mask (both image points within the threshold of the imaged world line, both world
        points in front) and the residuals (px, (N, 2))."""
        d, front = line_residuals_px(r, t, self.ends, self.image_px, self.intrinsics)
        return (np.abs(d).max(axis=1) < threshold_px) & front, d


def _oi(lines: _Lines, r0: NDArray[np.float64], p: LinePoseParams) -> OrthogonalIterationResult:
    return orthogonal_iteration(
        r0,
        lines.ends,
        lines.directions,
        lines.normals,
        direction_weight=p.direction_weight,
        max_iterations=p.oi_max_iterations,
        tolerance=p.oi_tolerance,
    )


def _translation_fixed(normals: NDArray[np.float64]) -> bool:
    """Whether the viewing planes fix a translation (their normals span 3D)."""
    ev = np.linalg.eigvalsh(normals.T @ normals)
    return bool(ev[0] > 1e-9 * ev[-1])


def _msac_cost(lines: _Lines, r: NDArray[np.float64], t: NDArray[np.float64], thr: float):  # type: ignore[no-untyped-def]
    """MSAC cost (squared residuals capped at the threshold, px^2) and the inlier mask."""
    mask, d = lines.score(r, t, thr)
    capped = np.minimum(np.where(mask[:, None], d**2, thr**2), thr**2)
    return float(capped.sum()), mask


def _local_optimisation(
    lines: _Lines, p: LinePoseParams, r: NDArray[np.float64], t: NDArray[np.float64]
) -> tuple[float, _Fit]:
    """Polish a hypothesis on its consensus: the seed's orthogonal iteration, then the image
    error (LM), the consensus chosen again, while the MSAC cost falls."""
    cost, mask = _msac_cost(lines, r, t, p.inlier_threshold_px)
    for _ in range(3):
        if mask.sum() < MIN_LINES or not _translation_fixed(lines.normals[mask]):
            break
        oi = _oi(lines.subset(mask), r, p)
        r2, t2 = _refine(lines.subset(mask), oi.rotation, oi.translation)
        cost2, mask2 = _msac_cost(lines, r2, t2, p.inlier_threshold_px)
        if cost2 >= cost:
            break
        r, t, cost, mask = r2, t2, cost2, mask2
    return cost, (r, t, mask)


def _iterations_needed(inlier_frac: float, k: int, p: LinePoseParams) -> int:
    """RANSAC draws for ``p.ransac_confidence`` of one all-inlier sample of size ``k``."""
    miss = 1.0 - inlier_frac**k
    if miss <= 0.0:
        return 1
    if miss >= 1.0:
        return p.ransac_iterations
    return math.ceil(math.log(1.0 - p.ransac_confidence) / math.log(miss))


def _ransac(lines: _Lines, p: LinePoseParams, planar: bool) -> _Fit | None:
    """LO-MSAC over minimal linear solutions (4 coplanar or 6 general lines); each new best
    hypothesis is polished on its consensus (:func:`_local_optimisation`)."""
    n = len(lines.ends)
    k = 4 if planar else 6
    dlt = dlt_planar if planar else dlt_general
    rng = np.random.default_rng(p.seed)
    best: _Fit | None = None
    best_cost = np.inf
    needed = p.ransac_iterations
    it = 0
    while it < min(needed, p.ransac_iterations):
        it += 1
        sample = lines.subset(rng.choice(n, size=k, replace=False))
        if not _translation_fixed(sample.normals):
            continue
        hyp = dlt(sample.ends, sample.normals)
        if hyp is None:
            continue
        cost, _ = _msac_cost(lines, *hyp, p.inlier_threshold_px)
        if cost >= best_cost:
            continue
        cost, fit = _local_optimisation(lines, p, *hyp)
        if cost < best_cost:
            best, best_cost = fit, cost
            needed = _iterations_needed(float(fit[2].sum()) / n, k, p)
    return best if best is not None and best[2].sum() >= MIN_LINES else None


def _linear_all(lines: _Lines, p: LinePoseParams, planar: bool) -> _Fit | None:
    """The linear solution on exactly the minimal number of lines, polished by OI; None when
    it leaves a line outside the threshold or behind the camera."""
    hyp = (dlt_planar if planar else dlt_general)(lines.ends, lines.normals)
    if hyp is None:
        return None
    oi = _oi(lines, hyp[0], p)
    mask, _ = lines.score(oi.rotation, oi.translation, p.inlier_threshold_px)
    return (oi.rotation, oi.translation, mask) if mask.all() else None


def _multistart(lines: _Lines, p: LinePoseParams) -> _Fit | PoseFailure:
    """Orthogonal iteration on all lines from ``p.starts`` rotations (a few steps each, the most
    promising then to convergence); the smallest image error of the poses that put the lines in
    front wins. Lines that fit two distinct poses within the threshold are ambiguous (three
    lines often are: P3L has up to 8 solutions) and give a failure, not a guess."""
    starts = Rotation.random(p.starts, random_state=p.seed).as_matrix()
    short = replace(p, oi_max_iterations=min(p.oi_max_iterations, p.start_iterations))
    trial = sorted(((_oi(lines, r0, short).error, i) for i, r0 in enumerate(starts)))
    fits: list[tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]] = []
    for _, i in trial[: p.polished_starts]:
        oi = _oi(lines, starts[i], p)
        r, t = _refine(lines, oi.rotation, oi.translation)
        mask, d = lines.score(r, t, p.inlier_threshold_px)
        _, front = line_residuals_px(r, t, lines.ends, lines.image_px, lines.intrinsics)
        if front.all():
            fits.append((rms(d.reshape(-1)), r, t, mask))
    if not fits:
        return PoseFailure(reason="no pose puts the lines in front of the camera")
    fits.sort(key=lambda f: f[0])
    _, r, t, mask = fits[0]
    rivals = [f for f in fits[1:] if f[3].all() and rotation_angle_deg(f[1] @ r.T) > p.distinct_deg]
    if mask.all() and rivals:
        return PoseFailure(
            reason=f"ambiguous: the {len(lines.ends)} lines fit poses "
            f"{rotation_angle_deg(rivals[0][1] @ r.T):.0f} deg apart equally well; give more lines"
        )
    return r, t, mask


def _refine(
    lines: _Lines,
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    *,
    robust_px: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Levenberg-Marquardt on the distances of the image points to the imaged world lines; with
    ``robust_px`` a Cauchy loss of that scale instead (trust region), for all lines at once."""

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ r
        d, _ = line_residuals_px(rot, x[3:], lines.ends, lines.image_px, lines.intrinsics)
        return np.where(np.isfinite(d), d, 1e6).reshape(-1)

    x0 = np.concatenate([np.zeros(3), t])
    if 2 * len(lines.ends) < 6:
        return r, t
    if robust_px is None:
        sol = least_squares(residuals, x0, method="lm", x_scale="jac")
    else:
        sol = least_squares(residuals, x0, x_scale="jac", loss="cauchy", f_scale=robust_px)
    return Rotation.from_rotvec(sol.x[:3]).as_matrix() @ r, sol.x[3:]


def _prepare(
    lines_in_world: ArrayLike, lines_uv: ArrayLike, intrinsics: CameraIntrinsics
) -> _Lines | PoseFailure:
    ends = as_array(lines_in_world, "lines_in_world", 2, 3)
    uv = as_array(lines_uv, "lines_uv", 2, 2)
    if len(ends) != len(uv):
        raise ValueError(f"lines_in_world has {len(ends)} lines but lines_uv {len(uv)}")
    if len(ends) < MIN_LINES:
        return PoseFailure(reason=f"too few lines: {len(ends)} given, at least {MIN_LINES} needed")
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    if (short := length <= 1e-9 * max(1.0, float(np.abs(ends).max()))).any():
        return PoseFailure(
            reason=f"degenerate geometry: line {int(np.argmax(short))}'s two 3D points coincide"
        )
    normals = viewing_plane_normals(uv, intrinsics)
    if (flat := ~normals.any(axis=1)).any():
        return PoseFailure(
            reason=f"degenerate geometry: line {int(np.argmax(flat))}'s two image points coincide"
        )
    if not _translation_fixed(normals):
        return PoseFailure(
            reason="degenerate geometry: the image lines all pass through one point, so the "
            "distance along it is not fixed"
        )
    return _Lines(
        ends=ends,
        directions=(ends[:, 1] - ends[:, 0]) / length[:, None],
        normals=normals,
        image_px=undistorted_pixels(uv, intrinsics),
        intrinsics=intrinsics,
    )


def estimate_pose_from_lines(
    lines_in_world: ArrayLike,
    lines_uv: ArrayLike,
    intrinsics: CameraIntrinsics,
    params: LinePoseParams | None = None,
) -> CameraPose | PoseFailure:
    """The camera pose from N >= 3 world lines and their image lines; outliers allowed.

    Parameters
    ----------
    lines_in_world
        (N, 2, 3) two world points on each line, ENU metres.
    lines_uv
        (N, 2, 2) two pixels on each line's image (not necessarily the projections of the world
        points), in the distorted image of ``intrinsics``.
    intrinsics
        The camera; the pixels are undistorted before the lines are formed.
    params
        Thresholds, RANSAC and orthogonal-iteration limits.

    Returns
    -------
    CameraPose or PoseFailure
        The pose (``reprojection_rms_px``: the distance of the image points to the image of
        their world line, over the inlier lines), or why there is none.

    Notes
    -----
    With enough lines for a linear solution (4 in one plane, else 6) plus one, RANSAC draws
    minimal sets and solves them linearly; every better consensus is polished by the seed's
    orthogonal iteration. With fewer lines, orthogonal iteration runs on all of them from
    ``params.starts`` rotations. The winner is refined by Levenberg-Marquardt on the image
    distances, with the inlier lines chosen again between rounds.

    Examples
    --------
    >>> from orbitscan.core.frames import world_from_camera, transform_points
    >>> k = CameraIntrinsics(fx=800., fy=800., cx=320., cy=240., width_px=640, height_px=480)
    >>> pose = world_from_camera([0.0, -20.0, 10.0], np.pi / 2, -0.4)
    >>> rng = np.random.default_rng(1)
    >>> ends = rng.uniform([-5, -5, 0], [5, 5, 4], (10, 2, 3))
    >>> cam = transform_points(np.linalg.inv(pose), ends.reshape(-1, 3)).reshape(10, 2, 3)
    >>> on_line = cam[:, :1] + np.array([0.2, 0.7])[None, :, None] * (cam[:, 1:] - cam[:, :1])
    >>> uv = k.project(on_line.reshape(-1, 3)).reshape(10, 2, 2)
    >>> est = estimate_pose_from_lines(ends, uv, k)
    >>> est.inliers, bool(np.allclose(est.world_from_camera, pose, atol=1e-6))
    (10, True)
    """
    p = params or LinePoseParams()
    lines = _prepare(lines_in_world, lines_uv, intrinsics)
    if isinstance(lines, PoseFailure):
        return lines
    n = len(lines.ends)
    planar = is_planar(lines.ends)
    k = 4 if planar else 6
    found: _Fit | PoseFailure | None = None
    if n > k:
        found = _ransac(lines, p, planar)
    elif n == k:
        found = _linear_all(lines, p, planar)
    if found is None:
        found = _multistart(lines, p)
    if isinstance(found, PoseFailure):
        return found
    r, t, mask = found
    # The consensus a sample found can leave out true lines that its own optimum misses by a
    # little more than the threshold: a robust fit over all lines lets them back in.
    if mask.sum() < n:
        r2, t2 = _refine(lines, r, t, robust_px=p.inlier_threshold_px / 2.0)
        cost2, mask2 = _msac_cost(lines, r2, t2, p.inlier_threshold_px)
        if cost2 < _msac_cost(lines, r, t, p.inlier_threshold_px)[0]:
            r, t, mask = r2, t2, mask2
    for _ in range(p.refine_rounds):
        if mask.sum() < MIN_LINES:
            return PoseFailure(reason=f"fewer than {MIN_LINES} lines fit the pose")
        r, t = _refine(lines.subset(mask), r, t)
        again, _ = lines.score(r, t, p.inlier_threshold_px)
        if np.array_equal(again, mask):
            break
        mask = again
    if mask.sum() < MIN_LINES:
        return PoseFailure(reason=f"fewer than {MIN_LINES} lines fit the pose")
    _, d = lines.score(r, t, p.inlier_threshold_px)
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3] = r.T
    world_from_cam[:3, 3] = -r.T @ t
    return CameraPose.from_transform(
        world_from_cam,
        reprojection_rms_px=rms(d[mask].reshape(-1)),
        inlier_mask=mask,
        method="lines",
    )

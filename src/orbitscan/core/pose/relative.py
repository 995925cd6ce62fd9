"""Relative pose of two images (seed 003 §5): SIFT matches with Lowe's ratio test, a RANSAC
essential matrix, the cheirality check of its decomposition, and the seed's iterative
refinement of the relative shooting angle on the inliers (§5.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.pose.attitude import rotation_angle_deg
from orbitscan.core.pose.checks import as_array, rms
from orbitscan.core.pose.results import PoseFailure, RelativePose

__all__ = [
    "RelativePoseParams",
    "estimate_relative_pose",
    "intrinsics_for_image",
    "match_features",
    "relative_pose_from_matches",
]

Refinement = Literal["sampson", "seed", "none"]


@dataclass(frozen=True, kw_only=True, slots=True)
class RelativePoseParams:
    """Tuning of :func:`estimate_relative_pose`.

    ``refine``: ``"sampson"`` (default) moves R and the direction of t together to minimise the
    Sampson distance (px) of the inliers, a first-order image error; ``"seed"`` is the seed's
    §5.2: t from E E^T = -[t]x^2 (eq. 5-2), then R by Gauss-Newton on the algebraic epipolar
    error m'^T [t]x R m (eq. 5-4) with R = R0 R(mu); ``"none"`` keeps OpenCV's decomposition.
    """

    n_features: int = 8000  # SIFT keypoints per image
    ratio: float = 0.8  # Lowe's ratio test (Lowe 2004, fig. 11)
    ransac_threshold_px: float = 1.0  # Sampson distance of an inlier
    ransac_confidence: float = 0.9999
    ransac_iterations: int = 10000
    refine: Refinement = "sampson"
    refine_rounds: int = 3  # refinement, inliers chosen again, ...
    seed_iterations: int = 20  # Gauss-Newton steps of the seed's refinement (Table 5.1)
    min_inliers: int = 15
    min_parallax_deg: float = 0.5  # median ray angle below which t (and so R) is unreliable
    max_planar_frac: float = 0.99  # inliers a rival pose from a homography fits: ambiguous
    distinct_deg: float = 1.0  # a rival pose this far from the chosen one makes it ambiguous

    def __post_init__(self) -> None:
        if self.n_features < 8:
            raise ValueError(f"n_features must be >= 8, got {self.n_features}")
        if not 0 < self.ratio <= 1:
            raise ValueError(f"ratio must be in (0, 1], got {self.ratio}")
        if not self.ransac_threshold_px > 0:
            raise ValueError(f"ransac_threshold_px must be > 0, got {self.ransac_threshold_px}")
        if not 0 < self.ransac_confidence < 1:
            raise ValueError(f"ransac_confidence must be in (0, 1), got {self.ransac_confidence}")
        if self.refine not in ("sampson", "seed", "none"):
            raise ValueError(f"refine must be 'sampson', 'seed' or 'none', got {self.refine!r}")
        for name in ("ransac_iterations", "refine_rounds", "seed_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.min_inliers < 5:
            raise ValueError(
                f"min_inliers must be >= 5 (the five-point minimum), got {self.min_inliers}"
            )
        if not 0 < self.max_planar_frac <= 1:
            raise ValueError(f"max_planar_frac must be in (0, 1], got {self.max_planar_frac}")
        if not self.min_parallax_deg >= 0:
            raise ValueError(f"min_parallax_deg must be >= 0, got {self.min_parallax_deg}")


def intrinsics_for_image(
    intrinsics: CameraIntrinsics, width_px: int, height_px: int
) -> CameraIntrinsics:
    """The intrinsics of an image of this size from the camera: unchanged at its size, scaled at
    the same aspect (a resized photo), cut to the aspect otherwise (a video frame of a still
    lens, see ``CameraIntrinsics.cropped_to_aspect``).

    >>> k = CameraIntrinsics(fx=2000., fy=2000., cx=1999.5, cy=1499.5, width_px=4000, height_px=3000)
    >>> intrinsics_for_image(k, 640, 480).fx, intrinsics_for_image(k, 1280, 720).cy
    (320.0, 359.5)
    """
    if (width_px, height_px) == (intrinsics.width_px, intrinsics.height_px):
        return intrinsics
    if abs(width_px / height_px - intrinsics.width_px / intrinsics.height_px) < 0.01:
        return intrinsics.scaled(width_px, height_px)
    return intrinsics.cropped_to_aspect(width_px, height_px)


def _grey(image: NDArray[np.generic], what: str) -> NDArray[np.uint8]:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = img[..., :3]
    elif img.ndim != 2:
        raise ValueError(f"{what} must be (H, W) or (H, W, 3) pixels, got shape {img.shape}")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.dtype != np.uint8:
        raise ValueError(f"{what} must be uint8 or uint16, got {img.dtype}")
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(img)


def match_features(
    image_a: NDArray[np.generic],
    image_b: NDArray[np.generic],
    params: RelativePoseParams | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SIFT matches of two images (RGB or grey): Lowe's ratio test both ways, kept when each is
    the other's best. Returns pixels (M, 2) in A and in B; empty (0, 2) arrays when none."""
    p = params or RelativePoseParams()
    ga, gb = _grey(image_a, "image_a"), _grey(image_b, "image_b")
    sift = cv2.SIFT_create(nfeatures=p.n_features)  # type: ignore[attr-defined]
    ka, da = sift.detectAndCompute(ga, None)
    kb, db = sift.detectAndCompute(gb, None)
    empty = np.empty((0, 2))
    if da is None or db is None or len(ka) < 2 or len(kb) < 2:
        return empty, empty.copy()
    matcher = cv2.BFMatcher(cv2.NORM_L2)

    def ratio_pass(d1: NDArray[np.float32], d2: NDArray[np.float32]) -> dict[int, int]:
        out = {}
        for pair in matcher.knnMatch(d1, d2, k=2):
            if len(pair) == 2 and pair[0].distance < p.ratio * pair[1].distance:
                out[pair[0].queryIdx] = pair[0].trainIdx
        return out

    ab, ba = ratio_pass(da, db), ratio_pass(db, da)
    pairs = [(i, j) for i, j in ab.items() if ba.get(j) == i]
    if not pairs:
        return empty, empty.copy()
    uv_a = np.array([ka[i].pt for i, _ in pairs], dtype=float)
    uv_b = np.array([kb[j].pt for _, j in pairs], dtype=float)
    return uv_a, uv_b


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _sampson_px(
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    f: float,
) -> NDArray[np.float64]:
    """Signed Sampson distance (px) of normalised homogeneous points (M, 3) under E = [t]x R."""
    e = _skew(t) @ r
    ea = xa @ e.T
    eb = xb @ e
    num = np.sum(xb * ea, axis=1)
    den = np.sqrt(ea[:, 0] ** 2 + ea[:, 1] ** 2 + eb[:, 0] ** 2 + eb[:, 1] ** 2)
    return f * num / np.maximum(den, 1e-300)


def _triangulate(
    r: NDArray[np.float64], t: NDArray[np.float64], xa: NDArray[np.float64], xb: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Whether each match triangulates in front of both cameras, and the angle (deg) between
    its two rays."""
    pa = np.hstack([np.eye(3), np.zeros((3, 1))])
    pb = np.hstack([r, t.reshape(3, 1)])
    h = cv2.triangulatePoints(pa, pb, xa[:, :2].T.copy(), xb[:, :2].T.copy())
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (h[:3] / h[3]).T
    in_b = x @ r.T + t
    front = np.isfinite(x).all(axis=1) & (x[:, 2] > 0) & (in_b[:, 2] > 0)
    centre_b = -r.T @ t
    ray_a, ray_b = x, x - centre_b
    cos = np.sum(ray_a * ray_b, axis=1) / np.maximum(
        np.linalg.norm(ray_a, axis=1) * np.linalg.norm(ray_b, axis=1), 1e-300
    )
    return front, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _tangent_basis(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Two unit vectors (2, 3) orthogonal to the unit vector t."""
    helper = np.eye(3)[int(np.argmin(np.abs(t)))]
    b1 = np.cross(t, helper)
    b1 /= np.linalg.norm(b1)
    return np.stack([b1, np.cross(t, b1)])


def _refine_sampson(
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    f: float,
    robust_px: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """R and the direction of t minimising the Sampson distance (5 parameters)."""
    basis = _tangent_basis(t)

    def unpack(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        tt = t + x[3:] @ basis
        return Rotation.from_rotvec(x[:3]).as_matrix() @ r, tt / np.linalg.norm(tt)

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return _sampson_px(*unpack(x), xa, xb, f)

    if robust_px is None:
        sol = least_squares(residuals, np.zeros(5), method="lm")
    else:
        sol = least_squares(residuals, np.zeros(5), loss="soft_l1", f_scale=robust_px)
    return unpack(sol.x)


def _refine_seed(
    e: NDArray[np.float64],
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    iterations: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The seed's §5.2: t from E E^T = I - t t^T (unit t; eq. 5-2/5-3: the eigenvector of the
    smallest eigenvalue, signed like the cheirality-checked t), then R = R0 R(mu) by
    Gauss-Newton on the algebraic error m_b^T [t]x R m_a (eq. 5-4, Jacobian eq. 5-5), stopped
    when the residual sum stops falling (Table 5.1, step 5)."""
    _, vecs = np.linalg.eigh(e @ e.T)
    t_seed = vecs[:, 0] * np.sign(vecs[:, 0] @ t or 1.0)
    tx = _skew(t_seed)
    g_prev = np.inf
    for _ in range(iterations):
        res = np.einsum("ni,ij,nj->n", xb, tx @ r, xa)
        g = float(res @ res)
        if g >= g_prev:
            break
        g_prev = g
        # d/dmu of m_b^T [t]x R (I + [mu]x) m_a = -m_b^T [t]x R [m_a]x
        jac = -np.einsum("ni,ij,njk->nk", xb, tx @ r, np.stack([_skew(a) for a in xa]))
        mu, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        r = r @ Rotation.from_rotvec(mu).as_matrix()
    return r, t_seed


def _support(
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    f: float,
    p: RelativePoseParams,
) -> NDArray[np.bool_]:
    """The matches a pose explains: Sampson distance under the threshold, in front of both."""
    front, _ = _triangulate(r, t, xa, xb)
    return np.asarray((np.abs(_sampson_px(r, t, xa, xb, f)) < p.ransac_threshold_px) & front)


def _refine_rounds(
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    inliers: NDArray[np.bool_],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    f: float,
    p: RelativePoseParams,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | PoseFailure:
    """``params.refine`` on the inliers, the inliers chosen again between rounds."""
    for round_ in range(p.refine_rounds if p.refine != "none" else 0):
        if p.refine == "sampson":
            robust = p.ransac_threshold_px if round_ == 0 else None
            r, t = _refine_sampson(r, t, xa[inliers], xb[inliers], f, robust)
        else:
            r, t = _refine_seed(_skew(t) @ r, r, t, xa[inliers], xb[inliers], p.seed_iterations)
        again = _support(r, t, xa, xb, f, p)
        if again.sum() < p.min_inliers:
            return PoseFailure(reason=f"fewer than {p.min_inliers} matches fit the refined pose")
        if np.array_equal(again, inliers):
            break
        inliers = again
    return r, t, inliers


def _planar_rivals(
    r: NDArray[np.float64],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    ideal_a: NDArray[np.float64],
    ideal_b: NDArray[np.float64],
    k: NDArray[np.float64],
    f: float,
    p: RelativePoseParams,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Other poses (R, unit t) that fit the inliers as well, when they lie on one plane: a
    plane's homography decomposes into two poses in front of the camera, and the essential
    matrix cannot tell them apart."""
    h, h_mask = cv2.findHomography(ideal_a, ideal_b, cv2.RANSAC, 2.0 * p.ransac_threshold_px)
    if h is None or h_mask is None or h_mask.sum() < p.max_planar_frac * len(xa):
        return []
    _, rotations, translations, _ = cv2.decomposeHomographyMat(h, k)
    rivals = []
    for rc_cv, tc_cv in zip(rotations, translations, strict=True):
        rc = np.asarray(rc_cv, dtype=np.float64)
        tc = np.asarray(tc_cv, dtype=np.float64).reshape(3)
        norm = float(np.linalg.norm(tc))
        if norm < 1e-9 or rotation_angle_deg(rc @ r.T) < p.distinct_deg:
            continue
        unit = np.asarray(tc / norm, dtype=np.float64)
        if np.mean(_support(rc, unit, xa, xb, f, p)) >= p.max_planar_frac:
            rivals.append((rc, unit))
    return rivals


def _resolve_plane(
    r: NDArray[np.float64],
    t: NDArray[np.float64],
    inliers: NDArray[np.bool_],
    xa: NDArray[np.float64],
    xb: NDArray[np.float64],
    ideal: tuple[NDArray[np.float64], NDArray[np.float64]],
    k: NDArray[np.float64],
    f: float,
    p: RelativePoseParams,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | PoseFailure:
    """Keep the pose, or switch to a planar rival, by what the matches off the plane say: the
    pose that explains clearly more of all the matches wins; a tie is a failure."""
    rivals = _planar_rivals(
        r, xa[inliers], xb[inliers], ideal[0][inliers], ideal[1][inliers], k, f, p
    )
    if not rivals:
        return r, t, inliers
    margin = max(10, int(0.01 * len(xa)))  # matches off the plane that decide
    own = int(_support(r, t, xa, xb, f, p).sum())
    counts = [int(_support(rc, tc, xa, xb, f, p).sum()) for rc, tc in rivals]
    best = rivals[int(np.argmax(counts))]
    theirs = max(counts)
    if own >= theirs + margin:
        return r, t, inliers
    apart = rotation_angle_deg(best[0] @ r.T)
    if theirs >= own + margin:
        return _refine_rounds(
            best[0], best[1], _support(best[0], best[1], xa, xb, f, p), xa, xb, f, p
        )
    return PoseFailure(
        reason=f"degenerate geometry: the inliers lie on one plane, and a second relative pose "
        f"{apart:.1f} deg away explains the matches as well ({theirs} against {own}); give "
        "views that share structure off the plane"
    )


def relative_pose_from_matches(
    uv_a: ArrayLike,
    uv_b: ArrayLike,
    intrinsics: CameraIntrinsics,
    params: RelativePoseParams | None = None,
) -> RelativePose | PoseFailure:
    """The relative pose from matched pixels (M, 2) of the same camera in images A and B.

    The pixels are undistorted, E is found by RANSAC (MAGSAC++) at ``ransac_threshold_px``,
    decomposed with OpenCV's cheirality check, refined on its inliers (``params.refine``) with
    the inliers chosen again (Sampson distance under the threshold, triangulated in front of
    both cameras) between rounds. When the inliers lie on one plane, the homography's other
    decomposition is a rival pose: the one of the two that explains clearly more of all the
    matches is kept (and refined), a tie is refused.

    Returns
    -------
    RelativePose or PoseFailure
        The pose of B in A's optical frame (unit translation), or why there is none: too few
        matches or inliers, the same view, too little parallax (a pure rotation fixes no
        translation), or a plane that two poses explain equally.
    """
    p = params or RelativePoseParams()
    a = as_array(uv_a, "uv_a", 2)
    b = as_array(uv_b, "uv_b", 2)
    if len(a) != len(b):
        raise ValueError(f"uv_a has {len(a)} rows but uv_b {len(b)}; give one each")
    if len(a) < p.min_inliers:
        return PoseFailure(
            reason=f"too few matches: {len(a)} found, at least {p.min_inliers} needed"
        )
    moved_px = float(np.median(np.linalg.norm(a - b, axis=1)))
    if moved_px < p.ransac_threshold_px:
        return PoseFailure(
            reason=f"degenerate geometry: the matches move {moved_px:.2f} px (median) between the "
            "images; the two views are the same"
        )
    ra, rb = intrinsics.ray(a), intrinsics.ray(b)
    xa, xb = ra / ra[:, 2:3], rb / rb[:, 2:3]
    k = intrinsics.matrix
    ideal_a, ideal_b = (xa @ k.T)[:, :2], (xb @ k.T)[:, :2]
    f = float(np.sqrt(intrinsics.fx * intrinsics.fy))
    e, mask = cv2.findEssentialMat(
        ideal_a,
        ideal_b,
        k,
        method=cv2.USAC_MAGSAC,
        prob=p.ransac_confidence,
        threshold=p.ransac_threshold_px,
        maxIters=p.ransac_iterations,
    )
    if e is None or e.shape != (3, 3) or mask is None:
        return PoseFailure(
            reason="no essential matrix fits the matches (RANSAC found no consensus)"
        )
    n_front, r_cv, t_cv, mask = cv2.recoverPose(e, ideal_a, ideal_b, k, mask=mask.copy())
    if n_front < p.min_inliers:
        return PoseFailure(
            reason=f"too few inliers: {n_front} matches fit the essential matrix in front of both "
            f"cameras, at least {p.min_inliers} needed"
        )
    r: NDArray[np.float64] = np.asarray(r_cv, dtype=float)
    t: NDArray[np.float64] = np.asarray(t_cv, dtype=float).reshape(3)
    inliers = mask.reshape(-1) > 0
    refined = _refine_rounds(r, t, inliers, xa, xb, f, p)
    if isinstance(refined, PoseFailure):
        return refined
    r, t, inliers = refined
    resolved = _resolve_plane(r, t, inliers, xa, xb, (ideal_a, ideal_b), k, f, p)
    if isinstance(resolved, PoseFailure):
        return resolved
    r, t, inliers = resolved
    _, parallax = _triangulate(r, t, xa[inliers], xb[inliers])
    median_parallax = float(np.median(parallax))
    if median_parallax < p.min_parallax_deg:
        return PoseFailure(
            reason=f"degenerate geometry: the views' rays meet at {median_parallax:.2f} deg "
            f"(median), under {p.min_parallax_deg:g} deg: too short a baseline or a pure rotation"
        )
    return RelativePose.from_b_from_a(
        r,
        t,
        inlier_mask=inliers,
        epipolar_rms_px=rms(_sampson_px(r, t, xa[inliers], xb[inliers], f)),
        parallax_deg=median_parallax,
    )


def estimate_relative_pose(
    image_a: NDArray[np.generic],
    image_b: NDArray[np.generic],
    intrinsics: CameraIntrinsics,
    params: RelativePoseParams | None = None,
) -> RelativePose | PoseFailure:
    """The pose of camera B relative to camera A from their images (RGB or grey, the size of
    ``intrinsics``): :func:`match_features` then :func:`relative_pose_from_matches`."""
    p = params or RelativePoseParams()
    for what, img in (("image_a", image_a), ("image_b", image_b)):
        h, w = np.asarray(img).shape[:2]
        if (w, h) != (intrinsics.width_px, intrinsics.height_px):
            raise ValueError(
                f"{what} is {w}x{h} px but the camera {intrinsics.width_px}x{intrinsics.height_px}; "
                "adapt the intrinsics with intrinsics_for_image"
            )
    uv_a, uv_b = match_features(image_a, image_b, p)
    return relative_pose_from_matches(uv_a, uv_b, intrinsics, p)

"""Batch least squares over the kept views: the balls' positions and every frame's pose
correction (the drone's bias) at once.

Each sighting says ``ball_j = c_f + t_f + s_f R(yaw_f + theta_f) q`` within its covariance
(``s_f`` the frame's cast scale, :mod:`.model`); the corrections and scales of consecutive
frames differ by at most the bias process's step (a prior), every scale lies within
``scale_sigma`` of 1, the first frame of the flight is the map's gauge (correction 0, scale 1; a
map loaded from saved balls keeps their frame instead), and what the views dropped from the window
knew about a ball stays as a prior on it. Linearised about the current estimate and solved as a
sparse normal system (two Gauss-Newton steps).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.markermap.params import MarkerMapParams

__all__ = ["refine_map"]

_GAUGE_INFO = 1e8  # the first frame's correction is the map frame's definition


def _rotations(a: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def refine_map(m: MarkerMap, params: MarkerMapParams) -> MarkerMap:
    """The map after the batch refinement of its last ``refine_window`` frames."""
    from dataclasses import replace

    n_frames = m.frames
    n_balls = len(m.info)
    f0 = max(0, n_frames - params.refine_window)
    views = np.flatnonzero(m.view_frame >= f0)
    if n_balls == 0 or len(views) < 3 or n_frames - f0 < 2:
        return m
    balls = m.positions
    # per frame: the pose correction (t_e, t_n, theta) and the cast scale
    corr = np.c_[m.frame_correction[f0:], m.frame_scale[f0:]]
    for _ in range(2):
        balls, corr = _step(m, params, views, f0, balls, corr)
    info = m.info
    vec = np.einsum("jab,jb->ja", info, balls)
    frame_correction = m.frame_correction.copy()
    frame_correction[f0:] = corr[:, :3]
    frame_scale = m.frame_scale.copy()
    frame_scale[f0:] = corr[:, 3]
    last = corr[-1]
    return replace(
        m,
        vec=vec,
        frame_correction=frame_correction,
        frame_scale=frame_scale,
        correction=(float(last[0]), float(last[1]), float(last[2])),
        scale=float(last[3]),
    )


def _step(
    m: MarkerMap,
    params: MarkerMapParams,
    views: NDArray[np.intp],
    f0: int,
    balls: NDArray[np.float64],
    corr: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One Gauss-Newton step of the batch problem about (balls, corr)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    n_balls = len(balls)
    n_win = len(corr)
    n = 2 * n_balls + 4 * n_win
    fr = m.view_frame[views] - f0
    bj = m.view_ball[views]
    q = m.view_q[views]
    pose = m.frame_pose[f0:]
    scale = corr[fr, 3]
    rot = _rotations(pose[fr, 2] + corr[fr, 2])
    w = rot @ m.view_info[views] @ np.transpose(rot, (0, 2, 1)) / scale[:, None, None] ** 2
    r_q = np.einsum("kab,kb->ka", rot, q)
    pred = pose[fr, :2] + corr[fr, :2] + scale[:, None] * r_q
    res = balls[bj] - pred
    perp = np.c_[-r_q[:, 1], r_q[:, 0]]
    k = len(views)
    jac = np.zeros((k, 2, 6))
    jac[:, :, 0:2] = np.eye(2)
    jac[:, :, 2:4] = -np.eye(2)
    jac[:, :, 4] = -scale[:, None] * perp
    jac[:, :, 5] = -r_q
    h_blocks = np.einsum("kai,kab,kbj->kij", jac, w, jac)
    g_blocks = -np.einsum("kai,kab,kb->ki", jac, w, res)  # d res / d x = jac
    base = 2 * n_balls + 4 * fr
    var = np.stack([2 * bj, 2 * bj + 1, base, base + 1, base + 2, base + 3], axis=1)
    rows = [np.repeat(var, 6, axis=1).ravel()]
    cols = [np.tile(var, (1, 6)).ravel()]
    vals = [h_blocks.ravel()]
    g = np.zeros(n)
    np.add.at(g, var.ravel(), g_blocks.ravel())
    # what the views outside the window knew about each ball: a prior at its current position
    inwin = np.zeros((n_balls, 2, 2))
    np.add.at(inwin, bj, w)
    prior = m.info - inwin
    evals, evecs = np.linalg.eigh(prior)
    prior = evecs @ (np.maximum(evals, 0.0)[:, :, None] * np.transpose(evecs, (0, 2, 1)))
    prior_balls = np.linalg.solve(m.info, m.vec[:, :, None])[:, :, 0]
    bvar = np.stack([2 * np.arange(n_balls), 2 * np.arange(n_balls) + 1], axis=1)
    rows.append(np.repeat(bvar, 2, axis=1).ravel())
    cols.append(np.tile(bvar, (1, 2)).ravel())
    vals.append(prior.ravel())
    np.add.at(g, bvar.ravel(), np.einsum("jab,jb->ja", prior, prior_balls - balls).ravel())
    _process_priors(m, params, n_balls, f0, corr, rows, cols, vals, g)
    h = coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsc()
    delta = spsolve(h, g)
    if not np.all(np.isfinite(delta)):
        return balls, corr
    balls = balls + delta[: 2 * n_balls].reshape(-1, 2)
    corr = corr + delta[2 * n_balls :].reshape(-1, 4)
    return balls, corr


def _process_priors(
    m: MarkerMap,
    params: MarkerMapParams,
    n_balls: int,
    f0: int,
    corr: NDArray[np.float64],
    rows: list[NDArray[np.int64]],
    cols: list[NDArray[np.int64]],
    vals: list[NDArray[np.float64]],
    g: NDArray[np.float64],
) -> None:
    """The frames' priors into the normal system (``rows``, ``cols``, ``vals`` and ``g``, in
    place): the bias process between consecutive frames, the scales about 1, the gauge."""
    n_win = len(corr)
    # the bias process: consecutive corrections and scales differ by a step of known size
    step_info = np.array(params.step_info())
    d = corr[1:] - corr[:-1]
    for c in range(4):
        a = 2 * n_balls + 4 * np.arange(n_win - 1) + c
        b = a + 4
        wc = step_info[c]
        rows += [a, b, a, b]
        cols += [a, b, b, a]
        vals += [np.full(len(a), wc)] * 2 + [np.full(len(a), -wc)] * 2
        np.add.at(g, a, wc * d[:, c])
        np.add.at(g, b, -wc * d[:, c])
    # every scale about 1 (the start view's) within ``scale_sigma``
    sv = 2 * n_balls + 4 * np.arange(n_win) + 3
    rows.append(sv)
    cols.append(sv)
    vals.append(np.full(n_win, 1 / params.scale_sigma**2))
    g[sv] += (1.0 - corr[:, 3]) / params.scale_sigma**2
    # the gauge: the flight's first frame defines the map frame (and its scale); a later
    # window start keeps its current correction within one step
    gauge = f0 == 0 and not m.loaded  # a loaded map's balls fix the frame themselves
    g0 = np.full(4, _GAUGE_INFO) if gauge else step_info
    target0 = (
        np.array([0.0, 0.0, 0.0, 1.0])
        if gauge
        else np.r_[m.frame_correction[f0], m.frame_scale[f0]]
    )
    a0 = 2 * n_balls + np.arange(4)
    rows.append(a0)
    cols.append(a0)
    vals.append(g0)
    g[a0] += g0 * (target0 - corr[0])

"""One frame into the map: cast, associate, correct the pose, add the sightings.

Each detection is cast onto the plane of ball centres from the frame's pose
(:func:`~orbitscan.core.guidance.geometry.ground_points`, then the drone's position estimate and
compass), with the covariance the detector's pixel noise gives it there. Detections are matched
to mapped balls by nearest neighbour within a gate; the frame's pose correction (the drone's
bias: position and compass) is the weighted least-squares fit of its sightings to the mapped
balls, with the previous frame's correction as a prior; the sightings then enter their balls
(information form), unmatched ones start candidates. A ball unseen for ``closure_frames`` and
seen again closes the loop, and the batch refinement (:mod:`.refine`) runs then and every
``refine_every`` frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from orbitscan.core.guidance.geometry import ViewGeometry, as_marker_uv, ground_points
from orbitscan.core.markermap.curve import widest_gap
from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.markermap.params import MarkerMapParams
from orbitscan.core.markermap.refine import refine_map

__all__ = ["FrameFix", "cast_points", "update_map"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FrameFix:
    """What one frame did to the map: the frame's camera pose in the map frame, the sightings
    used to correct it, and whether it closed the loop."""

    camera_xy: tuple[float, float]  # m, map frame
    yaw: float  # rad, map frame (the compass heading corrected)
    registered: int  # sightings of confirmed balls the pose rests on (the start view: its own)
    matched: tuple[int, ...]  # each detection's ball in the map before the frame (-1 new, SECOND)
    closed_loop: bool
    yaw_sigma: float  # one-sigma of the corrected heading against the map (rad)
    position_sigma_m: float


SECOND: Final = -2  # _associate: a second detection of a ball the frame's nearer point took


def _rot(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def cast_points(
    markers_uv: ArrayLike, geometry: ViewGeometry, params: MarkerMapParams
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
    """Ball centres cast onto the ground in the heading frame, with covariances.

    Returns
    -------
    q : (K, 2) m, heading frame (x forward, y left of the point below the camera)
    cov : (K, 2, 2) m^2, from ``pixel_sigma_px`` along u and v (plus a floor)
    index : (K,) the detection each row comes from (rows that miss the plane or lie beyond
        ``max_range_m`` are left out)
    """
    uv = as_marker_uv(markers_uv)
    if len(uv) == 0:
        return np.empty((0, 2)), np.empty((0, 2, 2)), np.empty(0, dtype=np.intp)
    s = params.pixel_sigma_px
    q = ground_points(uv, geometry)
    qu = ground_points(uv + np.array([s, 0.0]), geometry)
    qv = ground_points(uv + np.array([0.0, s]), geometry)
    ok = (
        np.isfinite(q).all(axis=1)
        & np.isfinite(qu).all(axis=1)
        & np.isfinite(qv).all(axis=1)
        & (np.linalg.norm(q, axis=1) <= params.max_range_m)
    )
    idx = np.flatnonzero(ok)
    du, dv = (qu - q)[idx], (qv - q)[idx]
    cov = du[:, :, None] * du[:, None, :] + dv[:, :, None] * dv[:, None, :]
    cov = cov + np.eye(2) * params.point_floor_m**2
    return q[idx], cov, idx


def _associate(
    p: NDArray[np.float64],
    cov: NDArray[np.float64],
    balls: NDArray[np.float64],
    ball_cov: NDArray[np.float64],
    params: MarkerMapParams,
) -> NDArray[np.int64]:
    """Ball index for each cast point, greedy by distance, one point per ball: -1 for none,
    ``SECOND`` for a point within the gate of a ball only a nearer point of the frame took (one
    ball detected twice, e.g. a ball blurred in a gust split in two 4 px apart: as a new ball it
    became a copy of the ball, held-out ellipse11-yellow-gusty)."""
    out = np.full(len(p), -1, dtype=np.int64)
    if len(balls) == 0 or len(p) == 0:
        return out
    d = np.linalg.norm(p[:, None, :] - balls[None, :, :], axis=2)
    spread = np.sqrt(
        np.trace(cov, axis1=1, axis2=2)[:, None] + np.trace(ball_cov, axis1=1, axis2=2)[None, :]
    )
    gate = np.maximum(params.gate_m, params.gate_sigmas * spread)
    pairs = sorted(zip(*np.nonzero(d < gate), strict=True), key=lambda ij: d[ij[0], ij[1]])
    used: set[int] = set()
    for i, j in pairs:
        if out[i] < 0 and int(j) not in used:
            out[i] = j
            used.add(int(j))
    for i, _ in pairs:
        if out[i] < 0:
            out[i] = SECOND
    return out


def _register(
    c: NDArray[np.float64],
    yaw: float,
    q: NDArray[np.float64],
    w: NDArray[np.float64],
    targets: NDArray[np.float64],
    prior: tuple[float, float, float, float],
    params: MarkerMapParams,
) -> tuple[tuple[float, float, float, float], NDArray[np.float64]]:
    """Pose correction and cast scale (t_e, t_n, theta, s) fitting ``c + t + s R(yaw + theta) q``
    to ``targets`` with weights ``w`` (K, 2, 2), the prior its previous value (and the scale's
    ``scale_sigma`` about 1); and its covariance (4, 4)."""
    x = np.array(prior, dtype=float)
    step_info = np.diag(params.step_info())
    unit_info = 1 / params.scale_sigma**2
    prior_info = step_info + np.diag([0.0, 0.0, 0.0, unit_info])
    cov = np.linalg.inv(prior_info)
    for _ in range(3):
        r_q = q @ _rot(yaw + x[2]).T
        perp = np.c_[-r_q[:, 1], r_q[:, 0]]  # d(R q)/d theta
        res = targets - (c + x[:2] + x[3] * r_q)
        # jacobian of the prediction: [I | s perp | R q]
        jac = np.concatenate(
            [np.broadcast_to(np.eye(2), (len(q), 2, 2)), x[3] * perp[:, :, None], r_q[:, :, None]],
            axis=2,
        )
        h = np.einsum("kai,kab,kbj->ij", jac, w, jac) + prior_info
        g = np.einsum("kai,kab,kb->i", jac, w, res) - step_info @ (x - np.array(prior))
        g[3] -= unit_info * (x[3] - 1.0)
        step = np.linalg.solve(h, g)
        x = x + step
        cov = np.linalg.inv(h)
        if np.abs(step).max() < 1e-7:
            break
    return (float(x[0]), float(x[1]), float(x[2]), float(x[3])), cov


def update_map(
    m: MarkerMap,
    markers_uv: ArrayLike,
    geometry: ViewGeometry,
    *,
    position_xy: tuple[float, float],
    yaw: float,
    params: MarkerMapParams,
    trust_new: bool = False,
) -> tuple[MarkerMap, FrameFix]:
    """Add one frame's detections to the map.

    Parameters
    ----------
    m : MarkerMap
    markers_uv : (N, 2) px
        The frame's detected ball centres.
    geometry : ViewGeometry
        The frame's camera (intrinsics, height above ground, gimbal pitch, ball radius).
    position_xy : (east, north) m
        The drone's own position estimate at the frame (world, its bias included).
    yaw : rad
        The compass heading at the frame (ENU, counter-clockwise from east).
    params : MarkerMapParams
    trust_new : bool
        Confirm this frame's new balls at once (the start view, which the operator framed).

    Returns
    -------
    (MarkerMap, FrameFix)
    """
    q, cov_h, _ = cast_points(markers_uv, geometry, params)
    c = np.asarray(position_xy, dtype=float)
    frame = m.frames
    prior = m.correction
    scale = m.scale
    confirm = params.confirm_sightings
    balls, ball_cov = m.positions, m.covariances
    info_before = m.info
    rot0 = scale * _rot(yaw + prior[2])
    cov_w = rot0 @ cov_h @ rot0.T if len(q) else cov_h
    p = c + np.array(prior[:2]) + q @ rot0.T
    match = _associate(p, cov_w, balls, ball_cov, params)
    reg = np.flatnonzero(_of_matched(m.sightings, match, -1) >= confirm)
    correction, pose_cov = (
        prior,
        np.diag([params.bias_step_m**2, params.bias_step_m**2, params.bias_step_yaw**2]),
    )
    if len(reg) >= 2:
        w = np.asarray(np.linalg.inv(cov_w[reg] + ball_cov[match[reg]]), float)
        fit, pose_cov = _register(c, yaw, q[reg], w, balls[match[reg]], (*prior, scale), params)
        correction, scale = fit[:3], fit[3]
        rot = scale * _rot(yaw + correction[2])
        cov_w = rot @ cov_h @ rot.T
        p = c + np.array(correction[:2]) + q @ rot.T
        match = _associate(p, cov_w, balls, ball_cov, params)
    # the loop closes when a ball long out of view is seen again, or when the mapped ring
    # first goes all round (its two ends meet)
    unseen = frame - _of_matched(m.last_frame, match, frame)
    back = _of_matched(m.sightings, match, -1) >= confirm
    closed = bool(np.any(back & (unseen > params.closure_frames)))
    m = _add_sightings(m, p, cov_w, q, cov_h, match, frame, trust_new, params)
    m = _prune(m, frame, params)
    m, _ = _merge_close(m, params)
    if not m.ring_closed:
        gap, _ = widest_gap(*m.ring(confirm))
        if gap <= params.open_gap:
            m = replace(m, ring_closed=True)
            closed = True
    m = replace(
        m,
        frames=frame + 1,
        correction=correction,
        scale=scale,
        closures=m.closures + int(closed),
        frame_pose=np.vstack([m.frame_pose, [c[0], c[1], yaw]]),
        frame_correction=np.vstack([m.frame_correction, correction]),
        frame_scale=np.append(m.frame_scale, scale),
    )
    if closed or (frame + 1) % params.refine_every == 0:
        m, _ = _merge_close(refine_map(m, params), params)
    camera = c + np.array(m.correction[:2])
    fix = FrameFix(
        camera_xy=(float(camera[0]), float(camera[1])),
        yaw=yaw + m.correction[2],
        registered=len(reg) if len(info_before) else int(trust_new) * len(match),
        matched=tuple(int(k) for k in match),
        closed_loop=closed,
        yaw_sigma=math.sqrt(float(pose_cov[2, 2])),
        position_sigma_m=math.sqrt(float(pose_cov[0, 0] + pose_cov[1, 1])),
    )
    return m, fix


def _of_matched(
    values: NDArray[np.int64], match: NDArray[np.int64], missing: int
) -> NDArray[np.int64]:
    """``values`` of each detection's ball, ``missing`` where it matched none."""
    out = np.full(len(match), missing, dtype=np.int64)
    known = match >= 0
    out[known] = values[match[known]]
    return out


def _add_sightings(
    m: MarkerMap,
    p: NDArray[np.float64],
    cov_w: NDArray[np.float64],
    q: NDArray[np.float64],
    cov_h: NDArray[np.float64],
    match: NDArray[np.int64],
    frame: int,
    trust_new: bool,
    params: MarkerMapParams,
) -> MarkerMap:
    """Sightings into their balls; unmatched casts become new balls (candidates)."""
    info, vec = m.info.copy(), m.vec.copy()
    sightings, first, last = m.sightings.copy(), m.first_frame.copy(), m.last_frame.copy()
    w = np.linalg.inv(cov_w) if len(p) else cov_w
    ids = match.copy()
    for i, j in enumerate(match):
        if j >= 0:
            info[j] += w[i]
            vec[j] += w[i] @ p[i]
            sightings[j] += 1
            last[j] = frame
    new = np.flatnonzero(match == -1)
    if len(new):
        start = len(info)
        ids[new] = np.arange(start, start + len(new))
        info = np.concatenate([info, w[new]])
        vec = np.concatenate([vec, np.einsum("kab,kb->ka", w[new], p[new])])
        n0 = params.confirm_sightings if trust_new else 1
        sightings = np.concatenate([sightings, np.full(len(new), n0, dtype=np.int64)])
        first = np.concatenate([first, np.full(len(new), frame, dtype=np.int64)])
        last = np.concatenate([last, np.full(len(new), frame, dtype=np.int64)])
    seen = np.flatnonzero(ids >= 0)  # a ball's second detection is not a view of it
    return replace(
        m,
        info=info,
        vec=vec,
        sightings=sightings,
        first_frame=first,
        last_frame=last,
        view_frame=np.concatenate([m.view_frame, np.full(len(seen), frame, dtype=np.int64)]),
        view_ball=np.concatenate([m.view_ball, ids[seen]]),
        view_q=np.vstack([m.view_q, q[seen]]),
        view_info=(
            np.concatenate([m.view_info, np.linalg.inv(cov_h[seen])]) if len(seen) else m.view_info
        ),
    )


def _prune(m: MarkerMap, frame: int, params: MarkerMapParams) -> MarkerMap:
    """Drop candidates not seen again within ``stale_frames`` (a false blob, a glitch), and a
    ball of the start view (confirmed at once, ``trust_new``) that no later frame saw: a false
    blob in the start view stayed in the map all round, where a real ball of it is seen again
    as the view turns (balls of a loaded map, first seen before this flight, stay)."""
    once = (m.first_frame == m.last_frame) & (m.first_frame >= 0)
    unconfirmed = (m.sightings < params.confirm_sightings) | once
    stale = unconfirmed & (frame - m.last_frame > params.stale_frames)
    if not stale.any():
        return m
    keep = np.flatnonzero(~stale)
    remap = np.full(len(stale), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    views = remap[m.view_ball] >= 0
    return replace(
        m,
        info=m.info[keep],
        vec=m.vec[keep],
        sightings=m.sightings[keep],
        first_frame=m.first_frame[keep],
        last_frame=m.last_frame[keep],
        view_frame=m.view_frame[views],
        view_ball=remap[m.view_ball[views]],
        view_q=m.view_q[views],
        view_info=m.view_info[views],
    )


def _merge_close(m: MarkerMap, params: MarkerMapParams) -> tuple[MarkerMap, NDArray[np.int64]]:
    """Balls closer than ``merge_m`` made one, and each old ball's new index.

    A ball started twice (a second detection of it in one frame before ``SECOND`` caught
    those, or a sighting cast beyond its gate from a frame whose correction was off) is two
    entries; once views have pulled them together, detections of the ball alternate between
    them, and the curve through both bends sharply there (held-out ellipse11-yellow-gusty,
    from a second detection: two balls 1.4 cm apart, 308 and 220 sightings; photos up to 8 deg
    off the ring's normal beside them). The one seen more often keeps its place in the map;
    the information, sightings and views of the other are added to it.
    """
    ids = np.arange(len(m.info), dtype=np.int64)
    if len(m.info) < 2:
        return m, ids
    p = m.positions
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    d[np.tril_indices(len(p))] = math.inf
    if not d.min() < params.merge_m:
        return m, ids
    info, vec = m.info.copy(), m.vec.copy()
    sightings, first, last = m.sightings.copy(), m.first_frame.copy(), m.last_frame.copy()
    gone = np.zeros(len(p), dtype=bool)
    for i, j in sorted(zip(*np.nonzero(d < params.merge_m), strict=True), key=lambda ij: d[ij]):
        keep, drop = (i, j) if sightings[i] >= sightings[j] else (j, i)
        if gone[keep] or gone[drop]:
            continue
        info[keep] += info[drop]
        vec[keep] += vec[drop]
        sightings[keep] += sightings[drop]
        first[keep] = min(first[keep], first[drop])
        last[keep] = max(last[keep], last[drop])
        gone[drop] = True
        ids[ids == drop] = keep
    kept = np.flatnonzero(~gone)
    new_index = np.full(len(p), -1, dtype=np.int64)
    new_index[kept] = np.arange(len(kept))
    ids = new_index[ids]
    merged = replace(
        m,
        info=info[kept],
        vec=vec[kept],
        sightings=sightings[kept],
        first_frame=first[kept],
        last_frame=last[kept],
        view_ball=ids[m.view_ball],
    )
    return merged, ids

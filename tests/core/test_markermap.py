"""The marker map recovers a known ring from noisy synthetic detections, with a biased and
drifting compass and a wandering position estimate; its curve gives the true normal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.guidance.geometry import ViewGeometry
from orbitscan.core.markermap import (
    Ball,
    MarkerMapParams,
    empty_map,
    estimate_from_map,
    map_from_balls,
    ring_curve,
    update_map,
)
from orbitscan.core.markermap.update import _merge_close

K = CameraIntrinsics(fx=470, fy=470, cx=319.5, cy=239.5, width_px=640, height_px=480)
HEIGHT = 4.0
PITCH = math.radians(-34.0)
BALL_R = 0.1


def ellipse_ring(n: int, a: float, b: float, rng: np.random.Generator) -> np.ndarray:
    t = (np.arange(n) + 0.5) * 2 * math.pi / n - math.pi / 2
    return np.c_[a * np.cos(t), b * np.sin(t)] + rng.normal(0, 0.03, (n, 2))


def fly_synthetic(
    ring: np.ndarray,
    *,
    standoff: float,
    frames: int,
    compass_bias: float,
    compass_drift: float,
    rng: np.random.Generator,
    pixel_sigma: float = 0.5,
    height_drift_m: float = 0.0,
    params: MarkerMapParams | None = None,
    doubled_every: int = 0,
    false_every: int = 0,
    false_frames: tuple[int, ...] = (),
):
    """Orbit the ring's outward offset by ``standoff`` once (plus 10 %), facing the normal;
    yield (map, fix, true camera xy, true yaw, position estimate) per frame. The height the
    casts are made from runs from the truth at the start to ``height_drift_m`` above it at the
    end (a drifting altitude estimate). Every ``doubled_every``-th frame (0: none) reports its
    rightmost ball twice, 4 px apart (a blurred ball the detector split in two); every
    ``false_every``-th frame adds a false blob somewhere in the frame (a candidate never seen
    again, pruned), and so does every frame in ``false_frames``."""
    a = np.linspace(-math.pi / 2, -math.pi / 2 + 2.2 * math.pi, frames)
    # the path: the ellipse through the ring, pushed outward along its normal
    ax = np.abs(ring[:, 0]).max()
    by = np.abs(ring[:, 1]).max()
    m = empty_map()
    params = params or MarkerMapParams()
    pos_bias = np.array([0.12, -0.08])
    balls3 = np.c_[ring, np.full(len(ring), BALL_R)]
    for k, t in enumerate(a):
        on = np.array([ax * math.cos(t), by * math.sin(t)])
        normal_out = np.array([math.cos(t) / ax, math.sin(t) / by])
        normal_out /= np.linalg.norm(normal_out)
        cam = on + standoff * normal_out
        yaw = math.atan2(-normal_out[1], -normal_out[0])
        pose = world_from_camera([cam[0], cam[1], HEIGHT], yaw, PITCH)
        uv = K.project(transform_points(np.linalg.inv(pose), balls3))
        keep = K.in_image(uv)
        uv = uv[keep] + rng.normal(0, pixel_sigma, (int(keep.sum()), 2))
        if doubled_every and k % doubled_every == 0 and len(uv):
            right = uv[int(np.argmax(uv[:, 0]))]
            uv = np.vstack([uv, right + np.array([-4.0, 1.0])])
        if (false_every and k % false_every == false_every - 1) or k in false_frames:
            uv = np.vstack([uv, rng.uniform([0, 0], [K.width_px, K.height_px])])
        pos_bias = pos_bias + rng.normal(0, 0.004, 2)  # a wandering GNSS bias
        compass = yaw + compass_bias + compass_drift * k / frames + rng.normal(0, 0.002)
        position = cam + pos_bias + rng.normal(0, 0.02, 2)
        geom = ViewGeometry(
            intrinsics=K,
            height_m=HEIGHT + height_drift_m * k / frames,
            gimbal_pitch=PITCH,
            marker_radius_m=BALL_R,
        )
        m, fix = update_map(
            m,
            uv,
            geom,
            position_xy=position.tolist(),
            yaw=compass,
            params=params,
            trust_new=k == 0,
        )
        yield m, fix, cam, yaw, np.asarray(position)


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, float]:
    """src aligned onto dst by a rotation and translation; the aligned src and its angle."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    h = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    r = vt.T @ u.T
    if np.linalg.det(r) < 0:
        vt[-1] *= -1
        r = vt.T @ u.T
    return (src - cs) @ r.T + cd, math.atan2(r[1, 0], r[0, 0])


@pytest.mark.parametrize("n, a, b", [(8, 3.0, 1.8), (12, 2.5, 2.5)])
def test_map_recovers_ring_with_biased_drifting_compass(n, a, b):
    rng = np.random.default_rng(7)
    ring = ellipse_ring(n, a, b, rng)
    bias, drift = math.radians(10.0), math.radians(10.0)
    frames = list(
        fly_synthetic(
            ring, standoff=2.3, frames=240, compass_bias=bias, compass_drift=drift, rng=rng
        )
    )
    m = frames[-1][0]
    balls = m.balls(MarkerMapParams().confirm_sightings)
    assert len(balls) == n, "every ball mapped once, no false ones"
    got = np.array([[bl.x_m, bl.y_m] for bl in balls])
    # the map frame is the first frame's: its position estimate and compass bias move and turn
    # the whole map about the first camera; the truth seen that way
    c0_true, c0_est = frames[0][2], frames[0][4]
    c, s = math.cos(bias), math.sin(bias)
    expected = c0_est + (ring - c0_true) @ np.array([[c, -s], [s, c]]).T
    order = [int(np.argmin(np.linalg.norm(expected - p, axis=1))) for p in got]
    assert sorted(order) == list(range(n))
    aligned, angle = rigid_fit(got, expected[order])
    err = np.linalg.norm(aligned - expected[order], axis=1)
    assert err.max() < 0.05, f"ball errors {np.round(err, 3)} m"
    # left after that: what the map got wrong about the start's bias (the drift is removed)
    assert abs(math.degrees(angle)) < 1.0
    assert np.linalg.norm(got - expected[order], axis=1).max() < 0.15
    assert m.closures >= 1
    # the corrected heading keeps the true heading's change though the compass drifted 10 deg
    true_turn = frames[-1][3] - frames[0][3]
    map_turn = frames[-1][1].yaw - frames[0][1].yaw
    assert abs(math.degrees(map_turn - true_turn)) < 1.0


def test_map_heading_error_against_true_normal_on_a_sparse_ellipse():
    rng = np.random.default_rng(3)
    ring = ellipse_ring(8, 3.0, 1.8, rng)
    errs = []
    params = MarkerMapParams()
    for k, (m, fix, cam, yaw, _) in enumerate(
        fly_synthetic(ring, standoff=2.3, frames=300, compass_bias=0.0, compass_drift=0.0, rng=rng)
    ):
        if k < 150:
            continue
        est = estimate_from_map(m, fix, params)
        assert est, getattr(est, "reason", "")
        # the true normal: the truth curve's crossing from the true pose
        truth = ring_curve(ring, (0.0, 0.0), open_gap=params.open_gap)
        x = truth.crossing(cam, yaw)
        errs.append(math.degrees(est.heading_error - x.heading_error))
    assert np.sqrt(np.mean(np.square(errs))) < 1.0


def _distance_errors(params: MarkerMapParams, height_drift_m: float) -> np.ndarray:
    """(map's distance along the axis - true distance) over the second half of a synthetic
    round whose height estimate drifts (m)."""
    rng = np.random.default_rng(11)
    ring = ellipse_ring(10, 2.8, 2.2, rng)
    truth = ring_curve(ring, (0.0, 0.0), open_gap=params.open_gap)
    errs = []
    for k, (m, fix, cam, yaw, _) in enumerate(
        fly_synthetic(
            ring,
            standoff=2.0,
            frames=200,
            compass_bias=math.radians(3.0),
            compass_drift=0.0,
            rng=rng,
            height_drift_m=height_drift_m,
            params=params,
        )
    ):
        est = estimate_from_map(m, fix, params)
        if k >= 100 and est:
            errs.append(est.distance_m - truth.crossing(cam, yaw).distance_m)
    return np.array(errs)


def test_cast_scale_removes_a_drifting_height_bias():
    # the height estimate climbs 10 cm (2.5 % of 4 m) over the round: without the cast scale
    # every cast, and so the distance the guidance holds, grows with it
    fixed = MarkerMapParams(scale_step=1e-9, scale_sigma=1e-9)
    free = MarkerMapParams()
    before = _distance_errors(fixed, 0.10)
    after = _distance_errors(free, 0.10)
    calm = _distance_errors(free, 0.0)
    assert np.median(before) > 0.03, "the drifting height biases the distance (the test's premise)"
    assert abs(np.median(after)) < 0.3 * np.median(before)
    assert abs(np.median(after)) < 0.015
    # and the free scale costs nothing without a drift
    assert abs(np.median(calm)) < 0.01
    assert np.std(calm) < 0.02


def test_ring_curve_opens_at_a_gap_and_misses_behind():
    a = np.radians([0, 30, 60, 90, 120])
    ring = ring_curve(np.c_[2 * np.cos(a), 2 * np.sin(a)], (0, 0), open_gap=1.6)
    assert ring is not None and not ring.closed
    assert ring.crossing((0.0, -4.0), math.pi / 2) is None  # the open side: nothing mapped
    x = ring.crossing((4.0, 4.0), math.radians(-135))
    assert x is not None and abs(x.distance_m - (math.hypot(4, 4) - 2)) < 0.01
    assert ring_curve([[0, 0], [1, 0]], (0, 0), open_gap=1.0) is None


def test_loaded_map_is_confirmed_and_refuses_bad_sigma():
    m = map_from_balls([Ball(x_m=1.0, y_m=2.0, sigma_m=0.02, sightings=5)])
    assert m.balls()[0].x_m == pytest.approx(1.0) and m.balls()[0].sigma_m == pytest.approx(0.02)
    with pytest.raises(ValueError, match="sigma_m"):
        map_from_balls([Ball(x_m=0.0, y_m=0.0, sigma_m=0.0, sightings=1)])


def test_params_refuse_bad_values():
    with pytest.raises(ValueError, match="gate_m"):
        MarkerMapParams(gate_m=0.0)
    with pytest.raises(ValueError, match="open_gap"):
        MarkerMapParams(open_gap=0.5)
    with pytest.raises(ValueError, match="scale_step"):
        MarkerMapParams(scale_step=0.0)


def test_a_ball_detected_twice_is_mapped_once():
    # a ball the detector splits in two (4 px apart) on every 3rd frame, at the frame's right
    # edge where it enters the view: the second detection is neither a new ball nor a view
    rng = np.random.default_rng(5)
    ring = ellipse_ring(8, 3.0, 1.8, rng)
    params = MarkerMapParams()
    truth = ring_curve(ring, (0.0, 0.0), open_gap=params.open_gap)
    errs = []
    for k, (m, fix, cam, yaw, _) in enumerate(
        fly_synthetic(
            ring,
            standoff=2.3,
            frames=300,
            compass_bias=0.0,
            compass_drift=0.0,
            rng=rng,
            doubled_every=3,
        )
    ):
        if k >= 150:
            est = estimate_from_map(m, fix, params)
            assert est, getattr(est, "reason", "")
            errs.append(math.degrees(est.heading_error - truth.crossing(cam, yaw).heading_error))
    assert len(m.info) == 8, f"{len(m.info)} balls mapped for 8 (a copy of a ball)"
    assert np.sqrt(np.mean(np.square(errs))) < 1.0


def test_balls_mapped_twice_are_merged():
    # two entries 2 cm apart (one ball started twice) become one at their weighted mean, the
    # sightings added; a ball 0.5 m away stays
    balls = [
        Ball(x_m=1.0, y_m=0.0, sigma_m=0.01, sightings=5),
        Ball(x_m=1.02, y_m=0.0, sigma_m=0.02, sightings=5),
        Ball(x_m=1.5, y_m=0.0, sigma_m=0.01, sightings=5),
    ]
    m = map_from_balls(balls, sightings=5)
    merged, ids = _merge_close(m, MarkerMapParams())
    assert ids.tolist() == [0, 0, 1]
    got = merged.positions
    assert len(got) == 2
    assert got[0, 0] == pytest.approx(
        (1.0 / 0.01**2 + 1.02 / 0.02**2) / (1 / 0.01**2 + 1 / 0.02**2)
    )
    assert merged.sightings.tolist() == [10, 5]
    apart, ids = _merge_close(m, MarkerMapParams(merge_m=0.01))
    assert len(apart.positions) == 3 and ids.tolist() == [0, 1, 2]


def _fly_with_false_blobs(false_every: int) -> tuple[np.ndarray, list]:
    rng = np.random.default_rng(9)
    ring = ellipse_ring(10, 2.8, 2.0, rng)
    frames = list(
        fly_synthetic(
            ring,
            standoff=2.0,
            frames=240,
            compass_bias=0.0,
            compass_drift=0.0,
            rng=rng,
            doubled_every=2,
            false_every=false_every,
        )
    )
    return ring, frames


@pytest.mark.parametrize("false_every", [1, 3])
def test_false_blobs_are_pruned_while_balls_are_seen_twice(false_every):
    # candidates dropped (pruned) in frames that also see a ball twice and merge: the map's
    # indices shift under the frame's matches (a flight once failed on it with an IndexError,
    # as this did with a false blob in every frame)
    ring, frames = _fly_with_false_blobs(false_every)
    assert all(len(fix.matched) >= fix.registered for _, fix, *_ in frames)
    got = np.array(
        [[b.x_m, b.y_m] for b in frames[-1][0].balls(MarkerMapParams().confirm_sightings)]
    )
    nearest = np.linalg.norm(ring[:, None, :] - got[None, :, :], axis=2).min(axis=1)
    assert nearest.max() < 0.3, "every ball mapped (the map frame is the first frame's)"
    if false_every >= 3:
        # a false blob in one frame of three is never seen again where it was: none confirmed
        assert len(got) == 10, f"{len(got)} confirmed balls for 10"


def test_a_false_blob_of_the_start_view_leaves_the_map():
    """The start view's detections are confirmed at once (the operator framed it); a false blob
    in it, never seen again, was a confirmed ball all round (11 for 10 before)."""
    rng = np.random.default_rng(4)
    ring = ellipse_ring(10, 2.8, 2.0, rng)
    confirm = MarkerMapParams().confirm_sightings
    frames = []
    for k, frame in enumerate(
        fly_synthetic(
            ring,
            standoff=2.0,
            frames=200,
            compass_bias=0.0,
            compass_drift=0.0,
            rng=rng,
            false_frames=(0,),  # one false blob: in the start view only
        )
    ):
        frames.append(frame)
        if k == 0:
            assert len(frame[0].balls(confirm)) == len(frame[1].matched), "start view trusted"
    got = np.array([[b.x_m, b.y_m] for b in frames[-1][0].balls(confirm)])
    assert len(got) == 10, f"{len(got)} confirmed balls for 10"
    nearest = np.linalg.norm(ring[:, None, :] - got[None, :, :], axis=2).min(axis=1)
    assert nearest.max() < 0.3

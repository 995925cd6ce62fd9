"""The mission state machine stepped by hand (no vehicle, no clock)."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.frames import transform_points, world_from_camera
from orbitscan.core.mission import (
    Capture,
    Hover,
    Land,
    MissionParams,
    MissionState,
    Observation,
    SetGimbal,
    Stick,
    Velocity,
    Warn,
    initial_state,
    step,
)
from orbitscan.core.mission.paper import paper_target_alpha, paper_yaw_response
from orbitscan.core.mission.params import CameraParams, ClimbParams, PaperParams, SafetyParams
from orbitscan.core.mission.rounds import near_pair
from orbitscan.core.mission.servo import guided_speed_limit_m_s, servo_speed_m_s, shot_owed

K = CameraIntrinsics.from_sensor(
    sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61, width_px=640, height_px=480
)
PITCH = math.radians(-34)
MARKERS = np.array(
    [[2.5 * math.cos(a), 2.5 * math.sin(a), 0.1] for a in np.radians(np.arange(0, 360, 30) + 15)]
)


def obs_at(
    angle: float, *, radius: float = 4.5, dyaw: float = 0.0, t: float = 0.0, **kw
) -> Observation:
    """Drone on the orbit at polar angle ``angle`` facing the centre (plus ``dyaw``)."""
    pos = (radius * math.cos(angle), radius * math.sin(angle), 4.0)
    yaw = angle + math.pi + dyaw
    pose = world_from_camera(pos, yaw, PITCH)
    pc = transform_points(np.linalg.inv(pose), MARKERS)
    uv = K.project(pc)
    uv = uv[K.in_image(uv) & (pc[:, 2] > 0)]
    fields = dict(t_s=t, markers_uv=uv, intrinsics=K, height_m=4.0, gimbal_pitch=PITCH, yaw=yaw)
    fields.update(kw)
    return Observation(**fields)


def params(**kw) -> MissionParams:
    return MissionParams(marker_radius_m=0.1, **kw)


def paper(shots: int = 200, **kw) -> MissionParams:
    """The paper loop at ``shots`` per round, ``kw`` its PaperParams."""
    return params(controller="paper", shots_per_round=shots, paper=PaperParams(**kw))


def test_servo_baseline_then_orbit_commands():
    p = params(controller="servo")
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    assert s.phase == "orbit" and s.baseline.target_distance_m == pytest.approx(2.0, abs=0.01)
    assert s.baseline.orbit_radius_m == pytest.approx(4.5, abs=0.05)
    assert isinstance(cmds[0], Velocity) and isinstance(cmds[1], Capture) and s.images == 1
    v = cmds[0]
    speed = servo_speed_m_s(p, s.baseline.orbit_radius_m, 4.0, 2.0)
    assert v.left_m_s == pytest.approx(-speed)
    assert v.yaw_rate_rad_s == pytest.approx(speed / 4.5, rel=0.02)  # feed-forward, CCW
    # yawed clockwise by 3 deg: the yaw rate adds a counter-clockwise correction
    _s2, cmds2 = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(3), t=0.2), p)
    assert isinstance(cmds2[0], Velocity)
    assert cmds2[0].yaw_rate_rad_s > v.yaw_rate_rad_s + 0.02
    assert not any(isinstance(c, Capture) for c in cmds2)  # not due yet
    # too far: move forward
    _s3, cmds3 = step(s, obs_at(-math.pi / 2, radius=4.8, t=0.4), p)
    assert cmds3[0].forward_m_s > 0


def test_servo_first_photo_waits_until_the_camera_faces_the_markers():
    # the start pose 1 deg off the markers' normal (flown on a drifting estimate): the first
    # photo waits for the yaw loop, and is shot once the camera faces them
    p = params(controller="servo", shots_per_round=24)
    off = math.radians(1.0)
    s, cmds = step(initial_state(), obs_at(-math.pi / 2, dyaw=off), p)
    assert s.phase == "orbit" and s.images == 0
    assert isinstance(cmds[0], Velocity) and not any(isinstance(c, Capture) for c in cmds)
    s1, cmds1 = step(s, obs_at(-math.pi / 2, t=0.25), p)
    assert s1.images == 1 and any(isinstance(c, Capture) for c in cmds1)
    # never facing them: shot anyway once half a step has turned, so no photo is lost
    angle, t = -math.pi / 2, 0.0
    for _ in range(12):
        assert s.images == 0
        angle, t = angle + p.step_angle / 8, t + 0.25
        s, cmds = step(s, obs_at(angle, dyaw=off, t=t), p)
        if s.images:
            break
    assert s.images == 1 and any(isinstance(c, Capture) for c in cmds)
    assert angle + math.pi / 2 == pytest.approx(0.5 * p.step_angle)
    # the round counts from that photo: the heading turned while it waited is not lost
    assert s.level_start_heading == pytest.approx(s.heading_total)


def test_servo_first_photo_waits_on_while_the_camera_is_far_off_the_normal():
    # a tight ellipse's start faced the object 33 deg off the ring's normal: the yaw loop's
    # turn is its aim, not the orbit's progress, so half a step turned does not shoot yet
    p = params(controller="servo", shots_per_round=24)
    off = math.radians(10.0)
    s, _ = step(initial_state(), obs_at(-math.pi / 2, dyaw=off), p)
    angle, t = -math.pi / 2, 0.0
    for _ in range(4):
        angle, t = angle + p.step_angle / 4, t + 0.25
        s, cmds = step(s, obs_at(angle, dyaw=off, t=t), p)
    assert s.heading_total >= 0.5 * p.step_angle and s.images == 0
    # once within 3 deg it is shot (half a step has turned; the estimate reads the 1 deg yaw
    # offset of obs_at's pose as 1.8 deg off the markers' normal)
    for deg in (8.0, 6.0, 4.0, 2.0):
        angle, t = angle + p.step_angle / 4, t + 0.25
        s, cmds = step(s, obs_at(angle, dyaw=math.radians(deg), t=t), p)
        assert s.phase == "orbit" and s.images == 0
    angle, t = angle + p.step_angle / 4, t + 0.25
    s, cmds = step(s, obs_at(angle, dyaw=math.radians(1.0), t=t), p)
    assert s.images == 1 and any(isinstance(c, Capture) for c in cmds)
    # never within 3 deg: shot anyway once first_shot_max_turn has turned
    s = initial_state()
    angle, t = -math.pi / 2, 0.0
    while s.images == 0 and t < 60.0:
        s, cmds = step(s, obs_at(angle, dyaw=off, t=t), p)
        angle, t = angle + math.radians(2.0), t + 0.25
    assert s.images == 1
    assert s.heading_total == pytest.approx(p.servo.first_shot_max_turn, abs=math.radians(2.5))


def test_a_photo_due_at_the_rounds_end_is_owed_before_the_round_ends():
    # no overlap: the half round's last photo (180 deg) is due exactly where the round ends
    p = params(controller="servo", shots_per_round=12, round_fraction=0.5, overlap=0.0)
    deg = math.radians
    s = replace(initial_state(), phase="orbit", images=6, level_start_heading=0.0)
    after_150 = replace(s, heading_at_shot=deg(150.0))
    assert shot_owed(replace(after_150, heading_total=deg(180.4)), p)
    # at most half a step late: then the round may end without it
    assert not shot_owed(replace(after_150, heading_total=deg(195.1)), p)
    # the last photo taken: nothing owed, the round ends
    assert not shot_owed(replace(s, heading_at_shot=deg(180.0), heading_total=deg(180.4)), p)
    # with the default 10 deg overlap the next photo (210 deg) lies beyond the round's end
    p10 = params(controller="servo", shots_per_round=12, round_fraction=0.5)
    assert not shot_owed(replace(s, heading_at_shot=deg(180.0), heading_total=deg(190.5)), p10)
    assert not shot_owed(replace(after_150, heading_total=deg(180.4)), paper(12))


def test_servo_captures_on_heading_steps_and_photo_interval():
    p = params(controller="servo", shots_per_round=24)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    t, angle, shots = 0.0, -math.pi / 2, 1
    while t < 30:
        t += 0.2
        angle += p.step_angle / 12  # one step every 2.4 s
        s, cmds = step(s, obs_at(angle, t=t), p)
        shots += sum(isinstance(c, Capture) for c in cmds)
    assert shots == s.images
    assert shots == pytest.approx(1 + 30 / 2.4, abs=1)


def test_servo_times_a_shot_due_between_frames():
    # frames every 0.25 s; the heading reaches the next shot 0.1 s after a frame: the capture
    # is commanded at that frame with a 0.1 s delay instead of waiting for the next frame
    p = params(controller="servo", shots_per_round=24, control_period_s=0.25)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    v = servo_speed_m_s(p, s.baseline.orbit_radius_m, 4.0, 2.0)
    rate = v / s.baseline.orbit_radius_m  # the feed-forward yaw rate the prediction uses
    t = 2.3  # past the photo interval; the heading is 0.1 s of yaw rate short of the step
    s1 = replace(s, heading_total=p.step_angle - 0.1 * rate, yaw_prev=None)
    s1, cmds = step(s1, obs_at(-math.pi / 2, t=t), p)
    (cap,) = [c for c in cmds if isinstance(c, Capture)]
    assert cap.delay_s == pytest.approx(0.1, abs=0.01)
    assert s1.t_last_photo_s == pytest.approx(t + cap.delay_s)
    assert s1.heading_at_shot == pytest.approx(p.step_angle)  # on schedule, not where it fired
    # due later than the next frame: no capture yet
    s2 = replace(s, heading_total=p.step_angle - 0.4 * rate, yaw_prev=None)
    _, cmds2 = step(s2, obs_at(-math.pi / 2, t=t), p)
    assert not any(isinstance(c, Capture) for c in cmds2)
    # the heading is there but the camera is not ready for 0.15 s: timed to the camera
    s3 = replace(s, heading_total=p.step_angle + 0.01, yaw_prev=None)
    _, cmds3 = step(s3, obs_at(-math.pi / 2, t=s.t_last_photo_s + 1.85), p)
    (cap3,) = [c for c in cmds3 if isinstance(c, Capture)]
    assert cap3.delay_s == pytest.approx(0.15, abs=1e-6)


def fly_round(p: MissionParams, dt_s: float) -> tuple[MissionState, list, float]:
    """Step the mission around the orbit in 2 deg steps, ``dt_s`` apart, facing the centre,
    until it is done (at most 200 steps); the last state and commands, and the polar angle."""
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    angle = -math.pi / 2
    for k in range(1, 200):
        angle += math.radians(2)
        s, cmds = step(s, obs_at(angle, t=k * dt_s), p)
        if s.done:
            break
    return s, cmds, angle


def fly_paper_loop(
    p: MissionParams,
    frames: int,
    *,
    yaw_gain: float = 1.0,
    shift_turn_gain: float = 1.0,
    kicks: dict[int, float] | None = None,
) -> tuple[MissionState, list[float]]:
    """Fly the paper loop on a kinematic drone that executes its sticks, one frame per 5 s.

    A stick with roll moves the drone along the orbit by its length (its world yaw unchanged
    but for the stick's own yaw, times ``shift_turn_gain``; so does a yaw stick after it); a
    bare yaw stick turns it ``yaw_gain`` times what it commands; ``kicks`` adds a yaw error
    (rad) before the frame with that index. The last state and the yaw error at each frame.
    """
    angle, dyaw = -math.pi / 2, 0.0
    s, cmds = step(initial_state(), obs_at(angle), p)
    errors = [dyaw]
    for k in range(1, frames):
        shifted = False
        for c in cmds:
            if isinstance(c, Stick) and c.roll:
                d = c.roll * c.duration_s / 4.5
                angle, dyaw = angle + d, dyaw - d - c.yaw * c.duration_s * shift_turn_gain
                shifted = True
            elif isinstance(c, Stick) and c.yaw:
                dyaw -= c.yaw * c.duration_s * (shift_turn_gain if shifted else yaw_gain)
        dyaw += (kicks or {}).get(k, 0.0)
        s, cmds = step(s, obs_at(angle, dyaw=dyaw, t=5.0 * k), p)
        errors.append(dyaw)
    return s, errors


@pytest.mark.parametrize("controller", ["servo", "paper"])
def test_balls_crossing_the_counting_line_count_the_rounds(controller):
    # 12 balls, one round plus the 10 deg overlap in 2 deg steps, facing the centre: 12 balls
    # cross the counting line the orbit's way (one more if a ball sits in the overlap)
    p = params(controller=controller, overlap=math.radians(10))
    s, _, angle = fly_round(p, 3.0)
    assert s.done and s.marker_crossings in (12, 13)
    # flown back the other way the count goes down again
    back = replace(s, phase="orbit" if controller == "servo" else "attitude")
    for k in range(1, 46):
        angle -= math.radians(2)
        back, _ = step(back, obs_at(angle, t=600 + k * 3.0), p)
    assert back.marker_crossings == s.marker_crossings - 3  # 90 deg: three balls


def test_a_false_or_missed_ball_is_no_crossing():
    p = params(controller="servo")
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    o = obs_at(-math.pi / 2 + math.radians(2), t=0.25)
    s1, _ = step(s, o, p)
    before = s1.marker_crossings
    # a false ball just left of the axis on the near arc appears for one frame, then goes
    k_uv = np.vstack([o.markers_uv, [[K.cx - 8.0, K.height_px - 30.0]]])
    s2, _ = step(s1, replace(o, markers_uv=k_uv, t_s=0.5), p)
    s3, _ = step(s2, replace(o, t_s=0.75), p)
    assert s3.marker_crossings == before
    # the ball nearest above the counting line is missed for a frame
    above, _ = near_pair(s1.estimate)
    est = s1.estimate
    pts = est.points_in_heading  # in the order of the markers
    psi = np.arctan2(pts[:, 1], est.distance_m + 1 / est.curvature_per_m - pts[:, 0])
    missed = int(np.argmin(np.abs(psi - above)))
    assert abs(psi[missed] - above) < 1e-9
    keep = [i for i in range(len(o.markers_uv)) if i != missed]
    s4, _ = step(s1, replace(o, markers_uv=o.markers_uv[keep], t_s=0.5), p)
    s5, _ = step(s4, replace(o, t_s=0.75), p)
    assert s4.crossing.near_above > above + 0.1  # the next ball up took its place, uncounted
    assert s5.marker_crossings == before


def test_termination_after_one_round_and_overlap():
    p = params(controller="servo", overlap=math.radians(10))
    s, cmds, _ = fly_round(p, 1.0)
    assert s.done and s.land_reason == "round complete"
    assert isinstance(cmds[-1], Land)
    assert math.degrees(s.heading_total) == pytest.approx(370, abs=2.1)


def test_multi_level_climbs_and_rebaselines():
    p = params(controller="servo", levels=2, climb=ClimbParams(layer_step_m=1.0))
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    angle = -math.pi / 2
    s = replace(s, heading_total=p.round_angle)  # one round flown
    s, cmds = step(s, obs_at(angle, t=1.0, yaw=s.yaw_prev), p)
    assert s.phase == "climb" and s.level == 2 and s.rounds_done == 1
    assert isinstance(cmds[0], Stick) and cmds[0].throttle > 0
    s, cmds = step(s, replace(obs_at(angle, t=5.0), height_m=5.0), p)
    assert s.phase == "start"
    assert any(isinstance(c, SetGimbal) and c.pitch < PITCH for c in cmds)  # looks further down


def test_paper_stop_and_go():
    # Table 1's bare lateral shift (no yaw): alpha rises each shot and the correction leads it
    p = paper(shift_yaw="none")
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    # at the start pose: capture, then the lateral shift L = step x orbit radius (Table 1 roll)
    assert len(cmds) == 2 and isinstance(cmds[0], Capture) and isinstance(cmds[1], Stick)
    assert cmds[1].roll == p.paper.roll_opt and cmds[1].yaw == 0
    assert cmds[1].roll * cmds[1].duration_s == pytest.approx(p.step_angle * 4.5, rel=0.03)
    # yawed 2.5 deg clockwise: an attitude correction, counter-clockwise (DJI yaw < 0)
    s2, cmds2 = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(2.5), t=5.0), p)
    assert s2.phase == "attitude" and s2.corrections == 1
    (stick,) = cmds2
    assert stick.yaw < 0 and stick.pitch == stick.roll == 0
    # without lead it turns k_P times the yaw error (2.5 deg), whatever the view's gain
    plain = paper(paper_lead=False, shift_yaw="none")
    s_plain, _ = step(initial_state(), obs_at(-math.pi / 2), plain)
    _, (stick_plain,) = step(s_plain, obs_at(-math.pi / 2, dyaw=-math.radians(2.5), t=5.0), plain)
    turned_plain = abs(stick_plain.yaw) * stick_plain.duration_s
    assert turned_plain == pytest.approx(0.8 * math.radians(2.5), rel=0.01)
    assert 1.2 < s2.baseline.alpha_gain < 3.0  # the view exaggerates yaw errors (curved ring)
    # with lead the correction aims past zero, so the next bare shift's rise stays inside the
    # band: at k_P = 1 the drone turned by it sees alpha on the far side of zero, inside the
    # band (the aim is capped at 3/4 of alpha_min: the rise is wider than the band)
    for lead, lo, hi in ((False, -0.05, 0.05), (True, -1.0, -0.5)):
        q = paper(shift_yaw="none", paper_lead=lead, k_p=1.0)
        t0, _ = step(initial_state(), obs_at(-math.pi / 2), q)
        t1, (yaw_stick,) = step(t0, obs_at(-math.pi / 2, dyaw=-math.radians(2.5), t=5.0), q)
        dyaw = -math.radians(2.5) - yaw_stick.yaw * yaw_stick.duration_s
        t2, cmds_t2 = step(t1, obs_at(-math.pi / 2, dyaw=dyaw, t=10.0), q)
        assert lo * q.paper.alpha_min < t2.alpha < hi * q.paper.alpha_min
        assert isinstance(cmds_t2[0], Capture) and t2.corrections == 1
    # a rise far beyond any shift's (6 deg off: ~11 deg of alpha) is not learnt from
    p0 = replace(p, paper=replace(p.paper, paper_confirm=0.0))  # correct at once (no second look)
    s4, _ = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(6), t=5.0), p0)
    assert s4.corrections == 1 and math.isnan(s4.paper.shift_alpha)
    # within 2 deg: no yaw; too near by 0.3 m: move back (pitch < 0)
    s3, cmds3 = step(s, obs_at(-math.pi / 2, radius=4.2, t=10.0), p)
    assert s3.phase == "distance" and cmds3[0].pitch < 0


def test_paper_bare_shift_learns_the_rise_it_leaves():
    # Table 1's shift keeps the world yaw: each shot the drone faces one step (L / R) off the
    # centre. What that does to alpha, read at the start pose yawed by one step, is what the
    # loop learns from the shifts it flies
    p = paper(shift_yaw="none")
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    facing = step(s, obs_at(-math.pi / 2, t=5.0), p)[0].alpha
    one_step_off = step(s, obs_at(-math.pi / 2, dyaw=-p.step_angle, t=5.0), p)[0].alpha
    flown, _ = fly_paper_loop(p, 40)
    assert flown.images >= 15
    assert flown.paper.shift_alpha == pytest.approx(one_step_off - facing, rel=0.02)


@pytest.mark.parametrize("mode", ["after", "arc"])
def test_paper_shift_turns_by_the_orbit_yaw_and_learns_it(mode):
    p = paper(shift_yaw=mode)
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    assert isinstance(cmds[0], Capture)
    sticks = [c for c in cmds if isinstance(c, Stick)]
    moved = sum(c.roll * c.duration_s for c in sticks)
    turned = sum(-c.yaw * c.duration_s for c in sticks)  # counter-clockwise > 0
    assert moved == pytest.approx(p.step_angle * 4.5, rel=0.03)  # L = step x orbit radius
    assert turned == pytest.approx(p.step_angle, rel=0.03)  # L / R: facing the centre again
    if mode == "arc":
        assert len(sticks) == 1 and sticks[0].roll > 0 > sticks[0].yaw
    else:  # Table 1 primitives: the shift, then an attitude primitive at yaw_OPT
        assert [c.roll > 0 for c in sticks] == [True, False]
        assert sticks[1].yaw == -p.paper.yaw_opt and sticks[1].pitch == 0
        # along the chord to the next orbit point: half the turn inside the tangent
        assert sticks[0].pitch / sticks[0].roll == pytest.approx(math.tan(0.5 * turned))
    # the vehicle turned only half of it: alpha rises, no correction (inside the band), and
    # the next shift turns more
    nxt = obs_at(-math.pi / 2 + p.step_angle, dyaw=-0.5 * p.step_angle, t=5.0)
    s2, cmds2 = step(s, nxt, p)
    assert s2.alpha - s.paper.alpha_at_shot > 0
    assert isinstance(cmds2[0], Capture) and s2.corrections == 0
    turned2 = sum(-c.yaw * c.duration_s for c in cmds2 if isinstance(c, Stick))
    assert turned2 > 1.05 * turned
    # a vehicle that always turns half: the loop learns to command twice the orbit's yaw, and
    # the drone faces the centre again after each shift
    flown, errors = fly_paper_loop(p, 40, shift_turn_gain=0.5)
    assert flown.paper.shift_yaw_scale == pytest.approx(2.0, rel=0.05)
    assert max(abs(e) for e in errors[-10:]) < math.radians(1.0)
    with pytest.raises(ValueError, match="shift_yaw"):
        PaperParams(shift_yaw="sideways")  # type: ignore[arg-type]


def test_paper_does_not_learn_the_shift_yaw_across_a_search():
    p = paper()
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    learnt = s.paper.shift_yaw_scale
    blind = replace(obs_at(-math.pi / 2, t=5.0), markers_uv=np.empty((0, 2)))
    s, _ = step(s, blind, p)
    assert s.phase == "lost" and not s.paper.after_shift
    # found again 12 deg off after the sweep: looked at twice, then a correction, and not
    # learnt as a shift's rise
    s, cmds = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(12), t=9.0), p)
    assert cmds == [Hover()] and s.paper.confirming and s.corrections == 0
    s, cmds = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(12), t=12.0), p)
    assert s.paper.shift_yaw_scale == learnt and isinstance(cmds[0], Stick) and s.corrections == 1


def test_paper_learns_the_yaw_response_from_its_corrections():
    p = paper(paper_confirm=0.0)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    g = s.baseline.alpha_gain
    assert paper_yaw_response(s, p.paper) == pytest.approx(g)
    s1, (stick,) = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(6), t=5.0), p)
    psi = -stick.yaw * stick.duration_s  # commanded, counter-clockwise > 0
    # the vehicle turns twice what it was told: alpha moves about twice as far as predicted
    s2, _ = step(s1, obs_at(-math.pi / 2, dyaw=-math.radians(6) + 2 * psi, t=10.0), p)
    d_alpha = s1.alpha - s2.alpha
    assert d_alpha == pytest.approx(2 * g * psi, rel=0.15)  # what the pose change shows
    # one such correction moves the response up from the geometry's, part of the way (prior)
    assert 1.2 * g < paper_yaw_response(s2, p.paper) < 2.0 * g
    # kicked 6 deg off every fourth frame and corrected by a vehicle that always turns twice
    # what it is told, the loop learns twice the geometry's response
    kicks = {k: -math.radians(6.0) for k in range(1, 60, 4)}
    flown, _ = fly_paper_loop(p, 60, yaw_gain=2.0, kicks=kicks)
    assert flown.corrections >= 10
    factor = paper_yaw_response(flown, p.paper) / flown.baseline.alpha_gain
    assert factor == pytest.approx(2.0, rel=0.06)
    off = paper(learn_yaw_response=False, paper_confirm=0.0)
    t, _ = step(initial_state(), obs_at(-math.pi / 2), off)
    t1, _ = step(t, obs_at(-math.pi / 2, dyaw=-math.radians(6), t=5.0), off)
    t2, _ = step(t1, obs_at(-math.pi / 2, dyaw=-math.radians(6) + 2 * psi, t=10.0), off)
    assert paper_yaw_response(t2, off.paper) == pytest.approx(t2.baseline.alpha_gain)


def test_paper_looks_again_at_an_implausible_alpha():
    p = paper()
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    # one frame reads 10 deg off (an estimate glitch), the next the true pose: no correction
    s1, cmds1 = step(s, obs_at(-math.pi / 2, dyaw=-math.radians(6), t=5.0), p)
    assert cmds1 == [Hover()] and "confirm" in s1.decision
    s2, cmds2 = step(s1, obs_at(-math.pi / 2 + p.step_angle, t=8.0), p)
    assert s2.corrections == 0 and isinstance(cmds2[0], Capture) and not s2.paper.confirming
    # a glitch pair does not teach the yaw response: the geometry says 1 deg, alpha moved 9
    g = s.baseline.alpha_gain
    glitch = replace(
        s,
        paper=replace(
            s.paper, predicted_pending=g * math.radians(1.0), alpha_pending=math.radians(9.0)
        ),
    )
    s3, _ = step(glitch, obs_at(-math.pi / 2, t=5.0), p)
    assert paper_yaw_response(s3, p.paper) == pytest.approx(g)


def test_paper_does_not_correct_inside_an_uncertain_estimate():
    # balls found 14 px off their true places: the estimate's sigma is ~1.7 deg of heading,
    # the alpha it reads (-3.9 deg) is inside two of its sigmas: no correction on it; the same
    # with the sigma band off corrects, as the paper's 2 deg band alone would
    p = paper()
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    o = obs_at(-math.pi / 2, dyaw=-math.radians(2.0), t=5.0)
    uv = o.markers_uv + np.random.default_rng(0).normal(0.0, 14.0, o.markers_uv.shape)
    s1, cmds = step(s, replace(o, markers_uv=uv), p)
    assert abs(s1.alpha) > p.paper.alpha_min and math.degrees(s1.estimate.heading_sigma) > 1.0
    assert s1.corrections == 0 and isinstance(cmds[0], Capture)
    plain = replace(p, paper=replace(p.paper, paper_sigma_band=0.0))
    s2, cmds2 = step(s, replace(o, markers_uv=uv), plain)
    assert s2.corrections == 1 and isinstance(cmds2[0], Stick)


def test_paper_does_not_correct_inside_the_scatter_its_corrections_leave():
    # earlier corrections in gusts left 3 deg rms; this one should have taken alpha from 6 deg
    # to 0 and left it at 4 deg: the 4 deg alpha, inside 1.5 x the scatter, is photographed;
    # with the scatter band off it is corrected (the paper's 2 deg band)
    p = paper(paper_confirm=0.0)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    g = s.baseline.alpha_gain
    o = obs_at(-math.pi / 2, dyaw=-math.radians(4.0) / g, t=5.0)
    corrected = replace(
        s,
        paper=replace(
            s.paper,
            predicted_pending=math.radians(6.0),
            alpha_pending=math.radians(6.0),
            correction_scatter_sq=math.radians(3.0) ** 2,
            after_shift=False,
        ),
    )
    s1, cmds = step(corrected, o, p)
    assert math.degrees(s1.alpha) == pytest.approx(4.0, abs=0.7)
    assert s1.corrections == 0 and isinstance(cmds[0], Capture)
    # the correction should have left alpha at zero: the 4 deg it left widen the scatter (3 deg
    # rms so far) towards 4 deg, a sample among others
    assert math.radians(3.0) < math.sqrt(s1.paper.correction_scatter_sq) < abs(s1.alpha)
    # one such sample from the prior alone does not widen the band past 4 deg
    s0, cmds0 = step(
        replace(corrected, paper=replace(corrected.paper, correction_scatter_sq=float("nan"))), o, p
    )
    assert s0.corrections == 1 and isinstance(cmds0[0], Stick)
    plain = replace(p, paper=replace(p.paper, paper_scatter_band=0.0))
    s2, cmds2 = step(corrected, o, plain)
    assert s2.corrections == 1 and isinstance(cmds2[0], Stick)
    # a correction that did what was predicted leaves no scatter: the band stays alpha_min
    s3, _ = step(
        replace(
            s,
            paper=replace(
                s.paper, predicted_pending=math.radians(3.0), alpha_pending=math.radians(3.0)
            ),
        ),
        obs_at(-math.pi / 2, t=5.0),
        p,
    )
    assert (
        math.sqrt(s3.paper.correction_scatter_sq) < p.paper.alpha_min / p.paper.paper_scatter_band
    )
    # an alpha beyond paper_confirm after a correction is a glitch, not a sample, and however
    # wide the scatter the band stays within paper_confirm
    q = paper()
    t, _ = step(initial_state(), obs_at(-math.pi / 2), q)
    glitch = replace(
        t,
        paper=replace(
            t.paper, predicted_pending=math.radians(1.0), alpha_pending=math.radians(1.0)
        ),
    )
    t1, cmds_t = step(glitch, obs_at(-math.pi / 2, dyaw=-math.radians(12.0) / g, t=5.0), q)
    assert not math.isfinite(t1.paper.correction_scatter_sq) and cmds_t == [Hover()]
    wide = replace(
        t,
        paper=replace(t.paper, correction_scatter_sq=math.radians(30.0) ** 2, confirming=True),
    )
    t2, cmds2 = step(wide, obs_at(-math.pi / 2, dyaw=-math.radians(9.0) / g, t=5.0), q)
    assert t2.corrections == 1 and isinstance(cmds2[0], Stick)


def test_paper_max_corrections_per_phase():
    # a drone that never turns: six yaw corrections, then the distance phase; one that never
    # moves: six distance moves, then the photo
    p = paper(paper_confirm=0.0, paper_scatter_band=0.0)
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    off = obs_at(-math.pi / 2, dyaw=-math.radians(5.0), t=5.0)
    yaws = 0
    for k in range(p.paper.max_corrections + 1):
        s, cmds = step(s, replace(off, t_s=5.0 + k), p)
        yaws += isinstance(cmds[0], Stick) and cmds[0].yaw != 0
    assert yaws == p.paper.max_corrections and s.images == 2
    d, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    far = obs_at(-math.pi / 2, radius=5.2, t=5.0)
    moves = 0
    for k in range(p.paper.max_corrections + 1):
        d, cmds = step(d, replace(far, t_s=5.0 + k), p)
        moves += isinstance(cmds[0], Stick) and cmds[0].pitch != 0 and cmds[0].roll == 0
    assert moves == p.paper.max_corrections and d.images == 2


def test_paper_distance_band_widens_with_what_moves_leave():
    p = paper()
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    # 0.4 m too far: the distance analysis moves forward
    s1, cmds = step(s, obs_at(-math.pi / 2, radius=4.9, t=5.0), p)
    assert "distance" in s1.decision and s1.paper.distance_pending and isinstance(cmds[0], Stick)
    # every move leaves dy_T where it was (the drone drifts back): that is the scatter, which
    # grows with each until the offset is inside 1.5 x it and is photographed, before
    # max_corrections; the band never passes twice the paper's 5 % (the offset is inside it)
    seen = [s1.paper.distance_scatter_sq]
    d = s1
    for k in range(p.paper.max_corrections):
        d, cmds = step(d, obs_at(-math.pi / 2, radius=4.9, t=10.0 + k), p)
        seen.append(d.paper.distance_scatter_sq)
        if isinstance(cmds[0], Capture):
            break
    assert isinstance(cmds[0], Capture) and 1 <= d.corrections < p.paper.max_corrections
    # (the first sample is the shift's from the baseline photo, at dy_T 0, to this 0.4 m)
    assert len(seen) >= 2 and all(b > a for a, b in itertools.pairwise(seen))
    limit = p.paper.dy_min_frac * K.height_px
    assert abs(s1.y_t - s1.baseline.y_t0) < 2 * limit


def test_paper_target_alpha_inside_the_band():
    p = paper(48)
    amin = p.paper.alpha_min
    # small rise: half of it below zero, so the next shift lands at +rise/2
    assert paper_target_alpha(p.paper, 0.5 * amin) == pytest.approx(-0.25 * amin)
    # a rise wider than the band: capped inside it, so noise does not cross -alpha_min
    assert paper_target_alpha(p.paper, 3.0 * amin) == pytest.approx(-0.75 * amin)
    assert paper_target_alpha(p.paper, -1.0) == 0.0  # a falling alpha (odd): aim at zero
    assert paper_target_alpha(p.paper, float("nan")) == 0.0
    assert paper_target_alpha(PaperParams(paper_lead=False), amin) == 0.0
    with pytest.raises(ValueError, match="paper_lead_cap"):
        PaperParams(paper_lead_cap=1.5)


def test_paper_shift_held_longer_by_the_measured_lag():
    p = paper(shift_lag_s=0.12)
    _, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    shift = cmds[1]
    assert isinstance(shift, Stick) and shift.roll == p.paper.roll_opt
    planned = p.step_angle * 4.5 / p.paper.roll_opt
    assert shift.duration_s == pytest.approx(planned + 0.12, rel=0.03)
    with pytest.raises(ValueError, match="shift_lag_s"):
        PaperParams(shift_lag_s=-1.0)


def test_paper_shift_lengthened_when_shots_advance_less_than_planned():
    # every shift only advances half a step around the ring: after a few shots the mission
    # holds the stick twice as long (the bound), from its compass alone
    p = paper(learn_shift=True, shift_learn_shots=4, max_shift_scale=2.5)
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    first = cmds[1].duration_s
    durations = []
    angle = -math.pi / 2
    last = first
    for k in range(1, 14):
        angle += 0.5 * p.step_angle * last / first  # the vehicle does half of what it is told
        s, cmds = step(s, obs_at(angle, t=5.0 * k), p)
        shifts = [c for c in cmds if isinstance(c, Stick) and c.roll != 0]
        durations += [c.duration_s for c in shifts]
        last = durations[-1] if durations else last
    assert len(durations) >= 8
    assert durations[0] == pytest.approx(first, rel=1e-6)
    assert durations[-1] == pytest.approx(2.0 * first, rel=0.1)


def test_markers_lost_hover_search_then_land():
    p = params(controller="servo", safety=SafetyParams(lost_timeout_s=10.0))
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    blind = replace(obs_at(-math.pi / 2), markers_uv=np.empty((0, 2)))
    s, cmds = step(s, replace(blind, t_s=0.2), p)
    # coasting through a short dropout on the feed-forward orbit alone
    (coast,) = cmds
    assert (
        s.phase == "lost" and coast.forward_m_s == 0 and coast.left_m_s < 0 < coast.yaw_rate_rad_s
    )
    s, cmds = step(s, replace(blind, t_s=2.0), p)
    assert cmds == [Hover()] and s.lost_events == 1
    s, cmds = step(s, replace(blind, t_s=3.5), p)
    assert isinstance(cmds[0], Velocity) and cmds[0].yaw_rate_rad_s != 0  # search sweep
    found, _ = step(s, obs_at(-math.pi / 2, t=4.0), p)
    assert found.phase == "orbit" and found.lost_events == 1
    s, cmds = step(s, replace(blind, t_s=12.0), p)
    assert s.done and isinstance(cmds[-1], Land) and "lost" in s.land_reason


def test_battery_wind_and_abort():
    p = params(
        controller="servo",
        safety=SafetyParams(battery_reserve=0.25, wind_limit_m_s=8.0, wind_hold_timeout_s=5),
    )
    s, _ = step(initial_state(), obs_at(-math.pi / 2), p)
    low, cmds = step(s, obs_at(-math.pi / 2, t=1.0, battery_frac=0.2), p)
    assert low.done and "battery" in low.land_reason and isinstance(cmds[-1], Land)
    gust, _ = step(s, obs_at(-math.pi / 2, t=0.2, wind_m_s=12.0), p)
    assert gust.phase == "orbit"  # one gust is averaged away
    windy = s
    for k in range(1, 40):
        windy, cmds = step(windy, obs_at(-math.pi / 2, t=0.2 * k, wind_m_s=12.0), p)
        if windy.phase == "wind_hold":
            break
    assert windy.phase == "wind_hold" and isinstance(cmds[0], Hover) and isinstance(cmds[1], Warn)
    t_hold = windy.t_s
    calm = windy
    for k in range(1, 40):
        calm, cmds = step(calm, obs_at(-math.pi / 2, t=t_hold + 0.2 * k), p)
        if calm.phase != "wind_hold":
            break
    assert calm.phase == "orbit"
    still = windy
    for k in range(1, 40):
        still, _ = step(still, obs_at(-math.pi / 2, t=t_hold + 0.2 * k, wind_m_s=12.0), p)
    assert still.done and "wind" in still.land_reason
    aborted, cmds = step(s, obs_at(-math.pi / 2, t=1.0, abort=True), p)
    assert aborted.done and aborted.land_reason == "operator abort"
    _again, cmds = step(aborted, obs_at(-math.pi / 2, t=2.0), p)
    assert cmds == []


def test_gust_at_the_start_does_not_hold_before_the_baseline():
    # a first wind sample far above the limit used to hold the drone at the start pose while
    # the gust pushed it off; the baseline must be recorded where it was put
    p = params(controller="servo", safety=SafetyParams(wind_limit_m_s=8.0))
    s, _ = step(initial_state(), obs_at(-math.pi / 2, wind_m_s=11.0), p)
    assert s.phase == "orbit" and s.baseline.target_distance_m == pytest.approx(2.0, abs=0.01)
    s, _ = step(s, obs_at(-math.pi / 2, t=0.25, wind_m_s=6.0), p)
    assert s.phase == "orbit"  # the mean of 11 and 6 m/s over 0.25 s is not judged yet
    assert s.wind.mean_m_s == pytest.approx(6.0, abs=0.01)  # running mean over the span so far


def test_params_validate():
    with pytest.raises(ValueError, match="controller"):
        MissionParams(controller="pid")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shots_per_round"):
        MissionParams(shots_per_round=2)
    with pytest.raises(ValueError, match="battery_reserve"):
        SafetyParams(battery_reserve=1.5)


def test_a_fast_camera_orbits_no_faster_than_the_guidance_follows():
    # a 0.7 s camera at 1/10000 s plans one 7.5 deg step on a 4.5 m path per 0.72 s: 0.82 m/s,
    # and up to the 2 m/s limit on a wider local radius; the guidance's frames (4 Hz) allow 8 % of the
    # 2 m held distance per frame: 0.64 m/s
    p = params(
        controller="servo",
        control_period_s=0.25,
        camera=CameraParams(min_photo_interval_s=0.7, exposure_s=1e-4),
    )
    assert guided_speed_limit_m_s(p, 2.0) == pytest.approx(0.64)
    assert servo_speed_m_s(p, 4.5, 4.0, 2.0) > 0.8
    s, cmds = step(initial_state(), obs_at(-math.pi / 2), p)
    s, cmds = step(s, obs_at(-math.pi / 2 + 0.01, t=0.25), p)
    (v,) = [c for c in cmds if isinstance(c, Velocity)]
    assert math.hypot(v.forward_m_s, v.left_m_s) <= 0.64 + p.servo.max_correction_m_s
    assert abs(v.left_m_s) <= 0.65
    # the 2 s camera's orbit is below the limit: not slowed
    slow = params(controller="servo", control_period_s=0.25)
    assert servo_speed_m_s(slow, 4.5, 4.0, 2.0) < guided_speed_limit_m_s(slow, 2.0)

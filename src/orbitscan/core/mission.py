"""The marker-orbit mission as a pure state machine: ``step(state, observation, params)``.

One call per analysed video frame. The state machine never waits, sleeps or reads a clock: the
observation carries the time and what the vehicle reports, and the returned commands are executed
by the runner (app/fly.py) in order before the next frame is analysed.

Controllers
-----------
``"paper"`` (Mentasti & Pedersini 2019, Fig. 2): stop and go. Attitude analysis (alpha) and yaw
correction psi = k_P * alpha while |alpha| > alpha_min; distance analysis (y_T - y_T0) and a
forward/backward move k_S * dy_T while |dy_T| > 5 % of the image height; capture; the move to the
next viewpoint (the lateral shift L and the yaw the orbit turns per shot, below). All motion
through virtual-stick commands: Table 1's primitives, the shift with a small pitch along the
chord.

Choices in the paper loop (each measured in the simulator, default scene, 200 shots):

- alpha is the image slope of the tangent to the imaged trajectory at the mid-line (§3.3), and
  the 2 deg threshold is on that slope. The slope responds to a yaw by ``alpha_gain`` =
  d(alpha)/d(psi) of the view times (1 + D * kappa): yawing also slides the crossing point C
  along the curved ring. In the default scene (ring 2.5 m, camera 2 m outside it, 34 deg
  pitch) that is ~1.84, so k_P acts on ``alpha / alpha_gain`` (the yaw error alpha implies),
  as k_S is scaled by the geometry.
- The move to the next viewpoint (``shift_yaw``). Table 1's lateral shift has no yaw, so every
  shot would need a yaw of L / R (1.8 deg for 200 shots), which alpha shows as a rise of
  ``alpha_gain * L / R`` (~3.3 deg, measured 3.0-3.5): more than alpha_min, so with the bare
  shift (``"none"``) at least ~0.65 corrections per shot are needed even without noise, and
  each costs another analysis (measured 1.04 per shot, 7.43 s per loop). The paper's "move to
  the next viewpoint" is read here as a move to the next point of the orbit, facing the centre:
  the lateral shift along the chord to it (half the turn inside the tangent, so the drone does
  not drift out by L^2 / 2R per shot) and then an attitude primitive of Table 1 turning the yaw
  the orbit needs (``"after"``, the default), or both in one stick, an arc (``"arc"``). That yaw
  is ``shift_yaw_scale`` x L / R_local, R_local the radius of the camera path in the capture
  frame's estimate (an ellipse turns faster at its ends: on the constant learnt yaw of a first
  version, the 12-ball ellipse at 96 shots took 7.79 s per loop, on the local radius 6.98 s);
  the scale starts at 1 and is learnt from the alpha each shift leaves (the rise over the shift
  divided by the yaw response, an exponential mean with weight ``shift_yaw_rate``), so a shift
  that under- or over-turns is corrected from the next shot on; it is not learnt from a frame
  after a search or a climb, nor from a rise twice what a bare shift makes. No correction then
  needs to lead a rise. For the bare shift the loop aims each correction past zero instead
  (``paper_lead``): at ``-rise / 2`` (the centre of the window from which the next shift stays
  inside the band), capped at ``paper_lead_cap`` x alpha_min, the rise learnt from the frames
  before and after each shift.
- The band alpha must leave is alpha_min, widened to ``paper_sigma_band`` (2) sigmas of the
  frame's estimate where that is less certain: on a sparse ring the local fit over far balls
  leaves a large residual (sigma ~3 deg against ~0.3-0.8), those fits read alpha 5-10 deg off
  the better ones, and every correction on them overshot (8-ball ellipse, 96 shots: 11.25 s
  per loop before, 8.41 s with the band; the 200-shot circle is unchanged, 4.91-5.00 s).
- The bands widen further to ``paper_scatter_band`` (1.5) x the scatter moves leave: the
  exponential mean (weight ``scatter_rate``, from a prior of the band's own width over 1.5,
  one sample clipped at 3 x the rms so far) of the square of what each move left unexplained:
  alpha after a yaw minus the alpha the fitted response predicted, alpha after the move to the
  next viewpoint minus the rise expected of it, dy_T after a distance move (which aims it at
  zero) and dy_T's change over the move to the next viewpoint (which keeps the distance). A
  correction cannot put either closer to zero than the drone wanders between two frames;
  correcting inside that scatter chases noise at another analysis each. In calm air alpha's
  scatter is ~1 deg and the paper's 2 deg band is unchanged; in 6 m/s gusts it is ~3.5 deg
  (after latency compensation). The alpha band is at most ``paper_confirm`` (an alpha beyond
  it is no sample: a glitch, most often), dy_T's at most twice the paper's 5 %; the moves to
  the next viewpoint give a sample every shot, so a band that stopped corrections still
  follows the conditions (a first version measured only after corrections and one glitch
  locked a band wide); a new level starts them again (its pixels and gain differ).
- Latency compensation (``latency_compensation``): during the analysis the runner integrates
  the vehicle's reported velocity (``app.fly.odometry_since``: metres forward and left in the
  frame's heading frame, and the compass's yaw change) and passes it as ``Observation.motion``;
  the estimate is moved by it (``guidance.estimate_trajectory(motion=)``), so the loop corrects
  the pose the drone is in after the 3 s analysis, not the one in the frame. In 6 m/s gusts the
  drone moved ~0.2 m tangentially (std) during one analysis, ~4.5 deg of heading error in the
  estimate's terms; compensated, alpha after a shift scattered 3.7 deg instead of 5.4. The
  velocity, not the position: the simulated position estimate's bias wanders ~5 cm in 3 s, more
  than a hovering drone moves in calm air, and compensating by position differences raised the
  scatter after a shift there from 1.0 to 1.6 deg. A motion within two odometry sigmas
  (``odometry_sigma_m``, ``odometry_sigma_yaw``) is taken as none and a larger one shrunk by
  1 - (2 sigma / m)^2; a displacement faster than twice ``max_speed_m_s`` is no motion (an
  estimator reset). Compensation moves the metric estimate and the tangent alpha and y_T read
  on it (the default); with ``alpha_model="segment"`` the paper loop's alpha and y_T come from
  the frame's pixels as they are.
- An alpha beyond ``paper_confirm`` (8 deg) is analysed once more before it is corrected: far
  more than a shift or a correction leaves, it is most often the estimate of a sparse ring
  jumping (on the 8-ball ellipse at 96 shots alpha read +18 and +20 deg between readings of
  about -1, and the loop took 12.07 s per loop with 1.9 corrections per shot). A pair of frames
  around a correction whose d(alpha) disagrees with the geometry's by more than its own size
  (or 2 deg) does not enter the yaw-response fit.
- k_P = 0.8 is kept: in a Monte Carlo of the loop with the measured noise (alpha after a
  correction scatters by ~1 deg: the estimate through jittered balls, the position hold's
  wander during the 3 s analysis) it needed the same or fewer corrections than k_P = 1.
- The yaw the attitude primitive turns alpha by is measured, not assumed
  (``learn_yaw_response``): after each correction the next frame gives d(alpha) for the
  commanded psi, and the loop fits d(alpha) = f * u, u = psi times the view's geometric gain
  at the correction (least squares through the origin, f = 1 as a prior worth three 2 deg
  corrections), and divides by f times the gain of the frame it corrects: the gain follows the
  local curvature (1 + D kappa), which on an ellipse's ends is up to ~1.4 x its sides'. In the
  simulator alpha moved 1.82 deg per commanded degree (least squares over 175 corrections,
  measured on the bare-shift loop), the geometric 1.84. (Before
  the simulated autopilot tracked its yaw reference through the rotor lag it overshot each
  stop by ~0.5 deg and reported settled at that peak, and alpha moved 2.4-2.8 deg per degree.)
- yaw_OPT = 10 deg/s, not 20 (Table 1's values are tuned per drone): chosen when the simulated
  autopilot ramped its yaw-rate setpoint at 500 deg/s^2 and under-executed sticks shorter than
  yaw_OPT / 500 s. Its yaw-rate reference is now a first-order lag of the stick, which turns a
  short stick by its whole angle; 10 deg/s is kept (not re-measured).
- Result (latency 3 s, 200-shot spacing, the whole round, wind 1 m/s, seed 0; the numbers are
  benchmarks/mission.py's). With Table 1's bare shift: 7.43 s per loop, 1.04 corrections per
  shot (183 for 176 images), and the battery reached the 20 % reserve at 339 of the 370 deg.
  With the orbit's yaw in the move (``"after"``) and the local gain and sigma band below: 5.00 s
  per loop, 0.21 corrections per shot (41 for 191 images), the round done and landed at 41 %
  battery (``"arc"``, an earlier version: 4.60 s); with latency compensation and the scatter
  bands, 4.86 s per loop, 35 corrections for 191 images, 42 % battery. The corrections left come
  from the position hold's wander (alpha after a shift scatters by ~1.5 deg, the true heading
  by ~1 deg: the simulated GNSS-like position bias drifts ~7 cm during a loop, 0.9 deg at
  4.5 m); each costs another 3 s analysis.
- Gusts (``benchmarks/mission.py --l9``, 96 shots, 3 s analysis): in 6 m/s gusts (std 2.1
  m/s) each stick waits longer for the drone to settle (a shot's shift and turn take ~4.3 s
  against ~2.5 s in calm air), so even a loop without corrections takes ~7.3 s, beyond the
  paper's ~6 s. Without latency compensation and scatter bands the battery ran out before the
  round ended on all three gusty scenes (14.8-19.0 s per loop, 104-146 corrections); with them
  the rounds are done at 10.2-11.1 s per loop with 47-70 corrections, landing with 25-29 %
  battery against the 20 % reserve (the 8-ball ellipse took 116 images for its 96 planned
  shots: each shift advances less in gusts). That margin is thin: a stop-and-go loop with a 3 s
  analysis is no tool for 6 m/s gusts; the servo flies the same scenes at 1.13-1.15 x the
  camera floor.
- The shift is held ``shift_lag_s`` longer than L / roll_OPT; the runner measures that lag on
  the vehicle before the loop (app/fly.py ``_measure_shift_lag``, clamped at >= 0). Since the
  simulated brake holds where the drone stops (it used to hold a point it passed while braking
  and pull back 1-2 cm, and shots advanced only 82-91 % of the plan) a 0.3 m/s shift goes a
  little further than L (the velocity loop's overshoot): the probe measures a lag <= 0, and the
  shots advance 1.94 deg for the planned 1.8 (108 %). ``learn_shift`` lengthens the shift from
  the compass, but at one correction per shot it lengthens the loop as well.

``"servo"``: continuous closed loop at the video frame rate on the metric estimate of
:func:`orbitscan.core.guidance.estimate_trajectory`: lateral speed for the shot spacing at the
camera's photo interval on the local radius (bounded by motion blur), feed-forward yaw rate from
the estimated orbit curvature plus proportional heading correction, proportional forward
correction of the distance; photos are taken while moving, each timed to the moment its heading
step and the camera's interval are both reached when that falls before the next frame
(``Capture.delay_s``): waiting for the first frame after it made every shot up to a frame period
late (2.25 s per photo for a 2 s camera at 4 Hz, 1.15 x the camera floor; timed, 2.11 s).

Both terminate when the accumulated heading change reaches one round plus an overlap, optionally
climb to further levels, and land. The balls crossing a line 30 deg right of the nearest
trajectory point are counted as well (``marker_crossings``; the runner divides by the scene's ball
count), a round count from the markers alone that checks the compass's. Safety: markers lost ->
hover, yaw search sweep, land on timeout; battery below the reserve -> land; wind above the limit -> hold and warn, land if it
persists; operator abort -> land.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.camera import CameraIntrinsics
from orbitscan.core.guidance import (
    AlphaEstimate,
    EstimationFailure,
    GuidanceParams,
    TrajectoryEstimate,
    ViewGeometry,
    YtEstimate,
    alpha_gain,
    distance_gain_m_per_px,
    estimate_alpha,
    estimate_trajectory,
    estimate_yt,
    tangent_alpha,
    tangent_yt,
)
from orbitscan.core.photogrammetry import max_speed_for_blur

__all__ = [
    "Capture",
    "Command",
    "Hover",
    "Land",
    "MissionParams",
    "MissionState",
    "Observation",
    "SetGimbal",
    "Stick",
    "Velocity",
    "Warn",
    "initial_state",
    "near_pair",
    "paper_target_alpha",
    "paper_yaw_response",
    "servo_speed_m_s",
    "step",
]

Controller = Literal["paper", "servo"]
Phase = Literal[
    "start", "orbit", "attitude", "distance", "lost", "wind_hold", "climb", "landing", "done"
]


# --- commands -------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class Stick:
    """Virtual-stick primitive (DJI sign): m/s forward, m/s right, rad/s clockwise, m/s up."""

    pitch: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.0
    duration_s: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Velocity:
    """Continuous body setpoint, FLU (m/s) and counter-clockwise yaw rate (rad/s)."""

    forward_m_s: float = 0.0
    left_m_s: float = 0.0
    up_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class Hover:
    """Stop and hold position."""


@dataclass(frozen=True, kw_only=True, slots=True)
class Capture:
    """Take a full-resolution still ``delay_s`` from now (the vehicle flies on meanwhile)."""

    delay_s: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class SetGimbal:
    pitch: float


@dataclass(frozen=True, kw_only=True, slots=True)
class Land:
    reason: str = ""


@dataclass(frozen=True, kw_only=True, slots=True)
class Warn:
    message: str


Command = Stick | Velocity | Hover | Capture | SetGimbal | Land | Warn


# --- parameters -----------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class MissionParams:
    """Everything the mission needs to know, SI units and radians."""

    controller: Controller = "servo"
    shots_per_round: int = 48  # demo default; the paper took ~200
    lateral_step_m: float | None = None  # paper's L; None = angular step x estimated orbit radius
    overlap: float = math.radians(10.0)  # heading beyond one round before landing
    round_fraction: float = 1.0  # < 1 flies part of a round (tests, partial captures)
    levels: int = 1
    layer_step_m: float | None = None  # None: from the still's vertical footprint and overlap
    vertical_overlap: float = 0.6
    marker_radius_m: float = 0.0
    # the paper's constants (§3.3-3.5, Table 1)
    alpha_min: float = math.radians(2.0)  # paper §3.3
    k_p: float = 0.8  # paper §3.3
    alpha_model: Literal["tangent", "segment"] = "tangent"  # see guidance.tangent_alpha
    # the move to the next viewpoint turns by the yaw the orbit needs per shot (L / R, then
    # learnt from the alpha rise each shift leaves): "after" a Table 1 attitude primitive
    # after the lateral shift, "arc" both in one stick, "none" Table 1's bare lateral shift
    shift_yaw: Literal["none", "after", "arc"] = "after"
    shift_yaw_rate: float = 0.2  # weight of one shift's measurement in the learnt yaw
    paper_lead: bool = True  # aim corrections past zero by half a shift's alpha rise
    paper_lead_cap: float = 0.75  # ... but at most this fraction of alpha_min
    # learn d(alpha)/d(commanded yaw) from the corrections (least squares through the origin,
    # the geometric alpha_gain as prior worth this many rad^2 of commanded yaw)
    learn_yaw_response: bool = True
    yaw_prior_weight: float = 3.0 * math.radians(2.0) ** 2
    scale_k_p: bool = True  # divide k_P by the view's alpha gain, as k_S is scaled (see step)
    dy_min_frac: float = 0.05  # paper §3.4: 5 % of the image height
    k_s_m_per_px: float | None = None  # paper ~0.02 at its geometry; None = from the geometry
    yaw_opt: float = math.radians(10.0)  # Table 1 yaw_OPT (rad/s), tuned: see the module doc
    pitch_opt: float = 0.3  # Table 1 pitch_OPT (m/s)
    roll_opt: float = 0.3  # Table 1 roll_OPT (m/s)
    # the vehicle's response: a stick of roll_opt for T seconds moves it roll_opt * (T - lag);
    # the shift is held that much longer so it achieves L (measured by the runner, 0 = ideal)
    shift_lag_s: float = 0.0
    # learn a shift duration factor from the compass (off: in the simulator the longer shifts
    # needed more yaw corrections and the loop got slower, 7.2 -> 10.3 s per image)
    learn_shift: bool = False
    shift_learn_shots: int = 5  # shifts before their achieved heading step is trusted
    max_shift_scale: float = 2.0
    max_corrections: int = 6  # per shot and phase, then accept and go on
    # estimate the pose at the decision, not at the frame: the markers moved by the vehicle's
    # odometry over the analysis time (Observation.motion; see the module doc)
    latency_compensation: bool = True
    # the noise of that odometry (the runner integrates the reported velocity, 2 cm/s noise
    # per reading in the simulator: ~1.1 cm over 3 s at 10 Hz; the compass 0.1 deg per
    # reading); a motion within two of these is taken as none and a larger one shrunk by
    # 1 - (2 sigma / m)^2: in calm air the drone moves about as little as that noise
    odometry_sigma_m: float = 0.015
    odometry_sigma_yaw: float = math.radians(0.15)
    # an alpha beyond this is analysed once more before it is corrected (0 = never)
    paper_confirm: float = math.radians(8.0)
    paper_sigma_band: float = 2.0  # alpha is corrected beyond this many of its sigmas too
    # ... and beyond this many times the scatter moves leave (0 = off): a yaw cannot put
    # alpha closer to zero than the drone wanders between a frame and the next
    paper_scatter_band: float = 1.5
    scatter_rate: float = 0.2  # weight of one sample in that scatter's exponential mean
    # camera
    min_photo_interval_s: float = 2.0  # Phantom 4 12 MP stills
    exposure_s: float = 1.0 / 500.0
    still_fx_px: float = 2340.0  # focal length of the stills in pixels (for the blur bound)
    blur_max_px: float = 0.5
    # servo loop
    control_period_s: float = 0.2  # time between analysed frames (video period + latency)
    # the part of it the runner waits before the next frame is taken; a servo shot due within
    # it is timed (Capture.delay_s); None = all of control_period_s (no analysis latency)
    video_period_s: float | None = None
    interval_margin: float = 0.03  # plan shots this much slower than the camera's floor
    loop_gain: float = 0.25  # fraction of an error removed per control period
    min_time_constant_s: float = 0.8  # no loop faster than the vehicle's velocity response
    max_speed_m_s: float = 2.0
    max_yaw_rate: float = math.radians(30.0)
    height_time_constant_s: float = 2.0
    climb_speed_m_s: float = 0.5
    # safety
    allow_chord: bool = False  # servo: steer on two-marker chords too
    gate_m: float = 0.2  # servo: largest plausible jump of the distance estimate per frame
    gate_rate_m_s: float = 0.3  # ... growing with the time since the last good estimate
    gate: float = math.radians(5.0)  # same for the heading error
    gate_rate: float = math.radians(10.0)
    gate_horizon_s: float = 2.0  # the gate stops widening after this long
    max_correction_m_s: float = 0.6  # forward speed for distance corrections
    max_correction_rate: float = math.radians(15.0)  # yaw rate beyond the feed-forward
    coast_s: float = 1.5  # servo: fly the feed-forward orbit through dropouts this short
    lost_hover_s: float = 1.0
    search_rate: float = math.radians(15.0)
    search_amplitude: float = math.radians(35.0)
    lost_timeout_s: float = 25.0
    battery_reserve: float = 0.2
    wind_limit_m_s: float = 10.0  # mean wind; the Phantom 4 is rated for 10 m/s
    wind_average_s: float = 5.0  # time constant of the wind mean
    wind_hold_timeout_s: float = 30.0
    guidance: GuidanceParams = field(default_factory=GuidanceParams)

    def __post_init__(self) -> None:
        if self.controller not in ("paper", "servo"):
            raise ValueError(f"controller must be 'paper' or 'servo', got {self.controller!r}")
        if not 4 <= self.shots_per_round <= 2000:
            raise ValueError(f"shots_per_round must be in 4..2000, got {self.shots_per_round}")
        if self.lateral_step_m is not None and not self.lateral_step_m > 0:
            raise ValueError(f"lateral_step_m must be > 0 m, got {self.lateral_step_m}")
        if not 0 <= self.overlap <= math.pi:
            raise ValueError(f"overlap must be in [0, pi] rad, got {self.overlap}")
        if not 0 < self.round_fraction <= 1:
            raise ValueError(f"round_fraction must be in (0, 1], got {self.round_fraction}")
        if not 1 <= self.levels <= 10:
            raise ValueError(f"levels must be in 1..10, got {self.levels}")
        if self.layer_step_m is not None and not self.layer_step_m > 0:
            raise ValueError(f"layer_step_m must be > 0 m, got {self.layer_step_m}")
        if not 0 < self.scatter_rate <= 1:
            raise ValueError(f"scatter_rate must be in (0, 1], got {self.scatter_rate}")
        if not 0 <= self.vertical_overlap < 1:
            raise ValueError(f"vertical_overlap must be in [0, 1), got {self.vertical_overlap}")
        for name in (
            "alpha_min",
            "dy_min_frac",
            "min_photo_interval_s",
            "interval_margin",
            "paper_confirm",
            "paper_sigma_band",
            "paper_scatter_band",
            "odometry_sigma_m",
            "odometry_sigma_yaw",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in (
            "k_p",
            "yaw_opt",
            "pitch_opt",
            "roll_opt",
            "exposure_s",
            "still_fx_px",
            "blur_max_px",
            "control_period_s",
            "min_time_constant_s",
            "max_speed_m_s",
            "max_yaw_rate",
            "height_time_constant_s",
            "climb_speed_m_s",
            "search_rate",
            "lost_timeout_s",
            "wind_limit_m_s",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.shift_yaw not in ("none", "after", "arc"):
            raise ValueError(f"shift_yaw must be 'none', 'after' or 'arc', got {self.shift_yaw!r}")
        if not 0 < self.shift_yaw_rate <= 1:
            raise ValueError(f"shift_yaw_rate must be in (0, 1], got {self.shift_yaw_rate}")
        if self.alpha_model not in ("tangent", "segment"):
            raise ValueError(
                f"alpha_model must be 'tangent' or 'segment', got {self.alpha_model!r}"
            )
        if not 0 < self.loop_gain <= 1:
            raise ValueError(f"loop_gain must be in (0, 1], got {self.loop_gain}")
        if not 0 <= self.battery_reserve < 1:
            raise ValueError(f"battery_reserve must be in [0, 1), got {self.battery_reserve}")
        if not self.yaw_prior_weight > 0:
            raise ValueError(f"yaw_prior_weight must be > 0 rad^2, got {self.yaw_prior_weight}")
        if not 0 <= self.paper_lead_cap <= 1:
            raise ValueError(f"paper_lead_cap must be in [0, 1], got {self.paper_lead_cap}")
        if not self.shift_learn_shots >= 1 or not self.max_shift_scale >= 1:
            raise ValueError("shift_learn_shots must be >= 1 and max_shift_scale >= 1")
        if not 0 <= self.shift_lag_s < 30:
            raise ValueError(f"shift_lag_s must be in [0, 30) s, got {self.shift_lag_s}")
        if self.k_s_m_per_px is not None and not self.k_s_m_per_px > 0:
            raise ValueError(f"k_s_m_per_px must be > 0, got {self.k_s_m_per_px}")

    @property
    def step_angle(self) -> float:
        """Heading change between shots (rad)."""
        return 2.0 * math.pi / self.shots_per_round

    @property
    def round_angle(self) -> float:
        """Heading change per level before the mission moves on (rad)."""
        return 2.0 * math.pi * self.round_fraction + self.overlap


# --- observation and state ------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, slots=True)
class Observation:
    """What the runner knows at one analysed frame (vehicle clock ``t_s``)."""

    t_s: float
    markers_uv: NDArray[np.float64]
    intrinsics: CameraIntrinsics
    height_m: float
    gimbal_pitch: float
    yaw: float
    battery_frac: float = 1.0
    wind_m_s: float = 0.0
    abort: bool = False
    # how the vehicle moved between the frame and t_s by its own odometry (metres forward and
    # left in the frame's heading frame, yaw rad counter-clockwise); None = unknown or nil
    motion: tuple[float, float, float] | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionState:
    """Everything the mission remembers between frames."""

    phase: Phase = "start"
    resume_phase: Phase = "start"
    t_s: float = 0.0
    yaw_prev: float | None = None
    heading_total: float = 0.0  # unwrapped counter-clockwise heading change since the start
    level: int = 1
    level_start_heading: float = 0.0
    level_height_m: float = float("nan")
    heading_at_shot: float = 0.0
    t_last_photo_s: float = -math.inf
    images: int = 0
    rounds_done: int = 0
    corrections: int = 0
    phase_corrections: int = 0
    target_distance_m: float = float("nan")
    orbit_radius_m: float = float("nan")  # camera path radius of curvature at the start
    y_t0: float = float("nan")
    k_s_m_per_px: float = float("nan")
    alpha_gain: float = 1.0  # image slope per radian of yaw error at the start geometry
    # the attitude primitive's measured response, as a factor on the local geometry's: the fit
    # sum(u * d alpha) / sum(u^2) of the alpha change d alpha on the change u the geometry
    # predicted for the commanded yaw, with a prior of 1
    yaw_fit_num: float = float("nan")
    yaw_fit_den: float = float("nan")
    predicted_pending: float = float("nan")  # u of the correction commanded now (rad)
    alpha_pending: float = float("nan")  # alpha before it
    predicted_prev: float = float("nan")  # ... at the previous step
    alpha_prev: float = float("nan")
    after_shift: bool = False
    confirming: bool = False  # the paper loop is looking again at an implausible alpha
    alpha_at_shot: float = float("nan")
    dy_at_shot: float = float("nan")  # dy_T - dy_T0 at the last photo (px)
    # mean square of what moves leave unexplained: alpha after a correction minus the alpha
    # the fitted response predicted, and after a move to the next viewpoint minus the rise
    # expected of it (rad^2; exponential mean from a prior, NaN until the first sample)
    correction_scatter_sq: float = float("nan")
    # the same for dy_T after a distance move and over a move to the next viewpoint (px^2)
    distance_scatter_sq: float = float("nan")
    distance_pending: bool = False  # a distance move is commanded now
    distance_prev: bool = False  # ... was commanded at the previous step
    shift_alpha: float = float("nan")  # mean rise of alpha over one lateral shift
    # the move to the next viewpoint turns shift_yaw_scale x L / R_local (CCW), R_local the
    # camera path's radius in that frame's estimate; the scale is learnt
    shift_yaw_scale: float = 1.0
    shift_yaw_base: float = float("nan")  # L / R_local of the last shift (rad)
    shift_yaw_used: float = 0.0  # yaw the last shift turned (rad)
    baseline_depression: float = float("nan")  # angle below horizontal of the ray to P_T
    baseline_phi: float = float("nan")  # that ray below the optical axis
    climb_target_m: float = float("nan")
    lost_since_s: float | None = None
    lost_events: int = 0
    lost_counted: bool = False
    last_good_t_s: float | None = None
    last_distance_m: float = float("nan")
    last_heading_error: float = float("nan")
    search_origin_yaw: float = 0.0
    search_dir: float = 1.0
    search_steps: int = 0
    last_good_yaw: float | None = None
    wind_since_s: float | None = None
    wind_t0_s: float | None = None  # first wind sample
    # paper shifts: how far the compass heading went per commanded shift on this level
    level_first_heading: float = float("nan")  # heading at the level's first photo
    level_shift_sum: float = 0.0  # commanded shifts since then, in shot steps
    shift_scale: float = 1.0  # stick duration factor that makes a shift advance one step
    wind_mean_m_s: float = float("nan")
    # balls that crossed the counting line (near_pair; the orbit's way counts +1), counted
    # from the markers alone: a round count that does not trust the compass
    marker_crossings: int = 0
    near_above: float = float("nan")  # angle of the nearest ball above the counting line
    near_below: float = float("nan")  # ... and below it, in the previous estimate (rad)
    land_reason: str = ""
    # what the last step saw and decided (for the flight log)
    decision: str = ""
    estimate: object = None
    alpha: float = float("nan")
    y_t: float = float("nan")

    @property
    def done(self) -> bool:
        return self.phase in ("landing", "done")


def initial_state() -> MissionState:
    return MissionState()


def _geometry(obs: Observation, params: MissionParams) -> ViewGeometry | EstimationFailure:
    try:
        return ViewGeometry(
            intrinsics=obs.intrinsics,
            height_m=obs.height_m,
            gimbal_pitch=obs.gimbal_pitch,
            marker_radius_m=params.marker_radius_m,
        )
    except ValueError as exc:
        return EstimationFailure(reason=f"camera geometry unusable: {exc}")


def _odometry(obs: Observation, params: MissionParams) -> tuple[float, float, float] | None:
    """The motion to move this frame's estimate by: the vehicle's odometry, each part (the
    displacement, the yaw) of size m shrunk by max(0, 1 - (2 sigma / m)^2) against its noise
    sigma (None: no compensation)."""
    if not params.latency_compensation or obs.motion is None:
        return None
    dx, dy, dyaw = obs.motion

    def shrink(m2: float, sigma: float) -> float:
        return max(0.0, 1.0 - 4.0 * sigma**2 / m2) if m2 > 0 else 0.0

    k = shrink(dx * dx + dy * dy, params.odometry_sigma_m)
    ky = shrink(dyaw * dyaw, params.odometry_sigma_yaw)
    return (k * dx, k * dy, ky * dyaw)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _clip(x: float, lim: float) -> float:
    return max(-lim, min(lim, x))


def step(
    state: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    """Advance the mission by one analysed frame.

    Parameters
    ----------
    state : MissionState
        From :func:`initial_state` or the previous call.
    obs : Observation
        The frame's marker centres (pixels, in ``obs.intrinsics``) and the vehicle's report.
    params : MissionParams

    Returns
    -------
    (MissionState, list of Command)
        Commands to execute in order before the next frame. ``state.decision`` says why.
    """
    if state.phase in ("landing", "done"):
        return replace(state, t_s=obs.t_s, decision="landed"), []
    # heading bookkeeping from the compass
    heading_total = state.heading_total
    if state.yaw_prev is not None:
        heading_total += _wrap(obs.yaw - state.yaw_prev)
    s = replace(
        state,
        t_s=obs.t_s,
        yaw_prev=obs.yaw,
        heading_total=heading_total,
        estimate=None,
        predicted_prev=state.predicted_pending,
        alpha_prev=state.alpha_pending,
        predicted_pending=float("nan"),
        alpha_pending=float("nan"),
        distance_prev=state.distance_pending,
        distance_pending=False,
    )

    if obs.abort:
        return _land(s, "operator abort")
    if obs.battery_frac < params.battery_reserve:
        return _land(
            s, f"battery {obs.battery_frac:.0%} below the reserve {params.battery_reserve:.0%}"
        )
    # judge the wind on its mean over a few seconds: gusts alone do not stop the mission. The
    # mean is a running average over the samples so far until it spans wind_average_s, then an
    # exponential one; it is judged only once it spans that window (one gust at the first frame
    # once held the drone at the start until it drifted, and the orbit was baselined there)
    wind_t0 = obs.t_s if s.wind_t0_s is None else s.wind_t0_s
    span = obs.t_s - wind_t0
    dt_w = max(0.0, obs.t_s - state.t_s) if state.yaw_prev is not None else 0.0
    a = min(1.0, dt_w / max(min(span, params.wind_average_s), 1e-9)) if span > 0 else 1.0
    wind = (
        obs.wind_m_s
        if not math.isfinite(s.wind_mean_m_s)
        else s.wind_mean_m_s + a * (obs.wind_m_s - s.wind_mean_m_s)
    )
    s = replace(s, wind_mean_m_s=wind, wind_t0_s=wind_t0)
    # the start phase records the baseline where the drone was put: never hold before it
    judged = span >= params.wind_average_s and s.phase != "start"
    if judged and wind > params.wind_limit_m_s:
        since = s.wind_since_s if s.wind_since_s is not None else obs.t_s
        if obs.t_s - since > params.wind_hold_timeout_s:
            return _land(s, f"wind {wind:.1f} m/s above the limit for too long")
        resume = s.resume_phase if s.phase in ("wind_hold", "lost") else s.phase
        s = replace(s, phase="wind_hold", resume_phase=resume, wind_since_s=since)
        msg = f"wind {wind:.1f} m/s > limit {params.wind_limit_m_s:.1f} m/s: holding"
        return replace(s, decision="hold: wind"), [Hover(), Warn(message=msg)]
    if s.phase == "wind_hold":
        s = replace(s, phase=s.resume_phase, wind_since_s=None)

    if s.phase == "climb":
        return _climb(s, obs, params)

    geom = _geometry(obs, params)
    if isinstance(geom, EstimationFailure):
        return _lost(s, obs, params, geom.reason)
    target = s.target_distance_m if math.isfinite(s.target_distance_m) else None
    est = estimate_trajectory(
        obs.markers_uv,
        geom,
        target_distance_m=target,
        params=params.guidance,
        motion=_odometry(obs, params),
    )
    alpha = estimate_alpha(obs.markers_uv, obs.intrinsics)
    yt = estimate_yt(obs.markers_uv, obs.intrinsics)
    alpha_value = alpha.alpha if isinstance(alpha, AlphaEstimate) else float("nan")
    yt_value = yt.y_t if isinstance(yt, YtEstimate) else float("nan")
    if (
        params.alpha_model == "tangent"
        and isinstance(est, TrajectoryEstimate)
        and est.model == "circle"
    ):
        # the paper's definitions (§3.3-3.4) on the smooth imaged trajectory through all
        # visible markers, not on whichever two balls the detector found nearest the mid-line
        alpha_value = tangent_alpha(est, geom)
        yt_value = tangent_yt(est, geom)
        alpha = AlphaEstimate(alpha=alpha_value, left_uv=(0.0, 0.0), right_uv=(0.0, 0.0))
        yt = YtEstimate(y_t=yt_value, left_uv=(0.0, 0.0), right_uv=(0.0, 0.0))
    s = replace(s, estimate=est, alpha=alpha_value, y_t=yt_value)
    metric = params.controller == "servo" or s.phase == "start"
    usable = bool(est) if metric else bool(alpha and yt)
    if not usable:
        reason = est.reason if isinstance(est, EstimationFailure) else "no near segment"
        if not alpha:
            reason = getattr(alpha, "reason", reason)
        return _lost(s, obs, params, reason)
    if isinstance(est, TrajectoryEstimate) and est.model == "chord" and not params.allow_chord:
        # two balls give a chord whose slope is off by up to half the angle between them, and
        # a missed ball in between makes it a chord to a far one: wait for three
        return _lost(s, obs, params, "only two markers (chord)")
    if (
        isinstance(est, TrajectoryEstimate)
        and params.controller == "servo"
        and s.phase in ("orbit", "lost")
        and s.last_good_t_s is not None
    ):
        # an estimate that jumps further than the drone can have moved is a detection glitch:
        # coast through it (the gate widens with the time since the last good estimate)
        dt = min(max(0.0, obs.t_s - s.last_good_t_s), params.gate_horizon_s)
        jump_m = abs(est.distance_m - s.last_distance_m)
        jump = abs(_wrap(est.heading_error - s.last_heading_error))
        gate_m = params.gate_m + params.gate_rate_m_s * dt + 2.0 * est.distance_sigma_m
        gate = params.gate + params.gate_rate * dt + 2.0 * est.heading_sigma
        if jump_m > gate_m or jump > gate:
            why = f"estimate jumped {jump_m:.2f} m / {math.degrees(jump):.1f} deg"
            return _lost(replace(s, estimate=est), obs, params, why)
    if isinstance(est, TrajectoryEstimate):
        s = replace(
            s,
            last_good_t_s=obs.t_s,
            last_good_yaw=obs.yaw,
            last_distance_m=est.distance_m,
            last_heading_error=est.heading_error,
        )
    if s.phase == "lost":
        s = replace(s, phase=s.resume_phase, lost_since_s=None)
    if isinstance(est, TrajectoryEstimate):
        s = _count_crossings(s, est)

    if s.phase == "start":
        assert isinstance(est, TrajectoryEstimate)
        return _baseline(s, obs, params, est, geom, s.y_t)

    # termination: one round (plus overlap) of heading on this level
    if s.heading_total - s.level_start_heading >= params.round_angle:
        s = replace(s, rounds_done=s.rounds_done + 1)
        if s.level < params.levels:
            return _start_climb(s, obs, params)
        return _land(s, "round complete")

    if params.controller == "servo":
        assert isinstance(est, TrajectoryEstimate)
        return _servo(s, obs, params, est)
    return _paper(s, obs, params, geom)


COUNT_LINE = math.radians(-30.0)  # where balls are counted: 30 deg right of the nearest point


def near_pair(est: TrajectoryEstimate) -> tuple[float, float]:
    """Angles (rad, around the trajectory's local centre, counter-clockwise) of the balls
    nearest the counting line on either side of it: the smallest above, the largest below.

    The angle of a ball is 0 at the trajectory point nearest the camera, negative to its right.
    The counting line is ``COUNT_LINE`` (30 deg to the right), not the camera axis: the ball on
    the axis is often at or below the image's bottom edge, and one not seen on both sides of the
    line is not counted. Balls beyond 120 deg (the far arc) are ignored. NaN where none is.
    """
    p = est.points_in_heading
    # balls the fit rejected count too: on a hand-laid ring the leave-one-out drops a real ball
    # now and then, and a false one rarely sits where the crossing rule matches
    p = p[np.isfinite(p).all(axis=1)]
    if est.curvature_per_m <= 0 or len(p) == 0:
        return float("nan"), float("nan")
    psi = np.arctan2(p[:, 1], est.path_radius_m - p[:, 0])  # 0 towards the camera; left > 0
    rel = psi[np.abs(psi) < math.radians(120.0)] - COUNT_LINE
    above = rel[rel > 0]
    below = rel[rel <= 0]
    return (
        float(above.min()) + COUNT_LINE if len(above) else float("nan"),
        float(below.max()) + COUNT_LINE if len(below) else float("nan"),
    )


def _count_crossings(s: MissionState, est: TrajectoryEstimate) -> MissionState:
    """Count a ball crossing the counting line between the previous estimate and this one.

    A crossing the way the orbit goes (the balls turn counter-clockwise in the view) makes the
    ball nearest above the line the one that was nearest below it: its angle is where the old
    one below was (within a quarter of the gap between the old pair) and the old one above has
    moved out of first place. The mirrored change counts -1 (pushed back, or a search sweep).
    A missed or a false ball changes the pair without that match, and does not count.
    """
    above, below = near_pair(est)
    crossings = s.marker_crossings
    was_above, was_below = s.near_above, s.near_below
    if math.isfinite(was_above) and math.isfinite(was_below):
        tol = 0.25 * (was_above - was_below)
        if math.isfinite(above) and abs(above - was_below) < tol and was_above - above > tol:
            crossings += 1
        elif math.isfinite(below) and abs(below - was_above) < tol and below - was_below > tol:
            crossings -= 1
    return replace(s, marker_crossings=crossings, near_above=above, near_below=below)


def _land(s: MissionState, reason: str) -> tuple[MissionState, list[Command]]:
    return replace(s, phase="landing", land_reason=reason, decision=f"land: {reason}"), [
        Hover(),
        Land(reason=reason),
    ]


def _baseline(
    s: MissionState,
    obs: Observation,
    params: MissionParams,
    est: TrajectoryEstimate,
    geom: ViewGeometry,
    y_t0: float,
) -> tuple[MissionState, list[Command]]:
    """Record the start pose's distance (and y_T0), then take the first photo."""
    radius = est.path_radius_m
    k_s = params.k_s_m_per_px
    if k_s is None:
        k_s = distance_gain_m_per_px(geom, y_t0) if math.isfinite(y_t0) else float("nan")
    h = obs.height_m - params.marker_radius_m
    depression = math.atan2(h, est.distance_m)
    level_radius = radius if math.isfinite(radius) else s.orbit_radius_m
    # yawing by psi also slides the crossing point along the curved trajectory, turning its
    # tangent by D * kappa * psi: alpha moves (1 + D kappa) times as much as the yaw
    gain = (
        alpha_gain(geom, est.distance_m) * (1.0 + est.distance_m * est.curvature_per_m)
        if params.scale_k_p
        else 1.0
    )
    gain = gain if math.isfinite(gain) and gain > 0.2 else 1.0
    s = replace(
        s,
        alpha_gain=gain,
        yaw_fit_num=params.yaw_prior_weight * gain**2,
        yaw_fit_den=params.yaw_prior_weight * gain**2,
        target_distance_m=est.distance_m
        if not math.isfinite(s.target_distance_m)
        else s.target_distance_m,
        orbit_radius_m=level_radius if math.isfinite(level_radius) else 10.0 * est.distance_m,
        y_t0=y_t0,
        k_s_m_per_px=k_s,
        baseline_depression=depression if s.level == 1 else s.baseline_depression,
        baseline_phi=depression + obs.gimbal_pitch if s.level == 1 else s.baseline_phi,
        level_height_m=obs.height_m,
        level_start_heading=s.heading_total,
        level_first_heading=float("nan"),
        level_shift_sum=0.0,
        # what corrections leave is in this level's pixels and alpha gain: start again
        correction_scatter_sq=float("nan"),
        distance_scatter_sq=float("nan"),
        phase="orbit" if params.controller == "servo" else "attitude",
        decision=f"baseline: distance {est.distance_m:.2f} m, y_T0 {y_t0:.1f} px",
    )
    if params.controller == "servo":
        return _servo(s, obs, params, replace(est, distance_error_m=0.0))
    # the paper starts with an attitude/distance check like every other shot
    return _paper(s, obs, params, geom)


def _take_photo(
    s: MissionState, scheduled: float | None = None, delay_s: float = 0.0
) -> MissionState:
    """Count a photo taken ``delay_s`` from now; ``scheduled`` is the heading it was planned at
    (keeps the spacing even)."""
    return replace(
        s,
        images=s.images + 1,
        t_last_photo_s=s.t_s + delay_s,
        heading_at_shot=s.heading_total if scheduled is None else scheduled,
        phase_corrections=0,
    )


def servo_speed_m_s(
    params: MissionParams,
    orbit_radius_m: float,
    height_m: float,
    distance_m: float,
    step_angle: float | None = None,
) -> float:
    """Lateral speed: one heading step (``step_angle``, default the params') on a path of
    radius ``orbit_radius_m`` per photo interval (plus margin), within the blur bound."""
    spacing = (params.step_angle if step_angle is None else step_angle) * orbit_radius_m
    # shots are timed between frames (see _servo), so a step takes one photo interval plus margin
    shot_period = params.min_photo_interval_s * (1.0 + params.interval_margin)
    v = spacing / (shot_period + 1e-9)
    # blur_px = v * t_exp / GSD, GSD at the nearest viewed point (the trajectory)
    gsd = math.hypot(height_m, distance_m) / params.still_fx_px
    v_blur = max_speed_for_blur(gsd, params.exposure_s, params.blur_max_px)
    return min(v, v_blur, params.max_speed_m_s)


def _feedforward(s: MissionState, obs: Observation, params: MissionParams) -> Velocity:
    v_t = servo_speed_m_s(
        params, s.orbit_radius_m, obs.height_m, s.target_distance_m, _servo_step(params, s)
    )
    radius = s.orbit_radius_m
    yaw_rate = v_t / radius if math.isfinite(radius) and radius > 0 else 0.0
    up = 0.0
    if math.isfinite(s.level_height_m):
        up = _clip((s.level_height_m - obs.height_m) / params.height_time_constant_s, 0.5)
    return Velocity(left_m_s=-v_t, up_m_s=up, yaw_rate_rad_s=yaw_rate)


def _servo(
    s: MissionState, obs: Observation, params: MissionParams, est: TrajectoryEstimate
) -> tuple[MissionState, list[Command]]:
    period = params.control_period_s
    k = min(params.loop_gain / period, 1.0 / params.min_time_constant_s)
    radius = s.orbit_radius_m
    if est.curvature_per_m > 0:
        # local radius of the camera path: trajectory radius plus the held distance
        local = 1.0 / est.curvature_per_m + s.target_distance_m
        radius = local if local < 4.0 * s.orbit_radius_m else s.orbit_radius_m
    # shots are due by heading: plan the speed on the local radius, so that the feed-forward
    # yaw rate turns one step per shot period wherever the curvature differs from the start's
    # (on the start radius an 8-ball circle ran 6 % slow, an ellipse's tight ends fast)
    v_t = servo_speed_m_s(params, radius, obs.height_m, s.target_distance_m, _servo_step(params, s))
    feedforward = v_t / radius if math.isfinite(radius) and radius > 0 else 0.0
    correction = _clip(k * est.heading_error, params.max_correction_rate)
    yaw_rate = _clip(feedforward + correction, params.max_yaw_rate)
    err = est.distance_error_m if math.isfinite(est.distance_error_m) else 0.0
    forward = _clip(k * err, min(params.max_correction_m_s, params.max_speed_m_s))
    up = 0.0
    if math.isfinite(s.level_height_m):
        up = _clip((s.level_height_m - obs.height_m) / params.height_time_constant_s, 0.5)
    cmds: list[Command] = [
        Velocity(forward_m_s=forward, left_m_s=-v_t, up_m_s=up, yaw_rate_rad_s=yaw_rate)
    ]
    decision = f"servo: heading {math.degrees(est.heading_error):+.1f} deg, distance {err:+.3f} m"
    # The next shot is due one step after this one's schedule (not after where it fired, so a
    # late shot does not stretch the spacing round after round) and one photo interval after
    # the last photo. Waiting for the first frame after that made every shot up to a period
    # late (2.25 s for a 2 s camera at 4 Hz): a shot due before the next frame is timed, from
    # the yaw rate just commanded, to the moment it is due.
    step_angle = _servo_step(params, s)
    if s.images == 0:
        wait = 0.0
    else:
        to_go = s.heading_at_shot + step_angle - s.heading_total
        wait_heading = 0.0 if to_go <= 0 else (to_go / yaw_rate if yaw_rate > 1e-6 else math.inf)
        wait = max(wait_heading, s.t_last_photo_s + params.min_photo_interval_s - obs.t_s, 0.0)
    # video_period_s <= control_period_s (checked in MissionParams)
    timed = params.video_period_s if params.video_period_s is not None else period
    if wait < timed:
        late = s.heading_total - (s.heading_at_shot + step_angle)
        scheduled = None if s.images == 0 or late > step_angle else s.heading_at_shot + step_angle
        s = _take_photo(s, scheduled, delay_s=wait)
        cmds.append(Capture(delay_s=wait))
        decision += f"; capture #{s.images}" + (f" in {wait:.2f} s" if wait > 0 else "")
    return replace(s, decision=decision), cmds


def _servo_step(params: MissionParams, s: MissionState) -> float:
    """Heading between servo shots (rad): the angular step, or a given L on the orbit radius."""
    if params.lateral_step_m is not None and math.isfinite(s.orbit_radius_m):
        return params.lateral_step_m / s.orbit_radius_m
    return params.step_angle


def _spacing(params: MissionParams, s: MissionState) -> float:
    """The lateral shift L (m): given, or one angular step on the estimated orbit radius."""
    return params.lateral_step_m or params.step_angle * s.orbit_radius_m


def paper_target_alpha(params: MissionParams, shift_alpha: float) -> float:
    """Where a paper attitude correction aims alpha (rad): ``-min(rise / 2, cap)`` with lead.

    A lateral shift has no yaw (Table 1), so alpha rises by ``shift_alpha`` per shot. Aiming the
    correction at minus half that rise puts the next shot's alpha as far inside
    +-alpha_min as the band allows, so the following shift needs no correction either when the
    rise is below the band width; the cap keeps the aim point inside the band by a margin, so
    that noise does not push it out (another correction) on the negative side.
    """
    if not params.paper_lead or not math.isfinite(shift_alpha):
        return 0.0
    return -min(max(0.5 * shift_alpha, 0.0), params.paper_lead_cap * params.alpha_min)


def paper_yaw_response(s: MissionState, gain: float | None = None) -> float:
    """d(alpha)/d(commanded yaw) the paper loop uses: the geometry's ``gain`` (default the start
    view's) times the measured factor, which is kept within 0.5-2.5."""
    g = s.alpha_gain if gain is None else gain
    if not (math.isfinite(s.yaw_fit_num) and s.yaw_fit_den > 0):
        return g
    return g * min(max(s.yaw_fit_num / s.yaw_fit_den, 0.5), 2.5)


def _scatter_cap(params: MissionParams) -> float:
    """Widest alpha band the scatter makes (rad): paper_confirm, at least 4 x alpha_min."""
    return max(params.paper_confirm, 4.0 * params.alpha_min)


def _alpha_prior(params: MissionParams) -> float:
    """Prior of alpha's scatter (rad^2): the paper's band is 1.5 of its rms."""
    return (params.alpha_min / params.paper_scatter_band) ** 2 if params.paper_scatter_band else 0.0


def _dy_prior(params: MissionParams, obs: Observation) -> float:
    """Prior of dy_T's scatter (px^2): the paper's 5 % is 1.5 of its rms."""
    limit = params.dy_min_frac * obs.intrinsics.height_px
    return (limit / params.paper_scatter_band) ** 2 if params.paper_scatter_band else 0.0


def _scatter_mean(old: float, sample: float, prior: float, params: MissionParams) -> float:
    """Exponential mean of a squared residual (weight ``scatter_rate``), starting from
    ``prior``; one sample is clipped at 9 x the mean so far (3 x its rms)."""
    mean = prior if not math.isfinite(old) else old
    if mean > 0:
        sample = min(sample, 9.0 * mean)
    return (1.0 - params.scatter_rate) * mean + params.scatter_rate * sample


def _local_alpha_gain(s: MissionState, geom: ViewGeometry, params: MissionParams) -> float:
    """d(alpha)/d(yaw) of this frame's view: the local curvature of the trajectory (an
    ellipse's end turns alpha up to ~1.4 x as fast as its sides), else the start view's."""
    est = s.estimate
    if not (
        params.scale_k_p
        and isinstance(est, TrajectoryEstimate)
        and est.model == "circle"
        and est.curvature_per_m > 0
    ):
        return s.alpha_gain
    g = alpha_gain(geom, est.distance_m) * (1.0 + est.distance_m * est.curvature_per_m)
    return g if math.isfinite(g) and 0.4 * s.alpha_gain < g < 3.0 * s.alpha_gain else s.alpha_gain


def _paper(
    s: MissionState, obs: Observation, params: MissionParams, geom: ViewGeometry
) -> tuple[MissionState, list[Command]]:
    alpha = s.alpha
    gain = _local_alpha_gain(s, geom, params)
    response = paper_yaw_response(s, gain)
    if (
        s.after_shift
        and math.isfinite(s.alpha_at_shot)
        and math.isfinite(alpha)
        and (params.shift_yaw == "none" or s.shift_yaw_base > 0)
    ):
        # how much one move to the next viewpoint turns alpha; without its yaw (Table 1) the
        # prior is the geometry's: a shift L needs a yaw of L / R, which alpha shows
        # alpha_gain times. With the yaw the rise left over says how much more it needs
        rise = alpha - s.alpha_at_shot
        prior = s.alpha_gain * _spacing(params, s) / s.orbit_radius_m
        if not abs(rise) <= 2.0 * prior:
            pass  # far more than any shift turns (a gust, a glitch): not learnt from
        elif params.shift_yaw == "none":
            mean = prior if not math.isfinite(s.shift_alpha) else s.shift_alpha
            s = replace(s, shift_alpha=0.7 * mean + 0.3 * rise)
        else:
            # the yaw the last shift needed, as a multiple of the geometric L / R it was based on
            need = (s.shift_yaw_used + rise / response) / s.shift_yaw_base
            w = params.shift_yaw_rate
            scale = (1.0 - w) * s.shift_yaw_scale + w * need
            s = replace(s, shift_yaw_scale=min(max(scale, 0.0), 3.0))
    if s.after_shift and math.isfinite(alpha) and abs(alpha) <= _scatter_cap(params):
        # the frame after the move to the next viewpoint: what it left of alpha beyond the
        # rise expected of it (none once its yaw is learnt; the learnt rise of a bare shift),
        # and of dy_T (a move along the orbit keeps the distance); a sample every shot, so a
        # band that stopped corrections still follows the conditions
        expected = s.shift_alpha if params.shift_yaw == "none" else 0.0
        rise = alpha - s.alpha_at_shot - (expected if math.isfinite(expected) else 0.0)
        if math.isfinite(rise):
            s = replace(
                s,
                correction_scatter_sq=_scatter_mean(
                    s.correction_scatter_sq, rise**2, _alpha_prior(params), params
                ),
            )
        d_dy = s.y_t - s.y_t0 - s.dy_at_shot
        if math.isfinite(d_dy):
            s = replace(
                s,
                distance_scatter_sq=_scatter_mean(
                    s.distance_scatter_sq, d_dy**2, _dy_prior(params, obs), params
                ),
            )
    s = replace(s, after_shift=False)
    if (
        math.isfinite(s.predicted_prev)
        and math.isfinite(alpha)
        and abs(alpha) <= _scatter_cap(params)
    ):
        # the frame after a correction: what it left unexplained (alpha now against the alpha
        # the fitted response predicted), for the band below; an alpha beyond paper_confirm
        # is most often an estimate glitch and is looked at again instead
        left = (s.alpha_prev - alpha - s.predicted_prev * response / gain) ** 2
        s = replace(
            s,
            correction_scatter_sq=_scatter_mean(
                s.correction_scatter_sq, left, _alpha_prior(params), params
            ),
        )
    if params.learn_yaw_response and math.isfinite(s.predicted_prev) and math.isfinite(alpha):
        # the frame after a correction: how much alpha the commanded yaw turned, against what
        # the geometry predicted; a pair that disagrees by more than its own size (or 2 deg)
        # holds an estimate glitch on one side (one such pair had pushed the fit to its bound)
        d_alpha = s.alpha_prev - alpha
        u = s.predicted_prev
        if abs(d_alpha - u) <= max(abs(u), math.radians(2.0)):
            s = replace(
                s, yaw_fit_num=s.yaw_fit_num + u * d_alpha, yaw_fit_den=s.yaw_fit_den + u**2
            )
            response = paper_yaw_response(s, gain)
    # the band alpha must leave before it is corrected: alpha_min (the paper's), widened to
    # two sigmas of this estimate where it is less certain than that (a sparse ring whose
    # local fit over far balls leaves a large residual: on the 8-ball ellipse those fits read
    # alpha ~5-10 deg off and every correction on them overshot)
    est = s.estimate
    sigma = est.heading_sigma * gain if isinstance(est, TrajectoryEstimate) else 0.0
    band = max(params.alpha_min, params.paper_sigma_band * sigma)
    if math.isfinite(s.correction_scatter_sq):
        # a correction leaves alpha within about its scatter of zero (the position hold's
        # wander over a frame period; measured ~1 deg in calm air, ~3.5 deg in 6 m/s gusts):
        # correcting an alpha inside that chases noise at another analysis each. Never wider
        # than paper_confirm (beyond it an alpha is looked at again, then corrected), and an
        # alpha beyond that is not taken as a sample of the scatter (a glitch, most often)
        wide = params.paper_scatter_band * math.sqrt(s.correction_scatter_sq)
        band = max(band, min(wide, _scatter_cap(params)))
    confirm = (
        s.phase == "attitude"
        and params.paper_confirm > 0
        and abs(alpha) > max(params.paper_confirm, band)
        and not s.confirming
    )
    s = replace(s, confirming=confirm)
    if confirm:
        # far beyond what a shift or a correction leaves: most often the estimate of a sparse
        # ring jumping (an ellipse's ends, 8 balls); look again before turning the drone
        return replace(
            s, decision=f"attitude: alpha {math.degrees(alpha):+.1f} deg: confirm on the next frame"
        ), [Hover()]
    if s.phase == "attitude":
        # the paper's law psi = k_P * alpha (§3.3, eq. 2), triggered by |alpha| > alpha_min on
        # the image slope; k_P acts on the yaw error alpha implies in this view (alpha divided
        # by d alpha / d psi, as k_S is scaled by the geometry), and with lead the correction
        # aims at paper_target_alpha instead of zero
        # a shift that turns by the orbit's yaw leaves no rise to lead (its mean is learnt)
        rise = s.shift_alpha if params.shift_yaw == "none" else 0.0
        target = paper_target_alpha(params, rise)
        psi = 0.0
        if abs(alpha) > band:
            psi = params.k_p / response * (alpha - target)
        if psi != 0.0 and s.phase_corrections < params.max_corrections:
            stick = Stick(
                yaw=-math.copysign(params.yaw_opt, psi), duration_s=abs(psi) / params.yaw_opt
            )
            s = replace(
                s,
                corrections=s.corrections + 1,
                phase_corrections=s.phase_corrections + 1,
                predicted_pending=psi * gain,
                alpha_pending=alpha,
                decision=f"attitude: alpha {math.degrees(alpha):+.1f} deg -> yaw {math.degrees(psi):+.1f} deg",
            )
            return s, [stick]
    if s.phase == "attitude":
        s = replace(s, phase="distance", phase_corrections=0)
    # distance analysis on the same frame (paper §3.1.2)
    dy = s.y_t - s.y_t0
    limit = params.dy_min_frac * obs.intrinsics.height_px
    if s.distance_prev and math.isfinite(dy):
        # the frame after a distance move, which aimed dy_T at zero: what it left
        s = replace(
            s,
            distance_scatter_sq=_scatter_mean(
                s.distance_scatter_sq, dy**2, _dy_prior(params, obs), params
            ),
        )
    if math.isfinite(s.distance_scatter_sq):
        # at most twice the paper's 5 %
        wide = params.paper_scatter_band * math.sqrt(s.distance_scatter_sq)
        limit = max(limit, min(wide, 2.0 * limit))
    if abs(dy) > limit and s.phase_corrections < params.max_corrections:
        move = -s.k_s_m_per_px * dy  # row grows downwards: a lower P_T is nearer -> back off
        stick = Stick(
            pitch=math.copysign(params.pitch_opt, move), duration_s=abs(move) / params.pitch_opt
        )
        s = replace(
            s,
            corrections=s.corrections + 1,
            phase_corrections=s.phase_corrections + 1,
            distance_pending=True,
            decision=f"distance: dy_T {dy:+.1f} px -> move {move:+.2f} m",
        )
        return s, [stick]
    s = _take_photo(
        replace(s, phase="attitude", after_shift=True, alpha_at_shot=alpha, dy_at_shot=dy)
    )
    spacing = _spacing(params, s)
    # Table 1's shift is roll_OPT for L / roll_OPT s; when the vehicle executes less than
    # that (lag, brake, wander of its position hold), the round takes more shots than planned.
    # The compass says how far the shots so far went per commanded shift: scale the duration
    # so one shift advances one step (the yaw corrections keep the heading on the position)
    first = s.level_first_heading if math.isfinite(s.level_first_heading) else s.heading_total
    if params.learn_shift and s.level_shift_sum >= params.shift_learn_shots:
        done = (s.heading_total - first) / (params.step_angle * s.level_shift_sum)
        if done > 0:
            s = replace(s, shift_scale=min(max(1.0 / done, 0.5), params.max_shift_scale))
    scale = s.shift_scale
    s = replace(s, level_first_heading=first, level_shift_sum=s.level_shift_sum + scale)
    duration = scale * spacing / params.roll_opt + params.shift_lag_s
    decision = f"capture #{s.images} (alpha {math.degrees(alpha):+.1f} deg, dy_T {dy:+.1f} px); shift {spacing:.2f} m"
    if params.shift_yaw == "none":
        return replace(s, decision=decision), [
            Capture(),
            Stick(roll=params.roll_opt, duration_s=duration),
        ]
    # the viewpoint after a shift L on the orbit faces the centre again after a yaw of L / R
    # (counter-clockwise for a shift to the right); the rise it leaves corrects that (above)
    # on the local radius of the path (an ellipse turns faster at its ends than at its sides)
    radius = s.orbit_radius_m
    if isinstance(est, TrajectoryEstimate) and est.model == "circle" and est.curvature_per_m > 0:
        local = est.path_radius_m
        radius = local if 0.25 * s.orbit_radius_m < local < 4.0 * s.orbit_radius_m else radius
    base = spacing / radius
    yaw = s.shift_yaw_scale * base
    s = replace(s, shift_yaw_used=yaw, shift_yaw_base=base)
    decision += f", yaw {math.degrees(yaw):+.2f} deg"
    if params.shift_yaw == "arc":
        arc = Stick(roll=params.roll_opt, yaw=-yaw / duration, duration_s=duration)
        return replace(s, decision=decision), [Capture(), arc]
    # the next viewpoint is on the orbit: along the chord to it, half the turn inside the
    # tangent (Table 1's pure tangent shift moves out by L^2 / 2R per shot, ~0.4 m a round)
    shift = Stick(
        pitch=params.roll_opt * math.tan(0.5 * yaw), roll=params.roll_opt, duration_s=duration
    )
    if yaw <= 0.0:
        return replace(s, decision=decision), [Capture(), shift]
    turn = Stick(yaw=-params.yaw_opt, duration_s=yaw / params.yaw_opt)
    return replace(s, decision=decision), [Capture(), shift, turn]


def _lost(
    s: MissionState, obs: Observation, params: MissionParams, reason: str
) -> tuple[MissionState, list[Command]]:
    if s.phase == "start" and s.lost_since_s is None:
        s = replace(s, resume_phase="start")
    if s.phase != "lost":
        s = replace(
            s,
            resume_phase=s.phase if s.phase not in ("wind_hold", "lost") else s.resume_phase,
            phase="lost",
            lost_since_s=obs.t_s,
            # sweep around where the markers were last seen well, not where a bad correction
            # may have turned the camera since
            search_origin_yaw=s.last_good_yaw if s.last_good_yaw is not None else obs.yaw,
            search_dir=1.0,
            search_steps=0,
            lost_counted=False,
            after_shift=False,  # the search turns the drone: the next alpha is no shift's rise
        )
    since = s.lost_since_s if s.lost_since_s is not None else obs.t_s
    elapsed = obs.t_s - since
    if s.resume_phase == "orbit" and elapsed < params.coast_s:
        # a few frames without a usable estimate (a ball at the image edge, glare): keep
        # orbiting on the feed-forward alone, without corrections
        return replace(s, decision=f"coast ({reason})"), [_feedforward(s, obs, params)]
    if not s.lost_counted:
        s = replace(s, lost_events=s.lost_events + 1, lost_counted=True)
    if elapsed > params.lost_timeout_s:
        return _land(s, f"markers lost for {elapsed:.0f} s ({reason})")
    coast = params.coast_s if s.resume_phase == "orbit" else 0.0
    if elapsed < coast + params.lost_hover_s:
        return replace(s, decision=f"lost ({reason}): hover"), [Hover()]
    # sweep the yaw back and forth around where the markers were last seen
    off = _wrap(obs.yaw - s.search_origin_yaw)
    direction = s.search_dir
    if s.search_steps == 0 and abs(off) > math.radians(3.0):
        direction = -math.copysign(1.0, off)  # first back towards the last good heading
    elif off * direction >= params.search_amplitude:
        direction = -direction
    s = replace(s, search_steps=s.search_steps + 1)
    s = replace(s, search_dir=direction)
    cmd: Command = Velocity(yaw_rate_rad_s=direction * params.search_rate)
    if params.controller == "paper":
        # stop and go: a fixed yaw step per analysed frame (DJI sign: clockwise > 0)
        step_angle = params.search_rate * params.control_period_s
        step_angle = min(step_angle, math.radians(10.0))
        cmd = Stick(yaw=-direction * params.search_rate, duration_s=step_angle / params.search_rate)
    return replace(s, decision=f"lost ({reason}): search sweep {math.degrees(off):+.0f} deg"), [cmd]


def _layer_step(s: MissionState, obs: Observation, params: MissionParams) -> float:
    if params.layer_step_m is not None:
        return params.layer_step_m
    # vertical footprint of the view at the object (trajectory + curvature radius ~ orbit radius)
    distance = s.orbit_radius_m if math.isfinite(s.orbit_radius_m) else 2.0 * s.target_distance_m
    vfov = obs.intrinsics.vfov
    return 2.0 * distance * math.tan(vfov / 2.0) * (1.0 - params.vertical_overlap)


def _start_climb(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    dz = _layer_step(s, obs, params)
    s = replace(
        s, phase="climb", level=s.level + 1, climb_target_m=obs.height_m + dz, after_shift=False
    )
    return _climb(s, obs, params)


def _climb(
    s: MissionState, obs: Observation, params: MissionParams
) -> tuple[MissionState, list[Command]]:
    dz = s.climb_target_m - obs.height_m
    if abs(dz) > 0.05:
        dur = min(abs(dz) / params.climb_speed_m_s, 5.0)
        cmd = Stick(throttle=math.copysign(params.climb_speed_m_s, dz), duration_s=dur)
        return replace(s, decision=f"climb to level {s.level}: {dz:+.2f} m"), [cmd]
    # keep P_T on the same image row: same ray angle below the axis at the new height
    h = obs.height_m - params.marker_radius_m
    depression = math.atan2(h, s.target_distance_m)
    pitch = max(-math.pi / 2 + 1e-3, min(-1e-3, -(depression - s.baseline_phi)))
    s = replace(s, phase="start", decision=f"level {s.level}: gimbal {math.degrees(pitch):.1f} deg")
    return s, [Hover(), SetGimbal(pitch=pitch)]

"""The mission's parameters: SI units and radians, one frozen group per concern.

:class:`MissionParams` holds what both controllers share (the plan of the rounds, the runner's
timing) and one group each for the paper loop, the servo, the still camera, the latency
compensation, the climb between levels and the safety rules. Every field name is unique across
the groups and equals the flat key app/config.py and the run's resolved config use (the file's
``[mission]`` keys carry units instead, e.g. ``alpha_min_deg``). The defaults are the tuned
values; docs/mission.md says where each choice was measured.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Literal

from orbitscan.core.guidance.trajectory import GuidanceParams
from orbitscan.core.photo_checks import PhotoCheckParams

__all__ = [
    "CameraParams",
    "ClimbParams",
    "Controller",
    "CoverageParams",
    "FramingParams",
    "MissionParams",
    "OdometryParams",
    "PaperParams",
    "SafetyParams",
    "ServoParams",
    "StandoffParams",
]

Controller = Literal["paper", "servo"]


def _at_least_zero(group: object, names: Iterable[str]) -> None:
    for name in names:
        if not getattr(group, name) >= 0:
            raise ValueError(f"{name} must be >= 0, got {getattr(group, name)}")


def _positive(group: object, names: Iterable[str]) -> None:
    for name in names:
        if not getattr(group, name) > 0:
            raise ValueError(f"{name} must be > 0, got {getattr(group, name)}")


@dataclass(frozen=True, kw_only=True, slots=True)
class PaperParams:
    """The stop-and-go loop (Mentasti & Pedersini 2019, §3.3-3.5, Table 1) and its learning."""

    alpha_min: float = math.radians(2.0)  # paper §3.3
    k_p: float = 0.8  # paper §3.3
    alpha_model: Literal["tangent", "segment"] = "tangent"  # see guidance.tangent_alpha
    # the move to the next viewpoint turns by the yaw the orbit needs per shot (L / R, then
    # learnt from the alpha rise each shift leaves): "after" a Table 1 attitude primitive
    # after the lateral shift, "arc" both in one stick, "none" Table 1's bare lateral shift
    shift_yaw: Literal["none", "after", "arc"] = "after"
    shift_yaw_rate: float = 0.2  # weight of one shift's measurement in the learnt yaw
    max_shift_yaw_scale: float = 3.0  # the learnt yaw at most this many times L / R
    shift_alpha_rate: float = 0.3  # weight of one shift's rise in the mean rise (bare shift)
    # a rise beyond this many times the geometry's rise of a bare shift is not learnt from
    # (a gust, a glitch)
    shift_rise_max: float = 2.0
    paper_lead: bool = True  # aim corrections past zero by half a shift's alpha rise
    paper_lead_cap: float = 0.75  # ... but at most this fraction of alpha_min
    # learn d(alpha)/d(commanded yaw) from the corrections (least squares through the origin,
    # the geometric alpha_gain as prior worth this many rad^2 of commanded yaw)
    learn_yaw_response: bool = True
    yaw_prior_weight: float = 3.0 * math.radians(2.0) ** 2
    # a pair around a correction enters that fit only when its d(alpha) is within its own
    # size, or this, of the geometry's (one glitch pair had pushed the fit to its bound)
    yaw_fit_tolerance: float = math.radians(2.0)
    yaw_response_min: float = 0.5  # the measured factor on the geometry's gain is kept
    yaw_response_max: float = 2.5  # ... within these
    scale_k_p: bool = True  # divide k_P by the view's alpha gain, as k_S is scaled (see step)
    # the start view's gain is taken as 1 below this (a degenerate view)
    min_alpha_gain: float = 0.2
    # the local view's gain is used only within these factors of the start view's
    local_gain_min_frac: float = 0.4
    local_gain_max_frac: float = 3.0
    dy_min_frac: float = 0.05  # paper §3.4: 5 % of the image height
    k_s_m_per_px: float | None = None  # paper ~0.02 at its geometry; None = from the geometry
    yaw_opt: float = math.radians(10.0)  # Table 1 yaw_OPT (rad/s), tuned: see docs/mission.md
    pitch_opt: float = 0.3  # Table 1 pitch_OPT (m/s)
    roll_opt: float = 0.3  # Table 1 roll_OPT (m/s)
    # the vehicle's response: a stick of roll_opt for T seconds moves it roll_opt * (T - lag);
    # the shift is held that much longer so it achieves L (measured by the runner, 0 = ideal)
    shift_lag_s: float = 0.0
    # the yaw of the move to the next viewpoint is on the local radius of the camera path
    # when that is within these factors of the start's
    shift_radius_min_frac: float = 0.25
    shift_radius_max_frac: float = 4.0
    # learn a shift duration factor from the compass (off: in the simulator the longer shifts
    # needed more yaw corrections and the loop got slower, 7.2 -> 10.3 s per image)
    learn_shift: bool = False
    shift_learn_shots: int = 5  # shifts before their achieved heading step is trusted
    min_shift_scale: float = 0.5
    max_shift_scale: float = 2.0
    max_corrections: int = 6  # per shot and phase, then accept and go on
    # an alpha beyond this is analysed once more before it is corrected (0 = never)
    paper_confirm: float = math.radians(8.0)
    paper_sigma_band: float = 2.0  # alpha is corrected beyond this many of its sigmas too
    # ... and beyond this many times the scatter moves leave (0 = off): a yaw cannot put
    # alpha closer to zero than the drone wanders between a frame and the next
    paper_scatter_band: float = 1.5
    scatter_rate: float = 0.2  # weight of one sample in that scatter's exponential mean
    scatter_clip_sq: float = 9.0  # one sample at most this times the mean square (3 x rms)
    # the alpha band the scatter makes is at most paper_confirm, but at least this many
    # alpha_min; dy_T's at most this many times the paper's 5 %
    scatter_cap_alpha_min: float = 4.0
    distance_band_cap: float = 2.0

    def __post_init__(self) -> None:
        _at_least_zero(self, ("alpha_min", "dy_min_frac", "paper_confirm", "paper_sigma_band"))
        _at_least_zero(self, ("paper_scatter_band", "min_shift_scale"))
        _positive(
            self,
            ("k_p", "yaw_opt", "pitch_opt", "roll_opt", "yaw_fit_tolerance", "min_alpha_gain"),
        )
        _positive(self, ("scatter_clip_sq", "scatter_cap_alpha_min", "distance_band_cap"))
        if self.shift_yaw not in ("none", "after", "arc"):
            raise ValueError(f"shift_yaw must be 'none', 'after' or 'arc', got {self.shift_yaw!r}")
        if not 0 < self.shift_yaw_rate <= 1:
            raise ValueError(f"shift_yaw_rate must be in (0, 1], got {self.shift_yaw_rate}")
        if not 0 < self.shift_alpha_rate <= 1:
            raise ValueError(f"shift_alpha_rate must be in (0, 1], got {self.shift_alpha_rate}")
        if not 0 < self.scatter_rate <= 1:
            raise ValueError(f"scatter_rate must be in (0, 1], got {self.scatter_rate}")
        if self.alpha_model not in ("tangent", "segment"):
            raise ValueError(
                f"alpha_model must be 'tangent' or 'segment', got {self.alpha_model!r}"
            )
        if not self.yaw_prior_weight > 0:
            raise ValueError(f"yaw_prior_weight must be > 0 rad^2, got {self.yaw_prior_weight}")
        if not 0 < self.yaw_response_min <= 1 <= self.yaw_response_max:
            raise ValueError("yaw_response_min must be in (0, 1] and yaw_response_max >= 1")
        if not 0 < self.local_gain_min_frac < 1 < self.local_gain_max_frac:
            raise ValueError("local_gain_min_frac must be in (0, 1) and local_gain_max_frac > 1")
        if not 0 < self.shift_radius_min_frac < 1 < self.shift_radius_max_frac:
            raise ValueError(
                "shift_radius_min_frac must be in (0, 1) and shift_radius_max_frac > 1"
            )
        if not self.shift_rise_max > 0 or not self.max_shift_yaw_scale >= 1:
            raise ValueError("shift_rise_max must be > 0 and max_shift_yaw_scale >= 1")
        if not 0 <= self.paper_lead_cap <= 1:
            raise ValueError(f"paper_lead_cap must be in [0, 1], got {self.paper_lead_cap}")
        if not self.shift_learn_shots >= 1 or not self.max_shift_scale >= 1:
            raise ValueError("shift_learn_shots must be >= 1 and max_shift_scale >= 1")
        if not self.min_shift_scale <= 1:
            raise ValueError(f"min_shift_scale must be <= 1, got {self.min_shift_scale}")
        if not 0 <= self.shift_lag_s < 30:
            raise ValueError(f"shift_lag_s must be in [0, 30) s, got {self.shift_lag_s}")
        if self.k_s_m_per_px is not None and not self.k_s_m_per_px > 0:
            raise ValueError(f"k_s_m_per_px must be > 0, got {self.k_s_m_per_px}")


@dataclass(frozen=True, kw_only=True, slots=True)
class ServoParams:
    """The continuous loop at the video frame rate on the metric estimate."""

    interval_margin: float = 0.03  # plan shots this much slower than the camera's floor
    loop_gain: float = 0.25  # fraction of an error removed per control period
    min_time_constant_s: float = 0.8  # no loop faster than the vehicle's velocity response
    max_yaw_rate: float = math.radians(30.0)
    height_time_constant_s: float = 2.0
    max_up_m_s: float = 0.5  # the level's height is held at most this fast
    # the speed and feed-forward are planned on the local radius of the camera path when it
    # is below this many times the start's
    local_radius_max_frac: float = 4.0
    gate_m: float = 0.2  # largest plausible jump of the distance estimate per frame
    gate_rate_m_s: float = 0.3  # ... growing with the time since the last good estimate
    gate: float = math.radians(5.0)  # same for the heading error
    gate_rate: float = math.radians(10.0)
    gate_horizon_s: float = 2.0  # the gate stops widening after this long
    max_correction_m_s: float = 0.6  # forward speed for distance corrections
    max_correction_rate: float = math.radians(15.0)  # yaw rate beyond the feed-forward
    # the round's first photo waits until the camera faces the markers within this (or until
    # half a step has turned): the start pose is flown on the drifting estimate (S, #16)
    first_shot_heading: float = math.radians(0.2)
    # ... but while the camera is further off than this it waits on (the turn is then its aim,
    # not the orbit's progress), up to first_shot_max_turn turned: on a tight ellipse the start
    # pose faced the object 33 deg off the ring's normal, and the photo shot after half a step
    # was 22 deg off (ellipse10-red-windy, 0.99 m)
    first_shot_max_heading: float = math.radians(3.0)
    first_shot_max_turn: float = math.radians(60.0)
    # on the markers the orbit travels at most this share of the held distance between two
    # analysed frames (servo.guided_speed_limit_m_s; 0.6 m/s at 2 m and 4 Hz)
    max_frame_travel_frac: float = 0.08
    # photos on station (servo.station_heading): more than station_tolerance_m (m) off the
    # held distance by the frame's estimate, a photo waits up to station_window (a fraction of
    # a step) past its due heading (the calm circles' frames stay within 4 cm); in gusty air
    # (the drift memory's switch) one on station may also go that far before it, and the
    # orbit is planned station_slack (of the photo interval) slower, so that the waits fit the
    # camera's interval; 0 turns the window off
    station_tolerance_m: float = 0.05
    station_window: float = 0.4
    station_slack: float = 0.3
    station_first_steps: float = 1.5  # the round's first photo waits on station this long

    def __post_init__(self) -> None:
        _at_least_zero(self, ("interval_margin", "gate_m", "gate_rate_m_s", "gate", "gate_rate"))
        _at_least_zero(self, ("gate_horizon_s", "max_correction_m_s", "max_correction_rate"))
        _at_least_zero(self, ("first_shot_heading", "first_shot_max_heading"))
        if not 0 < self.max_frame_travel_frac <= 1:
            raise ValueError(
                f"max_frame_travel_frac must be in (0, 1], got {self.max_frame_travel_frac}"
            )
        if not 0 < self.first_shot_max_turn <= math.pi:
            raise ValueError(
                f"first_shot_max_turn must be in (0, pi] rad, got {self.first_shot_max_turn}"
            )
        _at_least_zero(self, ("station_tolerance_m", "station_slack", "station_first_steps"))
        if not 0 <= self.station_window < 0.5:
            raise ValueError(f"station_window must be in [0, 0.5) steps, got {self.station_window}")
        _positive(
            self,
            ("min_time_constant_s", "max_yaw_rate", "height_time_constant_s", "max_up_m_s"),
        )
        if not 0 < self.loop_gain <= 1:
            raise ValueError(f"loop_gain must be in (0, 1], got {self.loop_gain}")
        if not self.local_radius_max_frac > 1:
            raise ValueError(f"local_radius_max_frac must be > 1, got {self.local_radius_max_frac}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraParams:
    """The still camera the photos are taken with (the runner fills it from its database)."""

    min_photo_interval_s: float = 2.0  # Phantom 4 12 MP stills
    exposure_s: float = 1.0 / 500.0
    still_fx_px: float = 2340.0  # focal length of the stills in pixels (for the blur bound)
    blur_max_px: float = 0.5

    def __post_init__(self) -> None:
        _at_least_zero(self, ("min_photo_interval_s",))
        _positive(self, ("exposure_s", "still_fx_px", "blur_max_px"))


@dataclass(frozen=True, kw_only=True, slots=True)
class OdometryParams:
    """Latency compensation: estimate the pose at the decision, not at the frame."""

    # the markers moved by the vehicle's odometry over the analysis time (Observation.motion;
    # see docs/mission.md)
    latency_compensation: bool = True
    # the noise of that odometry (the runner integrates the reported velocity, 2 cm/s noise
    # per reading in the simulator: ~1.1 cm over 3 s at 10 Hz; the compass 0.1 deg per
    # reading); a motion within two of these is taken as none and a larger one shrunk by
    # 1 - (2 sigma / m)^2: in calm air the drone moves about as little as that noise
    odometry_sigma_m: float = 0.015
    odometry_sigma_yaw: float = math.radians(0.15)

    def __post_init__(self) -> None:
        _at_least_zero(self, ("odometry_sigma_m", "odometry_sigma_yaw"))


@dataclass(frozen=True, kw_only=True, slots=True)
class ClimbParams:
    """The climb from one level to the next."""

    layer_step_m: float | None = None  # None: from the still's vertical footprint and overlap
    vertical_overlap: float = 0.6
    climb_speed_m_s: float = 0.5
    climb_tolerance_m: float = 0.05  # the new level is reached within this
    max_climb_stick_s: float = 5.0  # one climb stick at most this long (a frame sees it next)

    def __post_init__(self) -> None:
        if self.layer_step_m is not None and not self.layer_step_m > 0:
            raise ValueError(f"layer_step_m must be > 0 m, got {self.layer_step_m}")
        if not 0 <= self.vertical_overlap < 1:
            raise ValueError(f"vertical_overlap must be in [0, 1), got {self.vertical_overlap}")
        _positive(self, ("climb_speed_m_s", "climb_tolerance_m", "max_climb_stick_s"))


@dataclass(frozen=True, kw_only=True, slots=True)
class CoverageParams:
    """The coverage map the round ends on (core/coverage.py): one sector per planned shot."""

    # a good photo covers the sectors whose centre is within this many steps of its heading:
    # photos about one step apart cover every sector, a gap of two steps leaves one missing
    sector_tolerance: float = 0.75
    # the round goes on at most this far (rad of heading past the round) to fly the missing
    # sectors again, then the level closes with them listed as missing
    max_fill: float = 2.0 * math.pi
    fill_coverage: bool = True  # False: the round ends on the heading alone (before issue 15)

    def __post_init__(self) -> None:
        if not 0.5 <= self.sector_tolerance <= 2.0:
            raise ValueError(
                f"sector_tolerance must be in [0.5, 2] steps, got {self.sector_tolerance}"
            )
        if not 0 <= self.max_fill <= 4.0 * math.pi:
            raise ValueError(f"max_fill must be in [0, 4 pi] rad, got {self.max_fill}")


@dataclass(frozen=True, kw_only=True, slots=True)
class FramingParams:
    """Where the photos look on a multi-level orbit: each level's band of the object."""

    # the object's height and half width (m); None: photos at the guidance pitch (one level,
    # or an object of unknown height)
    object_height_m: float | None = None
    object_half_width_m: float = 0.0
    photo_vfov: float | None = None  # the still's vertical field of view (rad; None: the video's)
    # "band": from the second level on (and on every level of a multi-level orbit) each photo
    # is taken at the pitch that centres the level's band of the object, the gimbal tilted
    # there just before the shot and back to the guidance pitch after it (the runner does it
    # within the photo interval); "guidance": every photo at the guidance pitch
    photo_pitch: Literal["band", "guidance"] = "band"
    # the pitch (rad) a photo without a band pitch is taken at, the gimbal tilted there for it;
    # None: the guidance pitch. Set where the guidance looks lower than the pitch given to
    # keep the ring ahead in view (a start near the ring, app/preflight.py)
    photo_pitch_fixed: float | None = None
    top_cap: bool = False  # one more level above the top, the photos pitched down at the roof
    # how levels above the first keep the orbit: "odometry" flies the first level's circle
    # (fitted to its photo positions) again on the vehicle's position estimate, the gimbal at
    # the photo pitch; "markers" flies on the balls, tilting for each photo (docs/mission.md:
    # the balls are ~3 px in the video at 18 m and the guidance lost them there)
    upper_guidance: Literal["odometry", "markers"] = "odometry"
    # on odometry a photo waits until the camera faces the circle's centre within this (the
    # first photo of a level, 1.3 s after the hover, was 11.7 deg off while the yaw caught up)
    odometry_shot_heading: float = math.radians(2.0)
    # on odometry the orbit's speed ramps up over this once on the level's circle: from a
    # hover, a step to full speed between two frames is a trapezoid the integral of the
    # velocity gets wrong by ~0.2 m (the tower's cap then looked 4 deg off the object)
    odometry_ramp_s: float = 3.0
    # the cap level flies this far above the top, on a circle of cap_radius_m round the
    # object's axis (None: the object's half width plus half the clearance: the roof seen
    # about 37 deg off its normal from 10 m, a GSD like the rings'), on odometry only (the
    # marker-guided cap keeps the rings' radius and sees the roof at a grazing angle)
    cap_clearance_m: float = 8.0
    cap_radius_m: float | None = None

    def __post_init__(self) -> None:
        if self.object_height_m is not None and not 0 < self.object_height_m <= 500:
            raise ValueError(f"object_height_m must be in (0, 500] m, got {self.object_height_m}")
        if not 0 <= self.object_half_width_m <= 500:
            raise ValueError(
                f"object_half_width_m must be in [0, 500] m, got {self.object_half_width_m}"
            )
        if self.upper_guidance not in ("odometry", "markers"):
            raise ValueError(
                f"upper_guidance must be 'odometry' or 'markers', got {self.upper_guidance!r}"
            )
        if self.photo_pitch not in ("band", "guidance"):
            raise ValueError(f"photo_pitch must be 'band' or 'guidance', got {self.photo_pitch!r}")
        if self.photo_pitch_fixed is not None and not -math.pi / 2 <= self.photo_pitch_fixed <= 0.6:
            raise ValueError(
                f"photo_pitch_fixed must be in [-pi/2, 0.6] rad, got {self.photo_pitch_fixed}"
            )
        if self.photo_vfov is not None and not 0 < self.photo_vfov < math.pi:
            raise ValueError(f"photo_vfov must be in (0, pi) rad, got {self.photo_vfov}")
        if not 0 < self.odometry_shot_heading <= math.pi:
            raise ValueError(
                f"odometry_shot_heading must be in (0, pi] rad, got {self.odometry_shot_heading}"
            )
        if not 0 <= self.odometry_ramp_s <= 60:
            raise ValueError(f"odometry_ramp_s must be in [0, 60] s, got {self.odometry_ramp_s}")
        if self.cap_radius_m is not None and not 0 < self.cap_radius_m <= 500:
            raise ValueError(f"cap_radius_m must be in (0, 500] m, got {self.cap_radius_m}")
        if not 0 < self.cap_clearance_m <= 100:
            raise ValueError(f"cap_clearance_m must be in (0, 100] m, got {self.cap_clearance_m}")


@dataclass(frozen=True, kw_only=True, slots=True)
class SafetyParams:
    """Markers lost (coast, hover, search sweep, land), battery reserve, wind limit."""

    coast_s: float = 1.5  # servo: fly the feed-forward orbit through dropouts this short
    lost_hover_s: float = 1.0
    search_rate: float = math.radians(15.0)
    search_amplitude: float = math.radians(35.0)
    # a search starts back towards the last good heading when it is further off than this
    search_back_beyond: float = math.radians(3.0)
    search_step_max: float = math.radians(10.0)  # paper: yaw step per analysed frame at most
    lost_timeout_s: float = 25.0
    battery_reserve: float = 0.2
    wind_limit_m_s: float = 10.0  # mean wind; the Phantom 4 is rated for 10 m/s
    wind_average_s: float = 5.0  # time constant of the wind mean
    wind_hold_timeout_s: float = 30.0
    # a single-level orbit on the marker map holds, then lands, when the drone's own position
    # estimate comes nearer a well-seen ball (keep_out_sightings) than this share of the
    # standoff: the guidance has lost the ring (a sparse view followed inward); 0: off
    keep_out_frac: float = 0.5
    keep_out_sightings: int = 10

    def __post_init__(self) -> None:
        if not 0 <= self.keep_out_frac < 1:
            raise ValueError(f"keep_out_frac must be in [0, 1), got {self.keep_out_frac}")
        if not 1 <= self.keep_out_sightings <= 10_000:
            raise ValueError(
                f"keep_out_sightings must be in [1, 10000], got {self.keep_out_sightings}"
            )
        _at_least_zero(self, ("coast_s", "lost_hover_s", "search_amplitude", "search_back_beyond"))
        _at_least_zero(self, ("wind_average_s", "wind_hold_timeout_s"))
        _positive(self, ("search_rate", "search_step_max", "lost_timeout_s", "wind_limit_m_s"))
        if not 0 <= self.battery_reserve < 1:
            raise ValueError(f"battery_reserve must be in [0, 1), got {self.battery_reserve}")


@dataclass(frozen=True, kw_only=True, slots=True)
class StandoffParams:
    """The distance the orbit holds: the start's as the markers measure it, or a planned one.

    With ``standoff_m`` the drone first moves along its camera axis until the markers put the
    ring that far away (the start pose is reached on the vehicle's position estimate, GNSS
    metres off on a real drone), then shoots the round at it.
    """

    # the camera's horizontal distance to the ring of balls to hold (m); None: the start's
    standoff_m: float | None = None
    standoff_tolerance_frac: float = 0.02  # the first photo waits until within this share of it
    # the markers put the ring farther off the plan than this share of it: hold and land (the
    # wrong standoff, or the wrong ring)
    standoff_max_move_frac: float = 0.5
    approach_gain_per_s: float = 0.6  # speed per metre of error along the axis
    approach_max_m_s: float = 0.5
    approach_timeout_s: float = 30.0
    # the plan is used only where the ring straight ahead lies this far inside the frame's
    # bottom edge (rad); nearer, the start view cannot see it (core/mission/approach.py)
    standoff_edge_margin: float = math.radians(1.0)
    # where it does not, the guidance looks lower (the photos stay at the pitch given): the
    # ring straight ahead this far inside the bottom edge (rad), if that tilts the camera at
    # most max_guidance_tilt (rad) down from the pitch given (0: never tilt)
    guidance_tilt_margin: float = math.radians(5.0)
    max_guidance_tilt: float = math.radians(20.0)

    def __post_init__(self) -> None:
        if not self.standoff_edge_margin <= self.guidance_tilt_margin <= math.radians(20):
            raise ValueError(
                "guidance_tilt_margin must be in [standoff_edge_margin, 20 deg] rad, "
                f"got {self.guidance_tilt_margin}"
            )
        if not 0 <= self.max_guidance_tilt <= math.radians(45):
            raise ValueError(
                f"max_guidance_tilt must be in [0, 45 deg] rad, got {self.max_guidance_tilt}"
            )
        if not 0 <= self.standoff_edge_margin <= math.radians(20):
            raise ValueError(
                f"standoff_edge_margin must be in [0, 20 deg] rad, got {self.standoff_edge_margin}"
            )
        if self.standoff_m is not None and not 0.2 <= self.standoff_m <= 200:
            raise ValueError(f"standoff_m must be in [0.2, 200] m, got {self.standoff_m}")
        if not 0.001 <= self.standoff_tolerance_frac <= 0.2:
            raise ValueError(
                "standoff_tolerance_frac must be in [0.001, 0.2], "
                f"got {self.standoff_tolerance_frac}"
            )
        if not 0 < self.standoff_max_move_frac <= 2:
            raise ValueError(
                f"standoff_max_move_frac must be in (0, 2], got {self.standoff_max_move_frac}"
            )
        if not 0 < self.approach_gain_per_s <= 5:
            raise ValueError(
                f"approach_gain_per_s must be in (0, 5] 1/s, got {self.approach_gain_per_s}"
            )
        if not 0 < self.approach_max_m_s <= 5:
            raise ValueError(f"approach_max_m_s must be in (0, 5] m/s, got {self.approach_max_m_s}")
        if not 1 <= self.approach_timeout_s <= 600:
            raise ValueError(
                f"approach_timeout_s must be in [1, 600] s, got {self.approach_timeout_s}"
            )


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionParams:
    """Everything the mission needs to know, SI units and radians."""

    controller: Controller = "servo"
    shots_per_round: int = 48  # demo default; the paper took ~200
    lateral_step_m: float | None = None  # paper's L; None = angular step x estimated orbit radius
    overlap: float = math.radians(10.0)  # heading beyond one round before landing
    round_fraction: float = 1.0  # < 1 flies part of a round (tests, partial captures)
    levels: int = 1
    marker_radius_m: float = 0.0
    control_period_s: float = 0.2  # time between analysed frames (video period + latency)
    # the part of it the runner waits before the next frame is taken; a servo shot due within
    # it is timed (Capture.delay_s); None = all of control_period_s (no analysis latency)
    video_period_s: float | None = None
    # the servo's top speed; the runner takes odometry faster than twice it as no motion
    max_speed_m_s: float = 2.0
    allow_chord: bool = False  # steer on two-marker chords too
    paper: PaperParams = field(default_factory=PaperParams)
    servo: ServoParams = field(default_factory=ServoParams)
    camera: CameraParams = field(default_factory=CameraParams)
    odometry: OdometryParams = field(default_factory=OdometryParams)
    climb: ClimbParams = field(default_factory=ClimbParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    photo: PhotoCheckParams = field(default_factory=PhotoCheckParams)
    coverage: CoverageParams = field(default_factory=CoverageParams)
    framing: FramingParams = field(default_factory=FramingParams)
    standoff: StandoffParams = field(default_factory=StandoffParams)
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
        _positive(self, ("control_period_s", "max_speed_m_s"))
        if self.video_period_s is not None and not 0 < self.video_period_s <= self.control_period_s:
            raise ValueError(
                f"video_period_s must be in (0, control_period_s = {self.control_period_s}] s, "
                f"got {self.video_period_s}"
            )

    @property
    def step_angle(self) -> float:
        """Heading change between shots (rad)."""
        return 2.0 * math.pi / self.shots_per_round

    @property
    def round_angle(self) -> float:
        """Heading change per level before the mission moves on (rad)."""
        return 2.0 * math.pi * self.round_fraction + self.overlap

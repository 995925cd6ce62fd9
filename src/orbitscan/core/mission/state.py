"""What the mission remembers between frames: its progress, and one memory per concern.

The top level of :class:`MissionState` is what the runner reads and logs (phase, level, heading,
counts, the last decision and estimate); the nested states are each part's own memory: the start
pose's references (:class:`BaselineState`), the paper loop's learning (:class:`PaperState`), the
lost-marker search (:class:`RecoveryState`), the wind mean (:class:`WindState`) and the ball
counter (:class:`CrossingState`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from orbitscan.core.guidance.drift import DriftMemory
from orbitscan.core.markermap.model import MarkerMap
from orbitscan.core.mission.shoot import ShootState
from orbitscan.core.mission.velocity_frame import FrameTurn

__all__ = [
    "BaselineState",
    "CrossingState",
    "MissionState",
    "PaperState",
    "Phase",
    "RecoveryState",
    "WindState",
    "initial_state",
]

Phase = Literal[
    "start", "orbit", "attitude", "distance", "lost", "wind_hold", "climb", "landing", "done"
]

_NAN = float("nan")


@dataclass(frozen=True, kw_only=True, slots=True)
class BaselineState:
    """The references measured at the start pose (of the first level, or of this one)."""

    target_distance_m: float = _NAN  # the distance to the trajectory the orbit holds
    orbit_radius_m: float = _NAN  # camera path radius of curvature at the start
    y_t0: float = _NAN  # the paper's y_T at the start (px)
    k_s_m_per_px: float = _NAN
    alpha_gain: float = 1.0  # image slope per radian of yaw error at the start geometry
    depression: float = _NAN  # angle below horizontal of the ray to P_T (first level)
    phi: float = _NAN  # that ray below the optical axis
    level_height_m: float = _NAN  # the height this level is flown at
    climb_target_m: float = _NAN  # the height the climb to the next level aims at
    planned: bool = False  # target_distance_m is a planned standoff (approach.py), held as is


@dataclass(frozen=True, kw_only=True, slots=True)
class PaperState:
    """The stop-and-go loop's memory: the corrections in flight, what they and the moves to the
    next viewpoint left, and what is learnt from that."""

    # the attitude primitive's measured response, as a factor on the local geometry's: the fit
    # sum(u * d alpha) / sum(u^2) of the alpha change d alpha on the change u the geometry
    # predicted for the commanded yaw, with a prior of 1
    yaw_fit_num: float = _NAN
    yaw_fit_den: float = _NAN
    predicted_pending: float = _NAN  # u of the correction commanded now (rad)
    alpha_pending: float = _NAN  # alpha before it
    predicted_prev: float = _NAN  # ... at the previous step
    alpha_prev: float = _NAN
    after_shift: bool = False
    confirming: bool = False  # the paper loop is looking again at an implausible alpha
    alpha_at_shot: float = _NAN
    dy_at_shot: float = _NAN  # dy_T - dy_T0 at the last photo (px)
    # mean square of what moves leave unexplained: alpha after a correction minus the alpha
    # the fitted response predicted, and after a move to the next viewpoint minus the rise
    # expected of it (rad^2; exponential mean from a prior, NaN until the first sample)
    correction_scatter_sq: float = _NAN
    # the same for dy_T after a distance move and over a move to the next viewpoint (px^2)
    distance_scatter_sq: float = _NAN
    distance_pending: bool = False  # a distance move is commanded now
    distance_prev: bool = False  # ... was commanded at the previous step
    shift_alpha: float = _NAN  # mean rise of alpha over one lateral shift
    # the move to the next viewpoint turns shift_yaw_scale x L / R_local (CCW), R_local the
    # camera path's radius in that frame's estimate; the scale is learnt
    shift_yaw_scale: float = 1.0
    shift_yaw_base: float = _NAN  # L / R_local of the last shift (rad)
    shift_yaw_used: float = 0.0  # yaw the last shift turned (rad)
    # how far the compass heading went per commanded shift on this level
    level_first_heading: float = _NAN  # heading at the level's first photo
    level_shift_sum: float = 0.0  # commanded shifts since then, in shot steps
    shift_scale: float = 1.0  # stick duration factor that makes a shift advance one step


@dataclass(frozen=True, kw_only=True, slots=True)
class RecoveryState:
    """The last good estimate, and the search for the markers when they are lost."""

    lost_since_s: float | None = None
    lost_counted: bool = False
    last_good_t_s: float | None = None
    last_good_yaw: float | None = None
    last_distance_m: float = _NAN
    last_heading_error: float = _NAN
    search_origin_yaw: float = 0.0
    search_dir: float = 1.0
    search_steps: int = 0


@dataclass(frozen=True, kw_only=True, slots=True)
class WindState:
    """The mean wind the limit is judged on, and since when it has been above it."""

    mean_m_s: float = _NAN
    t0_s: float | None = None  # first wind sample
    since_s: float | None = None  # above the limit since


@dataclass(frozen=True, kw_only=True, slots=True)
class CrossingState:
    """The balls nearest the counting line (``rounds.near_pair``) in the previous estimate."""

    near_above: float = _NAN  # angle of the nearest ball above the counting line (rad)
    near_below: float = _NAN  # ... and below it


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
    heading_at_shot: float = 0.0
    t_last_photo_s: float = -math.inf
    images: int = 0
    rounds_done: int = 0
    corrections: int = 0
    phase_corrections: int = 0
    lost_events: int = 0
    # balls that crossed the counting line (rounds.near_pair; the orbit's way counts +1),
    # counted from the markers alone: a round count that does not trust the compass
    marker_crossings: int = 0
    land_reason: str = ""
    # what the last step saw and decided (for the flight log)
    decision: str = ""
    estimate: object = None
    alpha: float = _NAN
    y_t: float = _NAN
    baseline: BaselineState = field(default_factory=BaselineState)
    paper: PaperState = field(default_factory=PaperState)
    recovery: RecoveryState = field(default_factory=RecoveryState)
    wind: WindState = field(default_factory=WindState)
    crossing: CrossingState = field(default_factory=CrossingState)
    shoot: ShootState = field(default_factory=ShootState)  # photo checks' coverage (shoot.py)
    marker_map: MarkerMap | None = None  # the balls mapped so far (core/markermap, mapped.py)
    approach_since_s: float | None = None  # the move to the planned standoff began (approach.py)
    drift: DriftMemory | None = None  # the servo's gust drift estimate (core/guidance/drift.py)
    velocity_turn: FrameTurn | None = None  # the servo's command frame (velocity_frame.py)

    @property
    def done(self) -> bool:
        return self.phase in ("landing", "done")


def initial_state(marker_map: MarkerMap | None = None) -> MissionState:
    """The state before the first frame; ``marker_map`` a saved map to go on from (resume:
    io/markermap_io.load_marker_map)."""
    return MissionState(marker_map=marker_map)

"""The mission's side of the photo checks: which sectors of this level hold a good photo, the
round that goes on until they all do, and where each level's photos look.

The runner judges every photo (core/photo_checks.py, app/loop.py) and tells the mission with
:func:`photo_kept`; :func:`coverage_pending` keeps the round going past its heading while a
sector is missing (the servo then shoots only at the missing sectors, :func:`fill_shot`);
:func:`photo_pitch` and :func:`level_params` give each level its band of the object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from orbitscan.core.coverage import next_missing, sectors_covered
from orbitscan.core.mission.params import MissionParams

__all__ = [
    "ShootState",
    "band_in_view",
    "coverage_pending",
    "fill_shot",
    "level_params",
    "photo_kept",
    "photo_pitch",
    "resumed_shoot_state",
    "round_missing",
]

_NAN = float("nan")


@dataclass(frozen=True, kw_only=True, slots=True)
class ShootState:
    """This level's coverage (one flag per sector, sector 0 at ``origin_yaw``) and counts."""

    level: int = 0  # the level the flags belong to (0: none yet)
    origin_yaw: float = _NAN  # ENU heading of this level's sector 0 (its first good photo)
    covered: tuple[bool, ...] = ()
    filling: bool = False  # the round's heading is done; missing sectors are flown again
    fill_shots: int = 0
    first_height_m: float = _NAN  # the first level's height (the levels' plan starts there)
    # where the first level's photos were taken (the vehicle's own estimate, east/north m):
    # the circle an upper level flies again on odometry (odometry_orbit.py)
    orbit_xy: tuple[tuple[float, float], ...] = ()
    odometry_level: int = 0  # the level flown on odometry now (0: none)
    # when the odometry level's orbit last stood on its circle at rest (s): its speed ramps
    # up from there (FramingParams.odometry_ramp_s); NaN: not yet
    odometry_ramp_t_s: float = _NAN
    # heading of this level flown by earlier sorties (rad; app/resume_state.py): the level's
    # start counts it as done, so a resumed sortie flies only the rest of the round
    resume_heading: float = 0.0


def _sectors(params: MissionParams) -> int:
    return params.shots_per_round


def photo_kept(state: ShootState, level: int, yaw: float, params: MissionParams) -> ShootState:
    """The state after a good photo at camera heading ``yaw`` (ENU rad) on ``level``."""
    n = _sectors(params)
    if state.level != level:
        state = replace(state, level=level, origin_yaw=yaw, covered=(False,) * n, filling=False)
    covered = list(state.covered)
    for k in sectors_covered(yaw, state.origin_yaw, n, params.coverage.sector_tolerance):
        covered[k] = True
    return replace(state, covered=tuple(covered))


def resumed_shoot_state(
    *,
    level: int,
    yaws: tuple[float, ...],
    done_heading: float,
    first_height_m: float,
    orbit_xy: tuple[tuple[float, float], ...],
    params: MissionParams,
) -> ShootState:
    """The coverage and the orbit a resumed sortie goes on from: ``level``'s sectors covered
    by the earlier sorties' good photos at vehicle headings ``yaws`` (ENU rad, the level's
    first photo's the origin), the heading of the level already flown, the first level's
    height and photo positions (the circle upper levels fly on odometry).

    >>> import math
    >>> p = MissionParams(shots_per_round=8)
    >>> s = resumed_shoot_state(level=1, yaws=(0.0, math.pi / 4), done_heading=math.pi / 2,
    ...                         first_height_m=4.0, orbit_xy=(), params=p)
    >>> round_missing(s, 1)
    (2, 3, 4, 5, 6, 7)
    """
    state = ShootState(
        first_height_m=first_height_m, orbit_xy=orbit_xy, resume_heading=max(done_heading, 0.0)
    )
    for yaw in yaws:
        state = photo_kept(state, level, yaw, params)
    return state


def round_missing(state: ShootState, level: int) -> tuple[int, ...]:
    """Sectors of ``level`` without a good photo (all of them before the level's first)."""
    if state.level != level:
        return ()
    return tuple(k for k, done in enumerate(state.covered) if not done)


def coverage_pending(
    state: ShootState, level: int, heading_into_level: float, params: MissionParams
) -> bool:
    """True while the level's round must go on for its missing sectors: its heading is done
    (``heading_into_level`` >= the round), a sector lacks a good photo, and the fill has not
    yet turned ``params.coverage.max_fill`` past the round."""
    if not params.coverage.fill_coverage or not heading_into_level >= params.round_angle:
        return False
    if params.round_fraction < 1.0:
        return False  # a partial round covers part of the ring on purpose
    if not round_missing(state, level):
        return False
    return heading_into_level < params.round_angle + params.coverage.max_fill


def fill_shot(
    state: ShootState, yaw: float, yaw_rate: float, t_since_photo_s: float, params: MissionParams
) -> float | None:
    """The delay (s) of the shot due at the next missing sector before the next frame, or
    None: the centre ahead is reached ``ahead / yaw_rate`` from now, and the camera's interval
    since the last photo must have passed."""
    nxt = next_missing(state.covered, yaw, state.origin_yaw)
    if nxt is None:
        return None
    _, ahead = nxt
    wait_heading = max(ahead, 0.0) / yaw_rate if yaw_rate > 1e-6 else math.inf
    wait = max(wait_heading, params.camera.min_photo_interval_s - t_since_photo_s, 0.0)
    timed = params.video_period_s if params.video_period_s is not None else params.control_period_s
    return wait if wait < timed else None


def _ring_levels(params: MissionParams) -> int:
    return params.levels


def level_params(state: ShootState, params: MissionParams) -> MissionParams:
    """The parameters the round's end and the climb see: with a top cap one level more, and
    with a known object height the climb step that puts the top ring at the top band's centre
    (or the cap ``cap_clearance_m`` above the top), from the first level's height."""
    fr = params.framing
    levels = params.levels + (1 if fr.top_cap else 0)
    out = replace(params, levels=levels) if levels != params.levels else params
    if fr.object_height_m is None or fr.photo_pitch != "band" or levels < 2:
        return out
    if params.climb.layer_step_m is not None or not math.isfinite(state.first_height_m):
        return out
    h, n = fr.object_height_m, _ring_levels(params)
    top = h + fr.cap_clearance_m if fr.top_cap else h * (1.0 - 0.5 / n)
    step = (top - state.first_height_m) / (levels - 1)
    if not step > 0:
        return out
    return replace(out, climb=replace(out.climb, layer_step_m=step))


def photo_pitch(
    level: int, height_m: float, axis_distance_m: float, params: MissionParams
) -> float | None:
    """The gimbal pitch (rad, < 0 down) that centres ``level``'s band of the object in the
    photo from ``height_m`` at ``axis_distance_m`` from the object's axis, or None: photos at the
    guidance pitch (one level, no object height, or ``photo_pitch = "guidance"``).

    Ring level ``i`` of ``n`` frames the band ``[(i - 1) h / n, i h / n]`` (aimed at its centre);
    the cap level looks at the middle of the top.

    >>> from orbitscan.core.mission.params import FramingParams
    >>> p = MissionParams(levels=3, framing=FramingParams(object_height_m=18.0))
    >>> round(math.degrees(photo_pitch(1, 6.0, 15.0, p)), 1)  # the lowest band, from 6 m
    -11.3
    """
    fr = params.framing
    levels = params.levels + (1 if fr.top_cap else 0)
    if fr.object_height_m is None or fr.photo_pitch != "band" or levels < 2:
        return None
    if not (math.isfinite(height_m) and math.isfinite(axis_distance_m) and axis_distance_m > 0):
        return None
    h, n = fr.object_height_m, _ring_levels(params)
    aim = h if level > n else h * (level - 0.5) / n
    return -math.atan2(height_m - aim, axis_distance_m)


def band_in_view(
    level: int,
    height_m: float,
    axis_distance_m: float,
    pitch: float,
    vfov: float,
    params: MissionParams,
    margin: float = math.radians(2.0),
) -> bool:
    """True when ``level``'s band of the object (seen on its near face) already lies within
    the vertical field of view ``vfov`` (rad) at gimbal ``pitch``, less ``margin`` each side:
    a photo at the guidance pitch frames it and the gimbal need not tilt.

    >>> from orbitscan.core.mission.params import FramingParams
    >>> p = MissionParams(levels=3, framing=FramingParams(object_height_m=20.0,
    ...                                                     object_half_width_m=2.0))
    >>> band_in_view(1, 6.0, 15.0, math.radians(-22), math.radians(64), p)  # the still's
    True
    >>> band_in_view(3, 17.0, 15.0, math.radians(-50), math.radians(51), p)
    False
    """
    fr = params.framing
    if fr.object_height_m is None:
        return True
    h, n = fr.object_height_m, _ring_levels(params)
    if level > n:
        return False  # the cap looks at the roof
    near = max(axis_distance_m - fr.object_half_width_m, 0.1)
    low = math.atan2(h * (level - 1) / n - height_m, near)
    high = math.atan2(h * level / n - height_m, near)
    half = 0.5 * vfov - margin
    return pitch - half <= low and high <= pitch + half

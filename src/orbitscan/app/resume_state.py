"""Where an interrupted job stands, read back from its run folder, and the mission state a
resumed sortie starts from (``fly --resume``; app/resume.py plans the sortie, app/prepare.py
seeds its state with :func:`seed_mission_state`).

From ``mission.json`` (the job's level and its first photo), ``poses.csv`` (the committed
photos) and ``markers.csv`` (the marker map): the level the sortie goes on with, the heading of
that level already flown, the sectors its good photos cover, the first level's height and
photo positions (the circle the upper levels fly on odometry) and the mapped balls. The
resumed mission is the job's own (all its levels): it starts on the level where the last
sortie stopped, counts that level's flown heading as done, and climbs on to the levels above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.config import FlyConfig, mission_params
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.mission.shoot import resumed_shoot_state
from orbitscan.core.mission.state import MissionState
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.run_folder import read_mission_state

__all__ = ["JobProgress", "job_progress", "seed_mission_state"]

_SAME_LEVEL_M = 1.0  # photos within this height of the first one are the first level's


@dataclass(frozen=True, kw_only=True, slots=True)
class JobProgress:
    """What the earlier sorties of a job flew (angles in rad, ENU; heights in m)."""

    level: int  # the job's level the next sortie flies (1-based; levels + 1: the cap)
    levels_total: int  # ring levels plus the cap
    images: int  # committed photos
    level_images: int  # of them on ``level``
    covered: float  # heading of ``level`` from its first photo to its last, around the object
    step: float  # one planned shot
    yaws: tuple[float, ...]  # the vehicle's heading at each photo of ``level``
    first_height_m: float  # the first level's photo height (NaN: no photo yet)
    orbit_xy: tuple[tuple[float, float], ...]  # the first level's photos (own estimate)
    last: dict[str, Any] | None  # ``level``'s last photo's poses.csv row
    round_closed: bool
    land_reason: str
    sortie: int  # the sorties flown so far
    target_distance_m: float

    @property
    def done_heading(self) -> float:
        """The heading of ``level`` the next sortie counts as flown: up to the last photo and
        one step on, where it takes off and shoots (0 on a level without a photo yet). The
        level's photos are whole steps apart: rounded to them, as the mission counts its own
        (photo k at k - 1 steps), so the last shot falls at the round's end as in one sortie."""
        if not self.level_images:
            return 0.0
        return (round(self.covered / self.step) + 1) * self.step


def _column(rows: list[dict[str, Any]], true: str, est: str) -> np.ndarray:
    """A poses.csv column: the true value where the simulator recorded one, else the estimate."""
    return np.array(
        [r[true] if math.isfinite(float(r[true])) else float(r[est]) for r in rows], float
    )


def job_progress(run_dir: Path, cfg: FlyConfig, centre_xy: np.ndarray) -> JobProgress:
    """The job in ``run_dir`` (flown with ``cfg``, around ``centre_xy``, east/north m) so far;
    ValueError (one line) for a run stopped where a sortie cannot pick it up."""
    run_dir = Path(run_dir)
    state = read_mission_state(run_dir) or {}
    cap = bool(cfg.mission.get("top_cap", False))
    levels_total = int(state.get("levels", cfg.levels)) + int(cap)  # mission.json: the rings
    level = int(state.get("level", 1))
    poses = run_dir / "poses.csv"
    rows = read_poses_csv(poses) if poses.is_file() else []
    first = int(state.get("level_first_image", 1)) if level > 1 else 1
    in_level = rows[first - 1 :]
    if level > 1 and not in_level and not state.get("round_closed"):
        raise ValueError(
            f"--resume {run_dir}: the run stopped in the climb to level {level}, before its "
            "first photo; accepted: a run stopped on a level it had begun"
        )
    step = 2.0 * math.pi / cfg.shots_per_round
    covered = 0.0
    if len(in_level) > 1:
        x = _column(in_level, "true_east_m", "east_m") - float(centre_xy[0])
        y = _column(in_level, "true_north_m", "north_m") - float(centre_xy[1])
        around = np.unwrap(np.arctan2(y, x))
        covered = float(around[-1] - around[0])
    heights = np.array([float(r["rel_alt_m"]) for r in rows], float)
    lowest = [r for r, h in zip(rows, heights, strict=True) if abs(h - heights[0]) < _SAME_LEVEL_M]
    target = state.get("target_distance_m")
    return JobProgress(
        level=level,
        levels_total=levels_total,
        images=len(rows),
        level_images=len(in_level),
        covered=covered,
        step=step,
        yaws=tuple(yaw_from_heading_deg(float(r["flight_heading_deg"])) for r in in_level),
        first_height_m=float(heights[0]) if len(rows) else math.nan,
        orbit_xy=tuple((float(r["east_m"]), float(r["north_m"])) for r in lowest),
        last=in_level[-1] if in_level else None,
        round_closed=bool(state.get("round_closed")),
        land_reason=str(state.get("land_reason", "")),
        sortie=int(state.get("sortie", 1)),
        target_distance_m=float(target) if isinstance(target, int | float) else math.nan,
    )


def seed_mission_state(
    state: MissionState, progress: JobProgress, cfg: FlyConfig, run_dir: Path
) -> MissionState:
    """``state`` (the mission's initial one) on the job's level, that level's flown heading and
    covered sectors, the first level's circle, the levels below counted as rounds, and the
    marker map of ``run_dir/markers.csv`` when the earlier sortie wrote one."""
    params = mission_params(cfg)
    shoot = resumed_shoot_state(
        level=progress.level,
        yaws=progress.yaws,
        done_heading=progress.done_heading,
        first_height_m=progress.first_height_m,
        orbit_xy=progress.orbit_xy,
        params=params,
    )
    out = replace(state, level=progress.level, rounds_done=progress.level - 1, shoot=shoot)
    markers = Path(run_dir) / "markers.csv"
    if markers.is_file():
        from orbitscan.io.markermap_io import load_marker_map

        out = replace(out, marker_map=load_marker_map(markers))
    return out

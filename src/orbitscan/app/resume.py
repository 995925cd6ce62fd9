"""`orbitscan fly --resume RUN`: continue a run after a landing on the battery reserve, an abort
or a killed process, into the same dataset.

The run folder says where the job stands: its config.toml (the job as given), mission.json (the
sortie, level and photos so far, replaced atomically at every photo) and the committed photos in
poses.csv (io/dataset.py; io/dataset_repair.py sets aside what a crash left half-written). The
round's covered part is the heading swept around the object from the level's first photo to its
last; the next sortie takes off where the following photo is due (one heading step on, on the
same distance from the object, the drone put down there after its battery swap), finds the
markers, and flies the rest of the round and its overlap: the mission's ``round_fraction`` and
``overlap`` are what remains. Photo numbers, poses.csv and the side files continue, and the
flight log goes on on one clock, so the run stays one dataset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.config import FlyConfig, load_fly_config
from orbitscan.app.runner import FlightResult, run_flight
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.mission.params import MissionParams
from orbitscan.io.dataset import read_poses_csv
from orbitscan.io.dataset_repair import repair_dataset
from orbitscan.io.run_folder import holds_run, read_mission_state
from orbitscan.sim.scene import Scene, StartPose, load_scene

__all__ = ["ResumePlan", "ResumedScene", "plan_resume", "resume_flight"]

_MIN_FRACTION = 1e-3  # MissionParams wants a positive round fraction: the overlap then flies


@dataclass(frozen=True, kw_only=True)
class ResumedScene(Scene):
    """The run's scene with the drone starting where the resumed sortie takes off (the marker
    layout, the sun and everything else are the scene's own)."""

    resume_start: StartPose | None = None

    @property
    def start(self) -> StartPose:
        return self.resume_start if self.resume_start is not None else super().start


@dataclass(frozen=True, kw_only=True, slots=True)
class ResumePlan:
    """What a resumed sortie flies: its configuration and scene, and the job so far."""

    cfg: FlyConfig
    scene: Scene
    sortie: int  # the number of the sortie about to fly
    images: int  # committed photos in the dataset
    level: int  # the job's level the sortie flies (1-based)
    covered_deg: float  # of that level's round, first photo to last
    round_deg: float  # the level's whole round with its overlap
    remaining_deg: float  # what the sortie flies
    last_reason: str  # why the last sortie ended

    @property
    def closed(self) -> bool:
        return not self.remaining_deg > 0

    def describe(self) -> str:
        return (
            f"sortie {self.sortie} of {self.cfg.out}: {self.images} photos so far, "
            f"{self.covered_deg:.0f} of {self.round_deg:.0f} deg of level {self.level} covered "
            f"(last sortie: {self.last_reason or 'killed'}); flying the remaining "
            f"{self.remaining_deg:.0f} deg"
        )


def _column(rows: list[dict[str, Any]], true: str, est: str) -> np.ndarray:
    """A poses.csv column: the true value where the simulator recorded one, else the estimate."""
    return np.array(
        [r[true] if math.isfinite(float(r[true])) else float(r[est]) for r in rows], float
    )


def plan_resume(
    run_dir: Path, *, faults: tuple[Any, ...] = (), realtime: bool | None = None
) -> ResumePlan:
    """The next sortie of the run in ``run_dir``; ValueError (one line) when there is no run
    to resume there, or nothing left to fly."""
    run_dir = Path(run_dir)
    if not holds_run(run_dir) or not (run_dir / "config.toml").is_file():
        raise ValueError(
            f"--resume {run_dir}: no fly run to resume there (no flight log, photos and "
            "config.toml); accepted: the run folder of an earlier `orbitscan fly`"
        )
    repair_dataset(run_dir)
    cfg = load_fly_config(run_dir / "config.toml")
    scene = load_scene(cfg.scene)
    state = read_mission_state(run_dir) or {}
    levels = int(state.get("levels", cfg.levels))
    level = int(state.get("level", 1))
    poses = run_dir / "poses.csv"
    rows = read_poses_csv(poses) if poses.is_file() else []
    first = int(state.get("level_first_image", 1))
    in_level = rows[first - 1 :] if level > 1 else rows
    defaults = MissionParams()
    overlap = float(cfg.mission.get("overlap", defaults.overlap))
    fraction = float(cfg.mission.get("round_fraction", defaults.round_fraction))
    round_rad = 2.0 * math.pi * fraction + overlap
    step = 2.0 * math.pi / cfg.shots_per_round
    if level < levels and not state.get("round_closed"):
        raise ValueError(
            f"--resume {run_dir}: the run stopped on level {level} of {levels}; resuming below "
            "the last level is not supported yet; accepted: a run stopped on its last level"
        )
    start = scene.start
    covered = 0.0
    remaining = round_rad
    if in_level:
        centre = np.asarray(scene.object_centre_in_world, float)[:2]
        x = _column(in_level, "true_east_m", "east_m") - centre[0]
        y = _column(in_level, "true_north_m", "north_m") - centre[1]
        around = np.unwrap(np.arctan2(y, x))
        covered = float(around[-1] - around[0])
        remaining = round_rad - covered - step
        if state.get("round_closed"):
            remaining = 0.0
        heading = _column(in_level[-1:], "true_heading_deg", "heading_deg")[0]
        a, r = float(around[-1]) + step, float(np.hypot(x[-1], y[-1]))
        last = in_level[-1]
        start = StartPose(
            position_in_world=np.array(
                [centre[0] + r * math.cos(a), centre[1] + r * math.sin(a), start.height_m]
            ),
            yaw=yaw_from_heading_deg(float(heading)) + step,
            gimbal_pitch=start.gimbal_pitch
            if level == 1
            else math.radians(float(last["gimbal_pitch_deg"])),
            height_m=start.height_m if level == 1 else float(last["rel_alt_m"]),
        )
    resumed_fraction = max(_MIN_FRACTION, (remaining - overlap) / (2.0 * math.pi))
    resumed_overlap = max(0.0, remaining - 2.0 * math.pi * resumed_fraction)
    new_cfg = replace(
        cfg,
        out=run_dir,
        run_folder="resume",
        levels=1,
        faults=tuple(faults),
        realtime=cfg.realtime if realtime is None else realtime,
        mission={**cfg.mission, "round_fraction": resumed_fraction, "overlap": resumed_overlap},
    )
    new_scene = ResumedScene(
        config=scene.config, source=scene.source, base_dir=scene.base_dir, resume_start=start
    )
    return ResumePlan(
        cfg=new_cfg,
        scene=new_scene,
        sortie=int(state.get("sortie", 1)) + 1,
        images=len(rows),
        level=level,
        covered_deg=math.degrees(covered),
        round_deg=math.degrees(round_rad),
        remaining_deg=math.degrees(max(remaining, 0.0)),
        last_reason=str(state.get("land_reason", "")),
    )


async def resume_flight(plan: ResumePlan, **kwargs: Any) -> FlightResult:
    """Fly the sortie of ``plan`` (:func:`plan_resume`); ``kwargs`` go to :func:`run_flight`.
    A plan whose round is closed is refused (nothing to fly)."""
    if plan.closed:
        raise ValueError(
            f"--resume {plan.cfg.out}: the round is already closed ({plan.images} photos over "
            f"{plan.covered_deg:.0f} of {plan.round_deg:.0f} deg); nothing to fly"
        )
    return await run_flight(plan.cfg, scene=plan.scene, **kwargs)

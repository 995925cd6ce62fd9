"""`orbitscan fly --resume RUN`: continue a run after a landing on the battery reserve, an abort
or a killed process, into the same dataset.

The run folder says where the job stands: its config.toml (the job as given), mission.json (the
sortie, level and photos so far, replaced atomically at every photo) and the committed photos in
poses.csv (io/dataset.py; io/dataset_repair.py sets aside what a crash left half-written). The
round's covered part is the heading swept around the object from the level's first photo to its
last; the next sortie takes off where the following photo is due (one heading step on, on the
same distance from the object and the level's height, the drone put down there after its
battery swap), finds the markers, and flies the rest of the level's round and its overlap, then
the levels above: the mission starts on the job's level with that level's flown heading, its
covered sectors and the marker map seeded (app/resume_state.py). Photo numbers, poses.csv and the side files continue, and the
flight log goes on on one clock, so the run stays one dataset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.app.config import FlyConfig, load_fly_config
from orbitscan.app.resume_state import job_progress
from orbitscan.app.runner import FlightResult, run_flight
from orbitscan.core.frames import yaw_from_heading_deg
from orbitscan.core.mission.params import MissionParams
from orbitscan.io.dataset_repair import repair_dataset
from orbitscan.io.run_folder import holds_run
from orbitscan.sim.scene import Scene, StartPose, load_scene

__all__ = ["ResumePlan", "ResumedScene", "plan_resume", "resume_flight"]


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
    level: int  # the job's level the sortie starts on (1-based; levels + 1: the cap)
    levels_total: int  # the job's levels, the cap counted
    covered_deg: float  # of that level's round, first photo to last
    round_deg: float  # the level's whole round with its overlap
    remaining_deg: float  # what the sortie flies: the rest of its level, the levels above
    last_reason: str  # why the last sortie ended

    @property
    def closed(self) -> bool:
        return not self.remaining_deg > 0

    def describe(self) -> str:
        return (
            f"sortie {self.sortie} of {self.cfg.out}: {self.images} photos so far, "
            f"{self.covered_deg:.0f} of {self.round_deg:.0f} deg of level {self.level} of "
            f"{self.levels_total} covered (last sortie: {self.last_reason or 'killed'}); flying "
            f"the remaining {self.remaining_deg:.0f} deg"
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
    centre = np.asarray(scene.object_centre_in_world, float)[:2]
    job = job_progress(run_dir, cfg, centre)
    defaults = MissionParams()
    overlap = float(cfg.mission.get("overlap", defaults.overlap))
    fraction = float(cfg.mission.get("round_fraction", defaults.round_fraction))
    round_rad = 2.0 * math.pi * fraction + overlap
    remaining = 0.0 if job.round_closed else max(round_rad - job.done_heading, 0.0)
    above = 0 if job.round_closed else job.levels_total - job.level
    start = scene.start
    last = job.last
    if last is not None:
        # one step on from the level's last photo, at its distance from the object
        x = _value(last, "true_east_m", "east_m") - centre[0]
        y = _value(last, "true_north_m", "north_m") - centre[1]
        a, r = math.atan2(y, x) + job.step, math.hypot(x, y)
        upper = job.level > 1
        start = StartPose(
            position_in_world=np.array(
                [centre[0] + r * math.cos(a), centre[1] + r * math.sin(a), start.height_m]
            ),
            yaw=yaw_from_heading_deg(_value(last, "true_heading_deg", "heading_deg")) + job.step,
            gimbal_pitch=math.radians(float(last["gimbal_pitch_deg"]))
            if upper
            else start.gimbal_pitch,
            height_m=float(last["rel_alt_m"]) if upper else start.height_m,
        )
    new_cfg = replace(
        cfg,
        out=run_dir,
        run_folder="resume",
        faults=tuple(faults),
        realtime=cfg.realtime if realtime is None else realtime,
    )
    new_scene = ResumedScene(
        config=scene.config, source=scene.source, base_dir=scene.base_dir, resume_start=start
    )
    return ResumePlan(
        cfg=new_cfg,
        scene=new_scene,
        sortie=job.sortie + 1,
        images=job.images,
        level=job.level,
        levels_total=job.levels_total,
        covered_deg=math.degrees(job.covered),
        round_deg=math.degrees(round_rad),
        remaining_deg=math.degrees(remaining + above * round_rad),
        last_reason=job.land_reason,
    )


def _value(row: dict[str, Any], true: str, est: str) -> float:
    """A poses.csv value: the true one where the simulator recorded it, else the estimate."""
    v = float(row[true])
    return v if math.isfinite(v) else float(row[est])


async def resume_flight(plan: ResumePlan, **kwargs: Any) -> FlightResult:
    """Fly the sortie of ``plan`` (:func:`plan_resume`); ``kwargs`` go to :func:`run_flight`.
    A plan whose round is closed is refused (nothing to fly)."""
    if plan.closed:
        raise ValueError(
            f"--resume {plan.cfg.out}: the round is already closed ({plan.images} photos over "
            f"{plan.covered_deg:.0f} of {plan.round_deg:.0f} deg); nothing to fly"
        )
    return await run_flight(plan.cfg, scene=plan.scene, **kwargs)

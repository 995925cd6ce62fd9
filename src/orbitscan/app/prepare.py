"""Before anything flies: the scene, camera, marker calibration file, run folder and vehicle."""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from orbitscan.app.config import FlyConfig
from orbitscan.app.record import FlightRecord
from orbitscan.app.writer import make_writer
from orbitscan.core.camera import CameraSpec
from orbitscan.core.mission.params import MissionParams
from orbitscan.core.planning.budget import BudgetParams, SortiePlan, plan_sorties
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import FlightLog, last_time
from orbitscan.io.run_folder import clear_previous_run as clear_previous_run_files
from orbitscan.io.run_folder import describe_run, holds_run, read_mission_state
from orbitscan.vehicles.base import Vehicle

__all__ = [
    "RUN_FOLDERS",
    "RUN_OUTPUTS",
    "battery_plan",
    "open_run_folder",
    "open_sim_vehicle",
    "plan_at_takeoff",
    "prepare_flight",
    "takeoff_charge",
]

log = logging.getLogger(__name__)

# what a flight writes into its run folder (replaced when a later flight uses the folder)
RUN_OUTPUTS = (
    "flight.jsonl",
    "poses.csv",
    "geo.txt",
    "reference.csv",
    "report.html",
    "config.toml",
    "calibration.json",
    "mission.json",
    "markers.csv",  # the marker map (core/markermap; written by app/summary.py)
)
# ... and its folders, with what was built from its photos (colmap/, model/: the models)
RUN_FOLDERS = ("images", "colmap_priors", "plots", "truth", "colmap", "model", "orphans")
# sorties of one job flown into the same folder: their logs are on one clock, this far apart
SORTIE_GAP_S = 1.0


def open_sim_vehicle(cfg: FlyConfig, scene: Any) -> Vehicle:
    """The simulated drone a flight of ``cfg`` uses on ``scene`` when no vehicle is given;
    with ``cfg.faults`` the simulator injects them (vehicles/sim_faults.py)."""
    kwargs: dict[str, Any] = {
        "seed": cfg.seed,
        "realtime": cfg.realtime,
        "video_size": cfg.video_size,
        # --images: "low" stills at the video size, "none" not rendered (vehicles/sim.py)
        "still_size": cfg.video_size if cfg.images == "low" else cfg.still_size,
        "render_stills": cfg.images != "none",
        "fast_frames": cfg.render == "fast",  # no shadows, no anti-aliasing (SimWorld.render)
    }
    if cfg.faults:
        from orbitscan.vehicles.sim_faults import FaultySimVehicle

        return FaultySimVehicle(scene, faults=cfg.faults, **kwargs)
    from orbitscan.vehicles.sim import SimVehicle

    return SimVehicle(scene, **kwargs)


def battery_plan(
    cfg: FlyConfig,
    camera: CameraSpec,
    height_m: float,
    params: BudgetParams | None = None,
    *,
    charge: float | None = None,
) -> SortiePlan:
    """How many batteries the flight of ``cfg`` needs with ``camera``'s drone, and where each
    sortie ends (core/planning/budget.py), before take-off; ``height_m`` is the orbit's first
    height (take-off and landing). The first battery holds ``charge`` (fraction; None: what the
    simulator's faults leave at take-off, else full). A resumed run
    (``cfg.run_folder == "resume"``) counts only what is left of the job."""
    p = params or BudgetParams()
    defaults = MissionParams()
    overlap = float(cfg.mission.get("overlap", defaults.overlap))
    fraction = float(cfg.mission.get("round_fraction", defaults.round_fraction))
    reserve = float(cfg.mission.get("battery_reserve", defaults.safety.battery_reserve))
    margin = float(cfg.mission.get("interval_margin", defaults.servo.interval_margin))
    round_rad = 2.0 * math.pi * fraction + overlap
    photos = round(cfg.shots_per_round * round_rad / (2.0 * math.pi)) + 1
    period = camera.min_photo_interval_s * (1.0 + margin)
    if cfg.controller == "paper":  # stop and go: the drone stops and settles for each photo
        period = camera.min_photo_interval_s + p.photo_stop_s
    overhead = height_m / p.climb_m_s + height_m / p.descent_m_s + p.setup_s
    levels = cfg.levels + int(bool(cfg.mission.get("top_cap", False)))
    return plan_sorties(
        photos_per_level=photos,
        levels=levels,
        photo_period_s=period,
        round_deg=math.degrees(round_rad),
        spec=camera,
        reserve=reserve,
        overhead_s=overhead,
        climb_s=p.setup_s,
        charge=takeoff_charge(cfg.faults) if charge is None else charge,
        first_photo=min(_photos_done(cfg, photos), photos * levels) + 1,
        params=p,
    )


def takeoff_charge(faults: tuple[Any, ...]) -> float:
    """The charge the simulated battery holds at take-off: a ``battery@PCT`` fault without a
    time sets it (vehicles/sim_faults.py); else full.

    >>> from orbitscan.app.faults import parse_faults
    >>> takeoff_charge(parse_faults(["battery@25"])), takeoff_charge(parse_faults(["battery@25:9"]))
    (0.25, 1.0)
    """
    at_start = [
        float(f.battery_frac)
        for f in faults
        if getattr(f, "kind", "") == "battery" and f.t_s == 0 and f.battery_frac is not None
    ]
    return max(min([1.0, *at_start]), 1e-3)


def _photos_done(cfg: FlyConfig, photos_per_level: int) -> int:
    """The job's photos a resumed run has flown: whole levels below its level (planned
    photos) and that level's photos so far (0 for a new run)."""
    if cfg.run_folder != "resume":
        return 0
    from orbitscan.io.dataset_repair import committed_images

    state = read_mission_state(Path(cfg.out)) or {}
    level = int(state.get("level", 1))
    first = int(state.get("level_first_image", 1))
    on_level = len(committed_images(Path(cfg.out))) - first + 1 if level > 1 else None
    if on_level is None:
        on_level = len(committed_images(Path(cfg.out)))
    return (level - 1) * photos_per_level + max(on_level, 0)


def plan_at_takeoff(rec: FlightRecord, charge: float, t_s: float) -> None:
    """The battery plan again on the charge the vehicle reports at take-off, when it is not
    full (logged as an event and shown as a warning line)."""
    if not (math.isfinite(charge) and 0 < charge < 1.0 - 1e-6):
        return
    plan = battery_plan(rec.cfg, rec.camera, float(rec.scene.start.height_m), charge=charge)
    before = rec.battery_plan
    rec.battery_plan = plan
    rec.log.write(
        "event", t_s, message="battery plan", charge=charge, batteries=plan.batteries,
        text=plan.describe(),
    )  # fmt: skip
    if before is None or before.batteries != plan.batteries:
        log.warning("battery plan at take-off (%.0f %% charge): %s", 100 * charge, plan.describe())


def open_run_folder(run_dir: Path, mode: str) -> None:
    """Make ``run_dir`` ready for a flight: ``"replace"`` an earlier run in it (its photos, log,
    side files and reconstruction), refuse one (``"new"``: ValueError naming the ways on), or
    keep it to continue (``"resume"``)."""
    run_dir = Path(run_dir)
    if mode == "resume":
        if not holds_run(run_dir):
            raise ValueError(f"--resume {run_dir}: no run to resume there; accepted: a run folder")
        return
    if mode == "new" and holds_run(run_dir):
        raise ValueError(
            f"--out {run_dir} holds an earlier run ({describe_run(run_dir)}); accepted: a new "
            "folder, --resume to continue that run, or --overwrite to replace it"
        )
    run_dir.mkdir(parents=True, exist_ok=True)
    # flying into the folder of an earlier run replaces that run (never other files)
    clear_previous_run_files(run_dir, files=RUN_OUTPUTS, folders=RUN_FOLDERS)


def prepare_flight(
    cfg: FlyConfig,
    *,
    vehicle: Vehicle | None,
    scene: Any,
    calibration: str | Path | None,
) -> FlightRecord:
    """Load what the flight needs and open its outputs; a bad input fails here, on the ground.

    ``scene`` None loads ``cfg.scene``; ``vehicle`` None opens the simulator on it (and the
    record owns it); ``calibration`` is a marker calibration file read now. A resumed run
    (``cfg.run_folder == "resume"``) keeps its folder and, given no file, flies with the
    marker calibration it saved.
    """
    from orbitscan.sim.scene import load_scene

    scene = scene if scene is not None else load_scene(cfg.scene)
    camera = find_camera(scene.camera)
    run_dir = Path(cfg.out)
    resume = cfg.run_folder == "resume"
    if resume and calibration is None and (run_dir / "calibration.json").is_file():
        calibration = run_dir / "calibration.json"
    preloaded = None
    if calibration is not None:  # a bad file fails here, before anything flies
        from orbitscan.io.calibration import load_calibration

        preloaded = load_calibration(calibration)
    open_run_folder(run_dir, cfg.run_folder)
    t_offset = 0.0
    if resume:
        # the sorties of one job share the log's clock: this one starts after the last
        t_offset = float(last_time(run_dir / "flight.jsonl") or 0.0) + SORTIE_GAP_S
    veh: Vehicle = vehicle if vehicle is not None else open_sim_vehicle(cfg, scene)
    flog = FlightLog(run_dir / "flight.jsonl", t_offset_s=t_offset)
    writer = make_writer(run_dir, camera, scene.geodetic_origin, t_offset_s=t_offset,
                         images=cfg.images != "none")  # fmt: skip
    rec = FlightRecord(
        cfg=cfg,
        scene=scene,
        camera=camera,
        run_dir=run_dir,
        vehicle=veh,
        own_vehicle=vehicle is None,
        log=flog,
        writer=writer,
        calibration=preloaded,
    )
    rec.battery_plan = battery_plan(cfg, camera, float(scene.start.height_m))
    if resume:
        _continue_job(rec)
    return rec


def _continue_job(rec: FlightRecord) -> None:
    """A resumed sortie's place in the job: its number, the photos before it, and the mission
    state it goes on from (its level, that level's flown heading and covered sectors, the first
    level's circle, the marker map: app/resume_state.py)."""
    import numpy as np

    from orbitscan.app.resume_state import job_progress, seed_mission_state
    from orbitscan.io.flightlog import read_flight_log

    centre = np.asarray(rec.scene.object_centre_in_world, float)[:2]
    job = job_progress(rec.run_dir, rec.cfg, centre)
    rec.sortie = job.sortie + 1
    rec.images_before = job.images
    rec.resumed_level = job.level
    before = read_mission_state(rec.run_dir) or {}
    rec.level_first_image = int(before.get("level_first_image", 1))
    rec.state = seed_mission_state(rec.state, job, rec.cfg, rec.run_dir)
    rec.earlier_checks = [
        r for r in read_flight_log(rec.run_dir / "flight.jsonl") if r.get("kind") == "photo_check"
    ]
    target = job.target_distance_m
    if math.isfinite(target) and target > 0:
        # hold the orbit the earlier sortie flew, not the distance at the resume point (the
        # drone put down there is centimetres off it, and the photos' scale would change)
        b = replace(rec.state.baseline, target_distance_m=target)
        rec.state = replace(rec.state, baseline=b)
    rec.log.write(
        "event",
        0.0,
        message="resume",
        sortie=rec.sortie,
        images_before=rec.images_before,
        level=job.level,
        level_done_deg=math.degrees(job.done_heading),
        sectors_covered=sum(rec.state.shoot.covered),
        marker_map=rec.state.marker_map is not None,
        start_position=rec.scene.start.position_in_world,
        start_yaw=rec.scene.start.yaw,
        target_distance_m=rec.state.baseline.target_distance_m,
    )

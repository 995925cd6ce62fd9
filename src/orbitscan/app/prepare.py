"""Before anything flies: the scene, camera, marker calibration file, run folder and vehicle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from orbitscan.app.config import FlyConfig
from orbitscan.app.record import FlightRecord
from orbitscan.app.writer import make_writer
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import FlightLog
from orbitscan.io.run_folder import clear_previous_run as clear_previous_run_files
from orbitscan.vehicles.base import Vehicle

__all__ = ["RUN_FOLDERS", "RUN_OUTPUTS", "open_sim_vehicle", "prepare_flight"]

# what a flight writes into its run folder (replaced when a later flight uses the folder)
RUN_OUTPUTS = (
    "flight.jsonl",
    "poses.csv",
    "geo.txt",
    "reference.csv",
    "report.html",
    "config.toml",
    "calibration.json",
)
RUN_FOLDERS = ("images", "colmap_priors", "plots", "truth")


def open_sim_vehicle(cfg: FlyConfig, scene: Any) -> Vehicle:
    """The simulated drone a flight of ``cfg`` uses on ``scene`` when no vehicle is given."""
    from orbitscan.vehicles.sim import SimVehicle

    return SimVehicle(
        scene,
        seed=cfg.seed,
        realtime=cfg.realtime,
        video_size=cfg.video_size,
        still_size=cfg.still_size,
    )


def prepare_flight(
    cfg: FlyConfig,
    *,
    vehicle: Vehicle | None,
    scene: Any,
    calibration: str | Path | None,
) -> FlightRecord:
    """Load what the flight needs and open its outputs; a bad input fails here, on the ground.

    ``scene`` None loads ``cfg.scene``; ``vehicle`` None opens the simulator on it (and the
    record owns it); ``calibration`` is a marker calibration file read now.
    """
    from orbitscan.sim.scene import load_scene

    scene = scene if scene is not None else load_scene(cfg.scene)
    camera = find_camera(scene.camera)
    preloaded = None
    if calibration is not None:  # a bad file fails here, before anything flies
        from orbitscan.io.calibration import load_calibration

        preloaded = load_calibration(calibration)
    run_dir = Path(cfg.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    _clear_previous_run(run_dir)
    veh: Vehicle = vehicle if vehicle is not None else open_sim_vehicle(cfg, scene)
    flog = FlightLog(run_dir / "flight.jsonl")
    writer = make_writer(run_dir, camera, scene.geodetic_origin)
    return FlightRecord(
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


def _clear_previous_run(run_dir: Path) -> None:
    """Flying into the folder of an earlier run replaces that run (never other files)."""
    clear_previous_run_files(run_dir, files=RUN_OUTPUTS, folders=RUN_FOLDERS)

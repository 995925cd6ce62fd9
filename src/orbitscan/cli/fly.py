"""`orbitscan fly`: the marker-guided orbit, end to end (simulator by default)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import typer

from orbitscan.cli.common import (
    FORCE_OPTION,
    GEOFENCE_OPTION,
    MAX_SEED,
    SIGNING_KEY_OPTION,
    STILLS_FROM_VIDEO_OPTION,
    SYSTEM_ID_OPTION,
    MavlinkFlags,
    check_count,
    check_file_numbers,
    err_console,
    print_json,
    status_bar,
)

_CAMERA_HEIGHT_HELP = (
    "The camera's height above the ground with the drone standing on it (m, 0-3): the balls "
    "are cast to the ground from the reported height plus this. Default: the simulator's "
    "airframe; over MAVLink 0, with a warning."
)


def fly(
    scene: str | None = typer.Option(
        None, "--scene", help="Scene TOML file or shipped scene name."
    ),
    config: Path | None = typer.Option(None, "--config", help="Fly configuration TOML file."),
    controller: str | None = typer.Option(
        None, "--controller", help="paper | servo (default servo)."
    ),
    levels: int | None = typer.Option(None, "--levels", help="Number of orbit levels (default 1)."),
    shots: int | None = typer.Option(None, "--shots", help="Photos per round (default 48)."),
    step_deg: float | None = typer.Option(
        None, "--step-deg", help="Heading step between photos (deg)."
    ),
    side_overlap: float | None = typer.Option(
        None,
        "--side-overlap",
        help="Photos per round for this side overlap (0-1) at the start distance to the markers.",
    ),
    standoff: float | None = typer.Option(
        None,
        "--standoff",
        help="Orbit this far from the ring of balls (m, measured by the markers; the drone moves "
        "there before the first photo). Default: the distance at the start pose.",
    ),
    camera_height_landed: float | None = typer.Option(
        None, "--camera-height-landed", help=_CAMERA_HEIGHT_HELP
    ),
    out: str | None = typer.Option(None, "--out", help="Run folder (default runs/fly)."),
    realtime: bool = typer.Option(False, "--realtime", help="Run the simulator in real time."),
    analysis_latency: float | None = typer.Option(
        None, "--analysis-latency", help="Seconds of vehicle time spent analysing each frame."
    ),
    seed: int | None = typer.Option(None, "--seed", help="Random seed of the simulator."),
    detector: str | None = typer.Option(None, "--detector", help="default | paper | truth."),
    images: str | None = typer.Option(None, "--images", help="Stills kept: full, low, none."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    connect: str | None = typer.Option(
        None,
        "--connect",
        help="Fly a MAVLink drone at this URL (udpin://0.0.0.0:14540) instead of the simulator; "
        "the scene then only describes the start pose, markers and camera.",
    ),
    video: str | None = typer.Option(
        None, "--video", help="Video stream URL of the MAVLink drone (cv2.VideoCapture)."
    ),
    stills_from_video: bool = STILLS_FROM_VIDEO_OPTION,
    force: list[str] | None = FORCE_OPTION,
    system_id: int | None = SYSTEM_ID_OPTION,
    geofence: str | None = GEOFENCE_OPTION,
    signing_key: str | None = SIGNING_KEY_OPTION,
    calibration: Path | None = typer.Option(
        None,
        "--calibration",
        help="Marker calibration file (from `orbitscan detect`); needed with --connect.",
    ),
    resume: Path | None = typer.Option(
        None, "--resume", help="Continue this run (after a battery landing, abort, kill)."
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an earlier run in --out (photos, log, model)."
    ),
    fault: list[str] | None = typer.Option(
        None,
        "--fault",
        help="Simulator fault KIND@WHEN (repeatable): blur-photo@N, dark-photo@N, battery@PCT "
        "or battery@PCT:T, markers-hidden@T1-T2, gust@T, kill@T (T: seconds of vehicle time), "
        "compass-bias@DEG (a constant compass bias from take-off), compass-drift@DEG (a compass "
        "bias running on by DEG a minute).",
    ),
) -> None:
    """Calibrate the marker colour, take off to the start pose, fly the orbit, land."""
    from orbitscan.app.fly import fly as run

    flags = dict(scene=scene, controller=controller, levels=levels, shots=shots,
                 step_deg=step_deg, side_overlap=side_overlap, standoff=standoff,
                 camera_height_landed=camera_height_landed, out=out,
                 analysis_latency_s=analysis_latency, seed=seed, detector=detector,
                 images=images)  # fmt: skip
    _check_run_flags(resume, overwrite, fault or [], connect, {**flags, "config": config})
    link = MavlinkFlags(connect=connect, video_url=video, stills_from_video=stills_from_video,
                        force=tuple(force or ()), system_id=system_id, geofence=geofence,
                        video_flag="--video", signing_key=signing_key)  # fmt: skip
    _check_flags(shots=shots, step_deg=step_deg, side_overlap=side_overlap,
                 calibration=calibration, seed=seed)  # fmt: skip
    check_file_numbers(config, what="config file")
    check_file_numbers(calibration, what="calibration file")
    cfg, the_scene = _job(
        resume, overwrite, fault or [], config, {**flags, "realtime": realtime or None}
    )
    with _progress_bar(cfg.levels, transient=json_out) as progress:
        if connect is None:
            result = run(cfg, scene=the_scene, progress=progress, calibration=calibration)
        else:
            result = asyncio.run(_fly_mavlink(
                cfg, link, calibration=calibration, progress=progress, scene=the_scene))  # fmt: skip
    if json_out:
        print_json(result.summary)
    else:
        _print_summary(result.summary)


def _check_run_flags(
    resume: Path | None,
    overwrite: bool,
    faults: list[str],
    connect: str | None,
    given: dict[str, Any],
) -> None:
    """--resume, --overwrite and --fault against each other and the rest (one line each)."""
    from orbitscan.app.faults import parse_faults

    parse_faults(faults)  # a bad spec fails here, with its one line
    if faults and connect is not None:
        raise ValueError(
            "--fault is injected by the simulator; accepted: --fault without --connect"
        )
    if resume is None:
        return
    if overwrite:
        raise ValueError("--resume continues a run and --overwrite replaces it; give one of them")
    names = {"analysis_latency_s": "analysis_latency"}
    clash = [
        "--" + names.get(k, k).replace("_", "-") for k, value in given.items() if value is not None
    ]
    if clash:
        raise ValueError(
            f"--resume flies the run's own configuration, not {', '.join(clash)}; accepted "
            "with --resume: --fault, --json, --realtime, --calibration, --connect"
        )


def _job(
    resume: Path | None,
    overwrite: bool,
    faults: list[str],
    config: Path | None,
    flags: dict[str, Any],
) -> tuple[Any, Any]:
    """The flight's configuration and scene: a new run (refused on an earlier run in --out
    unless --overwrite), or the next sortie of --resume's; the battery plan is printed."""
    from dataclasses import replace

    from orbitscan.app.config import load_fly_config
    from orbitscan.app.faults import parse_faults
    from orbitscan.app.prepare import battery_plan, open_run_folder
    from orbitscan.io.cameras import find_camera
    from orbitscan.sim.scene import load_scene

    if resume is not None:
        from orbitscan.app.resume import plan_resume

        _check_resumable(resume)
        plan = plan_resume(resume, faults=parse_faults(faults), realtime=flags["realtime"])
        if plan.closed:
            raise ValueError(
                f"--resume {resume}: the round is already closed ({plan.images} photos, "
                f"{plan.covered_deg:.0f} of {plan.round_deg:.0f} deg); nothing to fly"
            )
        err_console.print(f"resume: {plan.describe()}")
        cfg, scene = plan.cfg, plan.scene
    else:
        cfg = load_fly_config(config, **flags)
        check_file_numbers(cfg.scene, what="scene file")
        cfg = replace(
            cfg, faults=parse_faults(faults), run_folder="replace" if overwrite else "new"
        )
        if not overwrite:
            open_run_folder(cfg.out, "new")  # refused on the ground, before the bar
        scene = load_scene(cfg.scene)
    plan_b = battery_plan(cfg, find_camera(scene.camera), float(scene.start.height_m))
    err_console.print(f"battery plan: {plan_b.describe()}")
    return cfg, scene


def _check_resumable(run_dir: Path) -> None:
    """A run that kept no photos (``images = "none"``) has no dataset to continue: refused
    before the resume's repair would drop its poses.csv rows (they have no JPEG)."""
    import tomllib

    try:
        doc = tomllib.loads((Path(run_dir) / "config.toml").read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return  # the resume itself says what is wrong with the folder
    if doc.get("images") == "none":
        raise ValueError(
            f"--resume {run_dir}: that run kept no photos (images none), so there is no "
            "dataset to continue; accepted: a run flown with --images full or low"
        )


def _check_flags(
    *,
    shots: int | None,
    step_deg: float | None,
    side_overlap: float | None,
    calibration: Path | None,
    seed: int | None,
) -> None:
    """The flag combinations the configuration cannot judge (one line each, exit code 2); the
    MAVLink flags are judged by :class:`~orbitscan.cli.common.MavlinkFlags`."""
    spacing = [
        n
        for n, v in (("--shots", shots), ("--step-deg", step_deg), ("--side-overlap", side_overlap))
        if v is not None
    ]
    if len(spacing) > 1:
        raise ValueError(
            f"give one of --shots, --step-deg and --side-overlap, not {' and '.join(spacing)}"
        )
    check_count(seed, what="--seed", lo=0, hi=MAX_SEED)
    if calibration is not None and not calibration.is_file():
        raise ValueError(f"--calibration {calibration}: no such file")


@contextlib.contextmanager
def _progress_bar(levels: int, *, transient: bool) -> Iterator[Callable[[dict[str, Any]], None]]:
    """The fly bar (:func:`~orbitscan.cli.common.status_bar`, rounds of ``levels``); yields the
    runner's ``progress`` callback that updates it."""
    with status_bar("fly", transient=transient) as show:

        def progress(p: dict[str, Any]) -> None:
            show(
                f"round {p['rounds']:.2f}/{p['levels']}  images {p['images']}  "
                f"battery {p['battery']:.0%}  {p['phase']}",
                completed=min(float(p["rounds"]), float(levels)),
                total=float(levels),
            )

        yield progress


def _print_summary(s: dict[str, Any]) -> None:
    err_console.print(
        f"{s['images']} images, {s['rounds']} round(s), {s['duration_s']:.0f} s flight, "
        f"radial error RMS {s.get('radial_error_rms_pct', float('nan')):.2f} %, "
        f"heading RMS {s.get('heading_error_rms_deg', float('nan')):.2f} deg, "
        f"landed={s['landed']} -> {s['run_dir']}"
    )


async def _fly_mavlink(
    cfg: Any,
    link: MavlinkFlags,
    *,
    calibration: Path | None,
    progress: Any,
    scene: Any = None,
) -> Any:
    """Connect to the MAVLink drone, check it, fly the mission on it, close the link."""
    from orbitscan.app.mavlink_flight import fly_mavlink
    from orbitscan.sim.scene import load_scene

    assert link.connect is not None  # only called with --connect
    scene = scene if scene is not None else load_scene(cfg.scene)
    return await fly_mavlink(
        cfg, link.connect, params=link.params(scene.camera), scene=scene,
        calibration=calibration, progress=progress, force=link.force, report=lambda r: err_console.print(r.line, markup=False, soft_wrap=True),
    )  # fmt: skip


def register(app: typer.Typer) -> None:
    app.command("fly")(fly)

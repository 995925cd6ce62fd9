"""`orbitscan track`: follow a moving car with the drone and keep it centred (the simulator,
or a MAVLink drone with ``--connect``)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import typer
from rich.progress import BarColumn, Progress, TaskID, TextColumn

from orbitscan.cli.common import check_file_numbers, check_number, err_console, print_json


def track(
    scene: str | None = typer.Option(None, "--scene", help="Scene TOML file or shipped name."),
    route: str = typer.Option(
        "block", "--route", help="Route TOML file or shipped name (block, uturn, mixed, short)."
    ),
    height: float = typer.Option(30.0, "--height", help="Flying height above ground (m)."),
    speed: float = typer.Option(8.0, "--speed", help="follow: the drone's fixed speed (m/s)."),
    mode: str = typer.Option("follow", "--mode", help="follow | standoff."),
    standoff: float | None = typer.Option(
        None,
        "--standoff",
        help="standoff: horizontal distance behind the car (m; default the height).",
    ),
    out: str = typer.Option("runs/track", "--out", help="Run folder."),
    seed: int = typer.Option(0, "--seed", help="Random seed of the simulator."),
    video: str = typer.Option("640x480", "--video", help="Video stream size WxH."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    connect: str | None = typer.Option(
        None,
        "--connect",
        help="Track with a MAVLink drone at this URL (udpin://0.0.0.0:14540) instead of the "
        "simulator; the scene then only names the camera, --route only the report's route.",
    ),
    video_url: str | None = typer.Option(
        None, "--video-url", help="MAVLink: the drone's video stream URL (cv2.VideoCapture)."
    ),
    stills_from_video: bool = typer.Option(
        False, "--stills-from-video", help="MAVLink: photos are the newest video frame."
    ),
    force: list[str] | None = typer.Option(
        None, "--force", help="MAVLink: fly despite this failed pre-flight check (repeatable)."
    ),
    system_id: int | None = typer.Option(
        None, "--system-id", help="MAVLink: only the autopilot of this system id (1-255)."
    ),
    geofence: str | None = typer.Option(
        None,
        "--geofence",
        help="MAVLink limits: max-distance=M,max-height=M (120),min-height=M (1),max-speed=M/S "
        "(5),max-yaw-rate=DEG/S (60).",
    ),
) -> None:
    """Take off, find the car, track it along its route (gimbal law + follow mode), land."""
    from orbitscan.app.track.config import TrackConfig
    from orbitscan.app.track.runner import track as run
    from orbitscan.core.tracking.follow import FollowParams
    from orbitscan.io.routes import load_route

    check_number(height, what="--height", lo=5, hi=120, unit="m")
    check_number(speed, what="--speed", lo=0.5, hi=16, unit="m/s")
    check_number(standoff, what="--standoff", lo=0, hi=200, unit="m")
    if mode not in ("follow", "standoff"):
        raise ValueError(f"--mode {mode!r} is not accepted; accepted: follow, standoff")
    if standoff is not None and mode != "standoff":
        raise ValueError("--standoff needs --mode standoff")
    size = _parse_size(video)
    check_file_numbers(scene, what="scene file")
    if connect is None and (video_url or stills_from_video or force or system_id or geofence):
        raise ValueError(
            "--video-url, --stills-from-video, --force, --system-id and --geofence need "
            "--connect URL"
        )
    if connect is not None:
        _check_connect(connect, system_id, force or [], geofence)
    load_route(route)  # a bad route fails here, before anything is built
    cfg = TrackConfig(
        scene=scene,
        route=route,
        out=out,
        seed=seed,
        video_size=size,
        follow=FollowParams(
            mode=mode,  # type: ignore[arg-type]  # checked above
            height_m=height,
            speed_m_s=speed,
            standoff_m=standoff,
        ),
    )
    with _progress_bar(transient=json_out) as progress:
        if connect is None:
            result = run(cfg, progress=progress)
        else:
            result = asyncio.run(
                _track_mavlink(cfg, connect, video_url, stills_from_video, progress,
                               safety=(force or [], system_id, geofence))
            )  # fmt: skip
    s = result.summary
    if json_out:
        print_json(s)
        return
    err_console.print(
        f"{s['verdict']}: {s['frames']} frames, in view {s['in_view_frac']:.1%}, centre error "
        f"RMS {s['centre_error_rms_pct_width']:.2f} % / p95 {s['centre_error_p95_pct_width']:.2f} "
        f"% of the width, blur max {s['blur_max_px']:.2f} px, target GSD "
        f"{s['target_gsd_mm']:.1f} mm, landed={s['landed']} -> {s['run_dir']}"
    )


def _check_connect(url: str, system_id: int | None, force: list[str], geofence: str | None) -> None:
    """The MAVLink flags, checked as `fly --connect` checks them, before anything connects."""
    from orbitscan.app.mavlink_flight import parse_geofence
    from orbitscan.app.vehicle_checks import check_force_names
    from orbitscan.cli.fly import _check_connect_url

    _check_connect_url(url)
    if system_id is not None:
        check_number(system_id, what="--system-id", lo=1, hi=255)
    check_force_names(force)
    parse_geofence(geofence)


async def _track_mavlink(
    cfg: Any,
    url: str,
    video_url: str | None,
    stills_from_video: bool,
    progress: Any,
    *,
    safety: tuple[list[str], int | None, str | None],
) -> Any:
    """Connect to the MAVLink drone, check it, track with it, close the link."""
    from orbitscan.app.mavlink_flight import parse_geofence
    from orbitscan.app.track.mavlink import track_mavlink
    from orbitscan.sim.scene import load_scene
    from orbitscan.vehicles.mavlink import MavlinkParams

    force, system_id, geofence = safety
    params = MavlinkParams(
        video_url=video_url, stills_from_video=stills_from_video,
        camera=load_scene(cfg.scene).camera, system_id=system_id,
        geofence=parse_geofence(geofence),
    )  # fmt: skip
    return await track_mavlink(
        cfg, url, params=params, progress=progress, force=force,
        report=lambda r: err_console.print(r.line, markup=False, soft_wrap=True),
    )  # fmt: skip


def _parse_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"--video {text!r} is not accepted; accepted: WxH, e.g. 640x480") from None
    if not (64 <= w <= 4000 and 48 <= h <= 3000):
        raise ValueError(f"--video {text} is not accepted; accepted: 64x48 to 4000x3000")
    return w, h


@contextlib.contextmanager
def _progress_bar(*, transient: bool) -> Iterator[Callable[[dict[str, Any]], None]]:
    with Progress(
        TextColumn("[bold]track[/]"),
        BarColumn(),
        TextColumn("{task.fields[status]}"),
        console=err_console,
        transient=transient,
    ) as bar:
        tasks: list[TaskID] = []  # the bar appears with the first frame (none on a refusal)

        def progress(p: dict[str, Any]) -> None:
            if not tasks:
                tasks.append(bar.add_task("track", total=None, status="taking off"))
            bar.update(
                tasks[0],
                status=f"{p['t_s']:.1f} s  {p['phase']}  frames {p['frames']}  "
                f"photos {p['photos']}",
            )

        yield progress


def register(app: typer.Typer) -> None:
    app.command("track")(track)

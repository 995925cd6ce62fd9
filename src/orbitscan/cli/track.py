"""`orbitscan track`: follow a moving car with the drone and keep it centred (the simulator,
or a MAVLink drone with ``--connect``)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import typer

from orbitscan.cli.common import (
    FORCE_OPTION,
    GEOFENCE_OPTION,
    SIGNING_KEY_OPTION,
    STILLS_FROM_VIDEO_OPTION,
    SYSTEM_ID_OPTION,
    MavlinkFlags,
    check_file_numbers,
    check_number,
    err_console,
    print_json,
    status_bar,
)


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
    stills_from_video: bool = STILLS_FROM_VIDEO_OPTION,
    force: list[str] | None = FORCE_OPTION,
    system_id: int | None = SYSTEM_ID_OPTION,
    geofence: str | None = GEOFENCE_OPTION,
    signing_key: str | None = SIGNING_KEY_OPTION,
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
    link = MavlinkFlags(connect=connect, video_url=video_url, stills_from_video=stills_from_video,
                        force=tuple(force or ()), system_id=system_id, geofence=geofence,
                        signing_key=signing_key)  # fmt: skip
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
            result = asyncio.run(_track_mavlink(cfg, link, progress))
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


async def _track_mavlink(cfg: Any, link: MavlinkFlags, progress: Any) -> Any:
    """Connect to the MAVLink drone, check it, track with it, close the link."""
    from orbitscan.app.track.mavlink import track_mavlink
    from orbitscan.sim.scene import load_scene

    assert link.connect is not None  # only called with --connect
    return await track_mavlink(
        cfg, link.connect, params=link.params(load_scene(cfg.scene).camera), progress=progress,
        force=link.force,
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
    """The track bar (:func:`~orbitscan.cli.common.status_bar`, no end: the run ends with the
    route); yields the runner's ``progress`` callback that updates it."""
    with status_bar("track", transient=transient) as show:

        def progress(p: dict[str, Any]) -> None:
            show(f"{p['t_s']:.1f} s  {p['phase']}  frames {p['frames']}  photos {p['photos']}")

        yield progress


def register(app: typer.Typer) -> None:
    app.command("track")(track)

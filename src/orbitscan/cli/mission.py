"""`orbitscan mission upload|start|status|download`: fly a QGroundControl .plan on a MAVLink
vehicle by itself (PX4 or ArduPilot; `orbitscan sitl` for a simulated one): upload it with
MAVSDK's MissionRaw, arm and start it, follow its progress and photos into a run folder,
download what the vehicle holds."""

from __future__ import annotations

import asyncio
import dataclasses
import json
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.progress import BarColumn, Progress, TextColumn

from orbitscan.cli.common import (
    SIGNING_KEY_OPTION,
    CliError,
    check_number,
    err_console,
    print_json,
    read_signing_key,
)

__all__ = ["register"]

T = TypeVar("T")
mission_app = typer.Typer(
    help="Fly a QGroundControl .plan on a MAVLink vehicle: upload, start, follow, download.",
    no_args_is_help=True,
)

_CONNECT = typer.Option(
    ..., "--connect", help="MAVLink URL, e.g. udpin://0.0.0.0:14540 (PX4 SITL convention)."
)
_TIMEOUT = typer.Option(10.0, "--timeout", help="Seconds to wait for the autopilot.")
_JSON = typer.Option(False, "--json", help="JSON output (JSON Lines while following).")


def _run(coro: Coroutine[Any, Any, T]) -> T:
    return asyncio.run(coro)


def _link(url: str, timeout: float, signing_key: str | None) -> Any:
    from orbitscan.app.mission_link.link import MissionLink, check_url

    check_number(timeout, what="--timeout", lo=0.5, hi=600, unit="s")
    try:
        check_url(url)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    key = read_signing_key(signing_key) if signing_key is not None else None
    return MissionLink(url, timeout_s=timeout, signing_key=key)


def _plan(path: Path) -> Any:
    from orbitscan.app.mission_link.plan_file import read_plan

    try:
        return read_plan(path)
    except ValueError as exc:
        raise CliError(str(exc)) from None


@mission_app.command("upload")
def upload(
    plan: Path = typer.Argument(..., help="QGroundControl .plan file."),
    connect: str = _CONNECT,
    signing_key: str | None = SIGNING_KEY_OPTION,
    timeout: float = _TIMEOUT,
    json_out: bool = _JSON,
) -> None:
    """Upload PLAN's mission to the vehicle (it replaces the mission the vehicle held)."""
    checked = _plan(plan)
    link = _link(connect, timeout, signing_key)

    async def go() -> int:
        async with link:
            return int(await link.upload(checked))

    n = _run(go())
    if json_out:
        print_json({"uploaded": n, "plan": str(plan), "autopilot": link.autopilot})
    else:
        err_console.print(f"mission: uploaded {n} items from {plan} to the {link.autopilot} "
                          "vehicle", highlight=False)  # fmt: skip


@mission_app.command("start")
def start(
    plan: Path | None = typer.Argument(None, help="Upload this .plan first (optional)."),
    connect: str = _CONNECT,
    signing_key: str | None = SIGNING_KEY_OPTION,
    run: Path | None = typer.Option(
        None, "--run", help="Run folder for the photos (images/ with EXIF, poses.csv, ...)."
    ),
    camera: str | None = typer.Option(
        None, "--camera", help="Camera key for the EXIF (default: the SITL camera's own)."
    ),
    follow: bool = typer.Option(True, "--follow/--no-follow", help="Follow until landed."),
    timeout: float = _TIMEOUT,
    json_out: bool = _JSON,
) -> None:
    """Arm and start the mission (PLAN uploaded first when given); follow it to the end."""
    checked = _plan(plan) if plan is not None else None
    link = _link(connect, timeout, signing_key)

    async def go() -> Any:
        async with link:
            if checked is not None:
                n = await link.upload(checked)
                _emit(json_out, {"event": "uploaded", "items": n})
            await link.start()
            _emit(json_out, {"event": "started"})
            if not follow:
                return None
            return await _follow(link, run, camera, json_out)

    result = _run(go())
    _report(result, run, json_out)


@mission_app.command("status")
def status(
    connect: str = _CONNECT,
    signing_key: str | None = SIGNING_KEY_OPTION,
    follow: bool = typer.Option(False, "--follow", help="Follow the mission until landed."),
    run: Path | None = typer.Option(None, "--run", help="With --follow: run folder for photos."),
    camera: str | None = typer.Option(None, "--camera", help="Camera key for the EXIF."),
    timeout: float = _TIMEOUT,
    json_out: bool = _JSON,
) -> None:
    """Mission progress, flight mode and position now (or followed with --follow)."""
    link = _link(connect, timeout, signing_key)

    async def go() -> Any:
        async with link:
            if follow:
                return await _follow(link, run, camera, json_out)
            return await link.status()

    result = _run(go())
    if follow:
        _report(result, run, json_out)
        return
    s = dataclasses.asdict(result)
    if json_out:
        print_json(s)
        return
    done = "finished" if s["finished"] else f"item {s['current']}/{s['total']}"
    err_console.print(
        f"mission {done}; {s['flight_mode']}, {'armed' if s['armed'] else 'disarmed'}, "
        f"{'in the air' if s['in_air'] else 'on the ground'} at {s['lat_deg']:.7f}, "
        f"{s['lon_deg']:.7f}, {s['rel_alt_m']:.1f} m above home; battery {s['battery']:.0%}",
        highlight=False,
    )


@mission_app.command("download")
def download(
    plan: Path = typer.Argument(..., help="Write the vehicle's mission to this .plan."),
    connect: str = _CONNECT,
    signing_key: str | None = SIGNING_KEY_OPTION,
    timeout: float = _TIMEOUT,
    json_out: bool = _JSON,
) -> None:
    """Download the mission the vehicle holds to PLAN (QGroundControl format)."""
    if plan.suffix.lower() != ".plan":
        raise CliError(f"{plan}: the output must end in .plan")
    link = _link(connect, timeout, signing_key)

    async def go() -> int:
        async with link:
            return int(await link.download(plan))

    n = _run(go())
    if json_out:
        print_json({"downloaded": n, "plan": str(plan)})
    else:
        err_console.print(f"mission: {n} items written to {plan}", highlight=False)


def _emit(json_out: bool, event: dict[str, Any]) -> None:
    if json_out:
        print(json.dumps(event, separators=(",", ":")), flush=True)


async def _follow(link: Any, run: Path | None, camera: str | None, json_out: bool) -> Any:
    from orbitscan.app.mission_link.follow import follow_mission

    if json_out:
        return await follow_mission(
            link, run_dir=run, camera_key=camera, on_event=lambda e: _emit(True, e)
        )
    with Progress(
        TextColumn("[bold]mission[/]"), BarColumn(), TextColumn("{task.fields[status]}"),
        console=err_console, transient=True,
    ) as bar:  # fmt: skip
        task = bar.add_task("mission", total=None, status="following")
        photos = [0]

        def on_event(e: dict[str, Any]) -> None:
            if e["event"] == "photo":
                photos[0] += 1
            if e["event"] == "progress":
                bar.update(task, total=max(int(e["total"]), 1), completed=int(e["current"]))
            bar.update(task, status=f"photos {photos[0]}  {e['event']}")

        return await follow_mission(link, run_dir=run, camera_key=camera, on_event=on_event)


def _report(result: Any, run: Path | None, json_out: bool) -> None:
    if result is None:
        if not json_out:
            err_console.print("mission: started", highlight=False)
        return
    r = dataclasses.asdict(result)
    if json_out:
        _emit(True, {"event": "result", **r, "run": None if run is None else str(run)})
        return
    where = f" in {run}" if run is not None else " (no --run: none kept)"
    verdict = "flown" if r["landed"] else "not finished"
    err_console.print(
        f"mission {verdict}: {r['reason']}; items {r['current']}/{r['total']}, "
        f"{r['photos']} photos{where}",
        highlight=False,
    )


Callback = Callable[[dict[str, Any]], None]


def register(app: typer.Typer) -> None:
    app.add_typer(mission_app, name="mission")

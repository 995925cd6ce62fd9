"""`orbitscan sitl`: a simulated drone that speaks MAVLink (PX4 or ArduPilot Copter) over UDP,
with a MAVLink camera and gimbal, photos and video over HTTP, and faults for tests."""

from __future__ import annotations

import signal
import time

import typer

from orbitscan.cli.common import (
    MAX_SEED,
    CliError,
    check_count,
    check_file_numbers,
    check_number,
    err_console,
    parse_host,
    read_signing_key,
)

__all__ = ["register"]

MAX_DURATION_S = 7 * 24 * 3600.0  # a week; 0 runs until Ctrl-C


def sitl(
    scene: str | None = typer.Option(
        None, "--scene", help="Scene TOML file or shipped scene name (default scene if omitted)."
    ),
    port: int = typer.Option(
        14540, "--port", help="Ground station UDP port to send to (PX4 SITL convention 14540)."
    ),
    host: str = typer.Option("127.0.0.1", "--host", help="Ground station address."),
    seed: int = typer.Option(0, "--seed", help="Random seed of the simulator."),
    video_port: int = typer.Option(
        0,
        "--video-port",
        help="HTTP port of the camera's MJPEG video and photos (0 = any free port).",
    ),
    autopilot: str = typer.Option(
        "px4", "--autopilot", help="Dialect to speak: px4 or ardupilot (Copter)."
    ),
    fault: list[str] = typer.Option(
        [],
        "--fault",
        help="Inject a fault (repeatable): drop-link@T[+D] or drop-downlink@T[+D] (T s after "
        "arming, D s long, default 5), mode-change@T:MODE (RTL, LAND, HOLD, POSCTL, LOITER), "
        "arm-denied, offboard-rejected.",
    ),
    still_size: str | None = typer.Option(
        None, "--still-size", help="Photo size WxH (default: the camera's full resolution)."
    ),
    video_fps: float = typer.Option(15.0, "--video-fps", help="Video frame rate (fps)."),
    no_camera: bool = typer.Option(
        False, "--no-camera", help="No MAVLink camera or gimbal component."
    ),
    duration: float = typer.Option(
        0.0, "--duration", help="Stop after this many seconds (0 = run until Ctrl-C)."
    ),
    signing_key: str | None = typer.Option(
        None, "--signing-key", help="MAVLink 2 signing on, with the key in this file (see fly)."
    ),
) -> None:
    """Run the simulator as a MAVLink vehicle; connect with `udpin://0.0.0.0:PORT`."""
    import contextlib
    import faulthandler

    with contextlib.suppress(Exception):  # a stderr with no file descriptor (tests) has none
        faulthandler.enable()  # a crash in the renderer or physics prints where, not silence
    from orbitscan.sim.scene import load_scene
    from orbitscan.sitl import Sitl, SitlParams
    from orbitscan.sitl.dialect import AUTOPILOTS
    from orbitscan.sitl.params import parse_fault

    host = parse_host(host, ipv6=False)  # pymavlink's UDP is IPv4 only
    check_count(seed, what="--seed", lo=0, hi=MAX_SEED)
    check_number(
        duration, what="--duration", lo=0, hi=MAX_DURATION_S, unit="s", hint="0 = until Ctrl-C"
    )
    check_file_numbers(scene, what="scene file")
    check_number(video_fps, what="--video-fps", lo=0.5, hi=60, unit="fps")
    if autopilot not in AUTOPILOTS:
        raise CliError(f"--autopilot {autopilot!r} is not accepted; accepted: px4, ardupilot")
    try:
        faults = tuple(parse_fault(f) for f in fault)
    except ValueError as exc:
        raise CliError(f"--fault: {exc}") from None
    key = read_signing_key(signing_key) if signing_key is not None else None
    params = SitlParams(  # checks the ports and sizes
        host=host, port=port, seed=seed, video_port=video_port, autopilot=autopilot,
        faults=faults, still_size=_size(still_size), video_fps=video_fps, camera=not no_camera,
        signing_key=key,
    )  # fmt: skip
    sim = Sitl(load_scene(scene), params)
    try:
        sim.start()
    except RuntimeError as exc:  # the SITL thread's own error: a bad scene or port is the user's
        if isinstance(exc.__cause__, (ValueError, OSError)):
            raise exc.__cause__ from None
        raise
    name = {"px4": "PX4", "ardupilot": "ArduPilot Copter"}[autopilot]
    err_console.print(
        f"sitl: {sim.scene.name} as {name} system {params.system_id} sending to "
        f"{host}:{port}; connect a ground station to udpin://0.0.0.0:{port}"
        + (f"; video at {sim.video_url}" if sim.video_url else "")
        + (f"; camera component {params.camera_component_id}" if params.camera else "")
        + "".join(f"; fault {f}" for f in fault)
        + ("; signing on" if key is not None else "")
        + ("" if duration else "; Ctrl-C stops"),
        markup=False,
        highlight=False,
    )
    old = signal.signal(signal.SIGTERM, _exit_on_sigterm)  # stop() cleans up on `kill` too
    try:
        if duration:
            t_end = time.monotonic() + duration
            while sim.running and time.monotonic() < t_end:
                time.sleep(min(0.1, duration))
        else:
            sim.wait()
    finally:
        sim.stop()
        signal.signal(signal.SIGTERM, old)
    err_console.print(f"sitl: stopped after {sim.sim_time_s:.1f} s simulated", highlight=False)


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(0)


def _size(text: str | None) -> tuple[int, int] | None:
    """'WxH' as (W, H); None passes."""
    if text is None:
        return None
    w, sep, h = text.lower().partition("x")
    if not (sep and w.isdigit() and h.isdigit()):
        raise CliError(f"--still-size {text!r} is not accepted; accepted: WxH, e.g. 1600x1200")
    return int(w), int(h)


def register(app: typer.Typer) -> None:
    app.command("sitl")(sitl)

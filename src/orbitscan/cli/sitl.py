"""`orbitscan sitl`: a simulated drone that speaks MAVLink (PX4 style) over UDP."""

from __future__ import annotations

import time

import typer

from orbitscan.cli.common import (
    MAX_SEED,
    check_count,
    check_file_numbers,
    check_number,
    err_console,
    parse_host,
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
    video_port: int | None = typer.Option(
        None,
        "--video-port",
        help="Also serve the camera as HTTP MJPEG on this port (0 = any free port).",
    ),
    duration: float = typer.Option(
        0.0, "--duration", help="Stop after this many seconds (0 = run until Ctrl-C)."
    ),
) -> None:
    """Run the simulator as a MAVLink vehicle; connect with `udpin://0.0.0.0:PORT`."""
    from orbitscan.sim.scene import load_scene
    from orbitscan.sitl import Sitl, SitlParams

    host = parse_host(host, ipv6=False)  # pymavlink's UDP is IPv4 only
    check_count(seed, what="--seed", lo=0, hi=MAX_SEED)
    check_number(
        duration, what="--duration", lo=0, hi=MAX_DURATION_S, unit="s", hint="0 = until Ctrl-C"
    )
    check_file_numbers(scene, what="scene file")
    params = SitlParams(host=host, port=port, seed=seed, video_port=video_port)  # checks ports
    sim = Sitl(load_scene(scene), params)
    try:
        sim.start()
    except RuntimeError as exc:  # the SITL thread's own error: a bad scene or port is the user's
        if isinstance(exc.__cause__, (ValueError, OSError)):
            raise exc.__cause__ from None
        raise
    err_console.print(
        f"sitl: {sim.scene.name} as PX4 system {params.system_id} sending to "
        f"{host}:{port}; connect a ground station to udpin://0.0.0.0:{port}"
        + (f"; video at {sim.video_url}" if sim.video_url else "")
        + ("" if duration else "; Ctrl-C stops"),
        markup=False,
        highlight=False,
    )
    try:
        if duration:
            t_end = time.monotonic() + duration
            while sim.running and time.monotonic() < t_end:
                time.sleep(min(0.1, duration))
        else:
            sim.wait()
    finally:
        sim.stop()
    err_console.print(f"sitl: stopped after {sim.sim_time_s:.1f} s simulated", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("sitl")(sitl)

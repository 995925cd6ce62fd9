"""`orbitscan dashboard`: the live web dashboard (camera view, overlays, commands, controls)."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import typer

from orbitscan.cli.common import (
    MAX_SEED,
    check_count,
    check_file_numbers,
    check_number,
    err_console,
    parse_host,
)


def build_app(
    *,
    scene: str | None = None,
    config: Path | None = None,
    out: str | None = None,
    controller: str | None = None,
    shots: int | None = None,
    seed: int | None = None,
    fast: bool = False,
    autostart: bool = False,
    guard: Any = None,
    replay: Path | None = None,
    track: str | None = None,
    track_height: float = 30.0,
) -> Any:
    """The configured dashboard app (the CLI serves it; tests call it directly); ``track``:
    tracking mode, each flight a tracking run of this route (app/track/)."""
    from orbitscan.app.config import load_fly_config
    from orbitscan.dashboard.server import create_app
    from orbitscan.dashboard.session import FlightSession
    from orbitscan.sim.scene import load_scene

    if controller is not None and controller not in ("paper", "servo"):
        raise ValueError(f"--controller must be paper or servo, got {controller!r}")
    cfg = load_fly_config(
        config,
        scene=scene,
        out=out if out is not None else ("runs/dashboard" if config is None else None),
        controller=controller,
        shots=shots,
        seed=seed,
        realtime=not fast,
    )
    runs_dir = None
    if replay is not None:
        if not (replay / "flight.jsonl").is_file():
            raise ValueError(f"--replay {replay}: no flight.jsonl there (not a run folder)")
        runs_dir = replay.resolve().parent
    tracking = None
    if track is not None:
        from orbitscan.app.track.config import TrackConfig
        from orbitscan.core.tracking.follow import FollowParams
        from orbitscan.io.routes import load_route

        load_route(track)  # a bad route fails here, before the server starts
        tracking = TrackConfig(
            scene=scene, route=track, out=str(cfg.out), seed=cfg.seed,
            follow=FollowParams(height_m=track_height),
        )  # fmt: skip
    session = FlightSession(cfg, scene=load_scene(cfg.scene), runs_dir=runs_dir, track=tracking)
    return create_app(
        session,
        autostart=autostart,
        guard=guard,
        replay=replay.resolve().name if replay is not None else None,
    )


def _check_port(host: str, port: int) -> None:
    if not 1 <= port <= 65535:
        raise ValueError(f"--port must be in 1..65535, got {port}")
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            raise ValueError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from exc


def dashboard(
    scene: str | None = typer.Option(
        None, "--scene", help="Scene TOML file or shipped scene name."
    ),
    config: Path | None = typer.Option(None, "--config", help="Fly configuration TOML file."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on."),
    port: int = typer.Option(8765, "--port", help="TCP port."),
    out: str | None = typer.Option(
        None, "--out", help="Run folder (default runs/dashboard; later flights add -2, -3 ...)."
    ),
    controller: str | None = typer.Option(
        None, "--controller", help="paper | servo (default servo)."
    ),
    shots: int | None = typer.Option(None, "--shots", help="Photos per round (default 48)."),
    seed: int | None = typer.Option(None, "--seed", help="Random seed of the simulator."),
    autostart: bool = typer.Option(False, "--autostart", help="Start the flight at once."),
    fast: bool = typer.Option(
        False, "--fast", help="Run the simulator unpaced (default: paced to real time)."
    ),
    token: str | None = typer.Option(
        None,
        "--token",
        envvar="ORBITSCAN_DASHBOARD_TOKEN",
        help="Session token for control (16+ of A-Z a-z 0-9 _ -; default: a fresh one).",
    ),
    viewers: bool = typer.Option(
        False, "--viewers", help="Let clients without the token watch (never control)."
    ),
    allow_origin: list[str] = typer.Option(
        [], "--allow-origin", help="Another origin allowed to use the page (scheme://host:port)."
    ),
    tls_cert: Path | None = typer.Option(None, "--tls-cert", help="Serve HTTPS: certificate."),
    tls_key: Path | None = typer.Option(None, "--tls-key", help="Serve HTTPS: its private key."),
    replay: Path | None = typer.Option(
        None, "--replay", help="Open this finished run folder (runs/NAME) in replay."
    ),
    track: str | None = typer.Option(
        None,
        "--track",
        help="Tracking mode: each flight follows the car of this route (file or shipped name: "
        "block, uturn, mixed, short); the live view draws the target box.",
    ),
    track_height: float = typer.Option(
        30.0, "--track-height", help="Tracking mode: the flying height (m)."
    ),
) -> None:
    """Serve the live dashboard: start, pause, resume and abort a simulated flight in a browser."""
    import uvicorn

    host = parse_host(host)
    check_count(seed, what="--seed", lo=0, hi=MAX_SEED)
    check_file_numbers(scene, what="scene file")
    check_file_numbers(config, what="config file")
    check_number(track_height, what="--track-height", lo=5, hi=120, unit="m")
    _check_port(host, port)
    from orbitscan.dashboard.serving import plan_serving, qr_text

    serving = plan_serving(
        host=host,
        port=port,
        token=token,
        viewers=viewers,
        allow_origins=tuple(allow_origin),
        tls_cert=tls_cert,
        tls_key=tls_key,
    )
    app = build_app(
        scene=scene,
        config=config,
        out=out,
        controller=controller,
        shots=shots,
        seed=seed,
        fast=fast,
        autostart=autostart,
        guard=serving.guard,
        replay=replay,
        track=track,
        track_height=track_height,
    )
    for warning in serving.warnings:
        err_console.print(f"[yellow]warning:[/] {warning}")
    if not serving.guard.loopback:
        err_console.print(qr_text(serving.url), markup=False, highlight=False)
    err_console.print(
        f"dashboard on {serving.url}  (Ctrl-C stops: the drone lands first)",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    uvicorn.run(app, host=host, port=port, log_level="warning", **serving.uvicorn_options)


def register(app: typer.Typer) -> None:
    app.command("dashboard")(dashboard)

"""The dashboard web server: the page, a JSON API for the operator and a WebSocket live feed.

Routes
------
``GET /``                       the page (static/index.html; app.js and style.css under /static)
``GET /api/state``              the session snapshot (state, phase, telemetry, counts, commands)
``POST /api/start|pause|resume|abort``  operator actions (a JSON object body, ``{}``); 409 with
                                ``{"error"}`` when the state does not allow one
``POST /api/settings``          what the next flight uses (dashboard/settings.py); 422 when refused
``WS /ws``                      JSON messages at most ``fps`` a second: status, new command
                                history entries, path points, photos, and the newest analysed
                                frame's overlay data, its JPEG in the binary message that
                                follows (``frame.jpeg_bytes`` long); past the first
                                ``full_viewers`` clients (``?view=light`` asks for it) the
                                light stream: a smaller JPEG, fewer messages
``GET /runs/NAME/PATH``         files of the session's run folders and of the runs folder,
                                read-only (report.html, images ...)
``GET /api/options``            the names the settings accept (scenes, controllers, detectors,
                                pre-flight checks)
``POST /api/checks``            run the pre-flight checks of the MAVLink vehicle the settings
                                name (results in the state's ``checks``; Start is refused
                                unless they passed, or the settings' ``force`` names each
                                failure)
``POST /api/calibration/photo`` take the reference photo of one ball (before the flight)
``GET /api/calibration/photo.jpg``  that photo
``POST /api/calibration``       ``{"marker_uv": [u, v]}`` the clicked ball, or ``{"edit": {...}}``
                                thresholds; the next flight flies with this calibration
``POST /api/reconstruct``       ``{"run": NAME}`` start the reconstruction of a finished run
                                (progress in the state's ``reconstruction``)
``GET /api/runs``               the finished runs that can be replayed (dashboard/replay.py)
``GET /api/replay/NAME``        one run's timeline, overlays, commands and photos for replay

Every request and handshake passes dashboard/guard.py first (Host, Origin, token, JSON-only
writes); the page served on loopback carries the session token in a meta tag, a page served
beyond loopback reads it from the URL fragment the CLI prints (``/#token=...``).

Overlays are drawn by the page on a canvas from the overlay data (marker centres, the mid-line
``u = cx``, the target row ``y_T0``, the near segment), not burnt into the JPEG: they stay crisp
at any display scale, can be toggled, and cost the server (which also runs the simulator) nothing.
"""

from __future__ import annotations

import asyncio
import contextlib
import html
import json
import logging
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from orbitscan.app.vehicle_checks import CHECK_NAMES
from orbitscan.dashboard.groundwork import parse_calibration_request
from orbitscan.dashboard.guard import (
    MAX_BODY_BYTES,
    WS_PROTOCOL,
    Guard,
    GuardMiddleware,
    new_token,
    token_cookie,
)
from orbitscan.dashboard.present import encode_jpeg_bytes
from orbitscan.dashboard.replay import RUN_NAME, find_runs, load_replay
from orbitscan.dashboard.session import ACTIVE, Cursor, FlightSession, SessionError
from orbitscan.dashboard.settings import SettingsError, parse_settings, shipped_scenes
from orbitscan.dashboard.streams import StreamParams, ViewerRegistry

__all__ = ["STATIC_DIR", "create_app"]

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"


def create_app(
    session: FlightSession,
    *,
    guard: Guard | None = None,
    autostart: bool = False,
    fps: float = 5.0,
    replay: str | None = None,
    streams: StreamParams | None = None,
) -> FastAPI:
    """The FastAPI app serving ``session``.

    Parameters
    ----------
    session
        The flight session (created outside, so tests and the CLI choose the configuration).
    guard
        Who may read and control (default: loopback on port 8765 with a fresh token).
    autostart
        Start the flight when the server starts.
    fps
        Highest rate of WebSocket messages per client (frames are sent only when new).
    replay
        The name of a finished run (under ``session.runs_dir``) the page opens in replay.
    streams
        How many clients get the full live stream, and what the others get (dashboard/
        streams.py; default :class:`StreamParams`).

    Examples
    --------
    >>> from fastapi.testclient import TestClient
    >>> from orbitscan.app.config import load_fly_config
    >>> guard = Guard(token=new_token(), port=8765)
    >>> app = create_app(FlightSession(load_fly_config()), guard=guard)
    >>> with TestClient(app, base_url="http://127.0.0.1:8765") as client:
    ...     client.get("/api/state", headers={"X-Orbitscan-Token": guard.token}).json()["state"]
    'idle'
    >>> with TestClient(app, base_url="http://evil.example:8765") as client:
    ...     client.get("/api/state").status_code
    421
    """
    if not 0 < fps <= 30:
        raise ValueError(f"fps must be in (0, 30], got {fps}")

    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        if autostart:
            await session.start()
        try:
            yield
        finally:
            await session.shutdown()

    guard = guard if guard is not None else Guard(token=new_token(), port=8765)
    app = FastAPI(
        title="orbitscan dashboard",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.session = session
    app.state.guard = guard
    app.add_middleware(GuardMiddleware, guard=guard)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    if replay is not None and session.run_folder(replay) is None:
        raise ValueError(f"no run folder {replay!r} under {session.runs_dir}")
    _add_page(app, session, guard, replay)
    _add_actions(app, session)
    _add_groundwork(app, session)
    _add_run_files(app, session)
    _add_feed(app, session, guard, fps, streams if streams is not None else StreamParams())
    return app


_PAGE_HEADERS = {
    "Cache-Control": "no-store",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
}


def page_html(guard: Guard, replay: str | None = None) -> str:
    """index.html with the meta tags the page reads: the token (loopback only), the cookie name
    and the run to replay at once."""
    meta = f'<meta name="orbitscan-cookie" content="{html.escape(token_cookie(guard.port))}">'
    if replay is not None:
        meta += f'\n<meta name="orbitscan-replay" content="{html.escape(replay)}">'
    if guard.loopback:
        meta += f'\n<meta name="orbitscan-token" content="{html.escape(guard.token)}">'
    text = (STATIC_DIR / "index.html").read_text(encoding="utf-8")
    return text.replace("<!-- orbitscan:meta -->", meta, 1)


async def json_object(request: Request) -> dict[str, Any]:
    """The request's JSON object body (an empty body is ``{}``); 400 / 413 otherwise."""
    raw = b""
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > MAX_BODY_BYTES:
            raise HTTPException(status_code=413, detail=f"body over {MAX_BODY_BYTES} bytes")
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        log.warning("refused %s: body is not JSON (%s)", request.url.path, exc)
        raise HTTPException(status_code=400, detail="body is not JSON") from exc
    if not isinstance(body, dict):
        log.warning("refused %s: body is not a JSON object", request.url.path)
        raise HTTPException(status_code=400, detail="body must be a JSON object")
    return body


def _add_page(app: FastAPI, session: FlightSession, guard: Guard, replay: str | None) -> None:
    """``GET /`` and ``GET /api/state``."""

    @app.get("/", response_class=HTMLResponse)
    async def index() -> HTMLResponse:
        return HTMLResponse(page_html(guard, replay), headers=_PAGE_HEADERS)

    @app.get("/api/state")
    async def state() -> dict[str, Any]:
        return session.snapshot()


def _add_actions(app: FastAPI, session: FlightSession) -> None:
    """``POST /api/start|pause|resume|abort``: 409 with the error when the state refuses."""

    def refused(exc: SessionError) -> JSONResponse:
        return JSONResponse(
            status_code=409, content={"error": str(exc), "state": session.snapshot()}
        )

    @app.post("/api/start")
    async def start(request: Request) -> Any:
        await _no_arguments(request)
        try:
            return await session.start()
        except SessionError as exc:
            return refused(exc)

    @app.post("/api/settings")
    async def settings(request: Request) -> Any:
        try:
            values = parse_settings(await json_object(request))
        except SettingsError as exc:
            log.warning("refused /api/settings: %s", exc)
            return JSONResponse(status_code=422, content={"error": str(exc)})
        try:
            return session.configure(values)
        except SessionError as exc:
            return refused(exc)

    def action(name: str, act: Callable[[], dict[str, Any]]) -> None:
        async def route(request: Request) -> Any:
            await _no_arguments(request)
            try:
                return act()
            except SessionError as exc:
                return refused(exc)

        app.post(f"/api/{name}", name=name)(route)

    action("pause", session.pause)
    action("resume", session.resume)
    action("abort", session.abort)


def _add_groundwork(app: FastAPI, session: FlightSession) -> None:
    """Before the flight (choices, calibration) and after it (reconstruction)."""

    def refused(status: int, exc: Exception, path: str) -> JSONResponse:
        log.warning("refused %s: %s", path, exc)
        return JSONResponse(status_code=status, content={"error": str(exc)})

    @app.get("/api/options")
    async def options() -> dict[str, Any]:
        return {
            "scenes": list(shipped_scenes()),
            "controllers": ["servo", "paper"],
            "detectors": ["default", "paper", "truth"],
            "checks": list(CHECK_NAMES),
        }

    @app.post("/api/checks")
    async def checks(request: Request) -> Any:
        await _no_arguments(request)
        try:
            return await session.run_checks()
        except SessionError as exc:
            return refused(409, exc, "/api/checks")

    @app.post("/api/calibration/photo")
    async def calibration_photo(request: Request) -> Any:
        await _no_arguments(request)
        try:
            return await session.reference_photo()
        except SessionError as exc:
            return refused(409, exc, "/api/calibration/photo")
        except Exception as exc:  # the vehicle could not give one: say why on the page
            return refused(502, exc, "/api/calibration/photo")

    @app.get("/api/calibration/photo.jpg")
    async def calibration_photo_jpeg() -> Response:
        photo = session.calibration.photo
        if photo is None:
            raise HTTPException(status_code=404, detail="no reference photo yet")
        data = await asyncio.to_thread(encode_jpeg_bytes, photo)
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    @app.post("/api/calibration")
    async def calibration(request: Request) -> Any:
        try:
            req = parse_calibration_request(await json_object(request))
            if req.marker_uv is not None:
                return session.calibration.pick(req.marker_uv)
            assert req.edit is not None
            return session.calibration.edit(req.edit)
        except SettingsError as exc:
            return refused(422, exc, "/api/calibration")

    @app.post("/api/reconstruct")
    async def reconstruct(request: Request) -> Any:
        body = await json_object(request)
        name = body.get("run")
        if set(body) != {"run"} or not isinstance(name, str) or not RUN_NAME.fullmatch(name):
            return refused(
                422, ValueError('give {"run": NAME} of a finished run'), "/api/reconstruct"
            )
        try:
            return await session.reconstruct(name)
        except SessionError as exc:
            return refused(409, exc, "/api/reconstruct")


async def _no_arguments(request: Request) -> None:
    body = await json_object(request)
    if body:
        log.warning("refused %s: unexpected arguments %s", request.url.path, sorted(body))
        raise HTTPException(status_code=400, detail=f"{request.url.path} takes no arguments")


def _add_run_files(app: FastAPI, session: FlightSession) -> None:
    """``GET /runs/NAME/PATH``: files of the session's run folders, read-only."""

    @app.get("/api/runs")
    async def runs() -> dict[str, Any]:
        found = await asyncio.to_thread(find_runs, session.runs_dir)
        f = session.flight
        active = f.run_dir.name if f is not None and session.state in ACTIVE else None
        return {"runs": [r for r in found if r["name"] != active]}

    @app.get("/api/replay/{name}")
    async def replay(name: str) -> Any:
        root = session.run_folder(name)
        if root is None or not (root / "flight.jsonl").is_file():
            raise HTTPException(status_code=404, detail=f"no run {name!r} to replay")
        if (
            session.state in ACTIVE
            and session.flight is not None
            and session.flight.run_dir == root
        ):
            raise HTTPException(status_code=409, detail=f"run {name!r} is still flying")
        try:
            return await asyncio.to_thread(load_replay, root)
        except ValueError as exc:
            return JSONResponse(status_code=422, content={"error": str(exc)})

    @app.get("/runs/{name}/{path:path}")
    async def run_file(name: str, path: str) -> FileResponse:
        root = session.run_folder(name)
        if root is None:
            raise HTTPException(status_code=404, detail=f"no run {name!r} in this session")
        root = root.resolve()
        target = (root / (path or "report.html")).resolve()
        if not target.is_relative_to(root) or not target.is_file():
            raise HTTPException(status_code=404, detail=f"{path!r} is not a file of run {name}")
        return FileResponse(target)


STATUS_PERIOD_S = 0.2  # a message (the status) at least this often, frames or not


def _add_feed(
    app: FastAPI, session: FlightSession, guard: Guard, fps: float, streams: StreamParams
) -> None:
    """``WS /ws``: the session's updates: a new view as soon as it is published (frames at most
    ``fps`` a second), the status at least every 0.2 s; each frame carries its capture and send
    times (epoch ms) for the latency benchmark, its JPEG (encoded in a worker thread, once for
    all clients of a stream) in the binary message after it. Clients past the first
    ``streams.full_viewers`` get the light stream (dashboard/streams.py); every message says
    which (``stream``: the client's tier and how many clients get each)."""
    viewers = ViewerRegistry(streams)
    app.state.viewers = viewers

    @app.websocket("/ws")
    async def feed(ws: WebSocket) -> None:
        offered = [p.strip() for p in ws.headers.get("sec-websocket-protocol", "").split(",")]
        await ws.accept(subprotocol=WS_PROTOCOL if WS_PROTOCOL in offered else None)
        client = viewers.join(
            operator=guard.holds_token(ws.scope),
            wants_light=ws.query_params.get("view") == "light",
        )
        cursor = Cursor()
        last_frame = -1e9
        try:
            while True:
                tier = viewers.tier(client)
                light = tier == "light"
                frame_period = 1.0 / (min(fps, streams.light_fps) if light else fps)
                width = streams.light_width_px if light else None
                due = time.monotonic() - last_frame >= frame_period - 1e-3
                if due:
                    await session.encode_view(width)
                msg = session.updates(cursor, frame=due, width_px=width)
                msg["stream"] = {"tier": tier, **viewers.counts()}
                jpeg = msg["frame"].pop("jpeg") if "frame" in msg else None
                if jpeg is not None:
                    msg["frame"]["jpeg_bytes"] = len(jpeg)
                    msg["frame"]["sent_ms"] = time.time() * 1000.0
                    last_frame = time.monotonic()
                await ws.send_text(json.dumps(msg, separators=(",", ":")))
                if jpeg is not None:
                    await ws.send_bytes(jpeg)
                await session.wait_change(
                    streams.light_status_period_s if light else STATUS_PERIOD_S
                )
                await asyncio.sleep(max(0.0, frame_period - (time.monotonic() - last_frame)))
        except (WebSocketDisconnect, RuntimeError, OSError):
            return  # the page went away
        except Exception as exc:  # a closed socket surfaces as several types; log, don't crash
            log.debug("websocket closed: %s", exc)
        finally:
            viewers.leave(client)

"""The dashboard web server: the page, a JSON API for the operator and a WebSocket live feed.

Routes
------
``GET /``                       the page (static/index.html; app.js and style.css under /static)
``GET /api/state``              the session snapshot (state, phase, telemetry, counts, commands)
``POST /api/start|pause|resume|abort``  operator actions; 409 with ``{"error"}`` when the state
                                does not allow one
``WS /ws``                      JSON messages at most ``fps`` a second: status, new command
                                history entries, path points, photos, and the newest analysed
                                frame (JPEG, base64) with its overlay data
``GET /runs/NAME/PATH``         files of the session's run folders, read-only (report.html ...)

Overlays are drawn by the page on a canvas from the overlay data (marker centres, the mid-line
``u = cx``, the target row ``y_T0``, the near segment), not burnt into the JPEG: they stay crisp
at any display scale, can be toggled, and cost the server (which also runs the simulator) nothing.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from orbitscan.dashboard.session import Cursor, FlightSession, SessionError

__all__ = ["STATIC_DIR", "create_app"]

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"


def create_app(session: FlightSession, *, autostart: bool = False, fps: float = 5.0) -> FastAPI:
    """The FastAPI app serving ``session``.

    Parameters
    ----------
    session
        The flight session (created outside, so tests and the CLI choose the configuration).
    autostart
        Start the flight when the server starts.
    fps
        Highest rate of WebSocket messages per client (frames are sent only when new).

    Examples
    --------
    >>> from fastapi.testclient import TestClient
    >>> from orbitscan.app.config import load_fly_config
    >>> app = create_app(FlightSession(load_fly_config()))
    >>> with TestClient(app) as client:
    ...     client.get("/api/state").json()["state"]
    'idle'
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

    app = FastAPI(title="orbitscan dashboard", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.session = session
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    _add_page(app, session)
    _add_actions(app, session)
    _add_run_files(app, session)
    _add_feed(app, session, fps)
    return app


def _add_page(app: FastAPI, session: FlightSession) -> None:
    """``GET /`` and ``GET /api/state``."""

    @app.get("/", response_class=HTMLResponse)
    async def index() -> HTMLResponse:
        return HTMLResponse((STATIC_DIR / "index.html").read_text(encoding="utf-8"))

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
    async def start() -> Any:
        try:
            return await session.start()
        except SessionError as exc:
            return refused(exc)

    def action(name: str, act: Callable[[], dict[str, Any]]) -> None:
        async def route() -> Any:
            try:
                return act()
            except SessionError as exc:
                return refused(exc)

        app.post(f"/api/{name}", name=name)(route)

    action("pause", session.pause)
    action("resume", session.resume)
    action("abort", session.abort)


def _add_run_files(app: FastAPI, session: FlightSession) -> None:
    """``GET /runs/NAME/PATH``: files of the session's run folders, read-only."""

    @app.get("/runs/{name}/{path:path}")
    async def run_file(name: str, path: str) -> FileResponse:
        root = session.runs.get(name)
        if root is None:
            raise HTTPException(status_code=404, detail=f"no run {name!r} in this session")
        root = root.resolve()
        target = (root / (path or "report.html")).resolve()
        if not target.is_relative_to(root) or not target.is_file():
            raise HTTPException(status_code=404, detail=f"{path!r} is not a file of run {name}")
        return FileResponse(target)


def _add_feed(app: FastAPI, session: FlightSession, fps: float) -> None:
    """``WS /ws``: the session's updates, at most ``fps`` messages a second."""

    @app.websocket("/ws")
    async def feed(ws: WebSocket) -> None:
        await ws.accept()
        cursor = Cursor()
        period = 1.0 / fps
        try:
            while True:
                await ws.send_json(session.updates(cursor))
                await asyncio.sleep(period)
        except (WebSocketDisconnect, RuntimeError, OSError):
            return  # the page went away
        except Exception as exc:  # a closed socket surfaces as several types; log, don't crash
            log.debug("websocket closed: %s", exc)

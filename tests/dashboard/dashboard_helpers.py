"""Shared helpers of the dashboard tests: short missions, yielding fake vehicles."""

from __future__ import annotations

import asyncio
from pathlib import Path

from orbitscan.app.config import FlyConfig, load_fly_config
from orbitscan.io.cameras import find_camera
from orbitscan.vehicles.fake import FakeVehicle


class YieldingFake(FakeVehicle):
    """The fake vehicle never awaits anything; a server needs its loop back now and then."""

    async def sleep(self, duration_s: float) -> None:
        await super().sleep(duration_s)
        await asyncio.sleep(0.001)

    async def frame(self):  # type: ignore[override]
        await asyncio.sleep(0.001)
        return await super().frame()


def fake_factory(cfg: FlyConfig, scene) -> YieldingFake:
    cam = find_camera(scene.camera)
    st = scene.start
    return YieldingFake(
        markers_in_world=scene.markers_in_world(),
        start_position_in_world=st.position_in_world,
        start_yaw=st.yaw,
        video=cam.intrinsics.scaled(*cfg.video_size),
        still=cam.intrinsics.scaled(64, 48),
    )


def short_config(out: Path, **flags) -> FlyConfig:
    """A short simulated mission: small images, truth detector, few shots, a time cap."""
    base = {
        "detector": "truth",
        "shots": 8,
        "video_size": (160, 120),
        "still_size": (160, 120),
        "max_duration_s": 120.0,
        "out": str(out),
    }
    base.update(flags)
    return load_fly_config(**base)


def fake_for_tests() -> YieldingFake:
    from orbitscan.sim.scene import load_scene

    return fake_factory(short_config(Path("unused")), load_scene())


TEST_PORT = 8765


def guard_for_tests(**kw):
    """A loopback guard on the port the test clients name in their Host header."""
    from orbitscan.dashboard.guard import Guard, new_token

    return Guard(token=kw.pop("token", new_token()), port=kw.pop("port", TEST_PORT), **kw)


def operator_client(app, guard, **kw):
    """A TestClient that talks like the operator's page: loopback Host, token, JSON bodies."""
    from fastapi.testclient import TestClient

    return TestClient(
        app,
        base_url=f"http://127.0.0.1:{guard.port}",
        headers={"X-Orbitscan-Token": guard.token, "Content-Type": "application/json"},
        **kw,
    )


WS = f"ws://127.0.0.1:{TEST_PORT}/ws"


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ServedApp:
    """A real uvicorn server in a thread, bound to 127.0.0.1 on ``port``; ``stop()`` ends it."""

    def __init__(self, app, port: int, **options) -> None:
        import threading
        import time

        import uvicorn

        options.setdefault("ws_per_message_deflate", False)  # as the CLI serves it
        self.server = uvicorn.Server(
            uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", **options)
        )
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 30
        while not self.server.started:
            assert self.thread.is_alive() and time.monotonic() < end, "uvicorn did not start"
            time.sleep(0.05)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(90)
        assert not self.thread.is_alive(), "uvicorn did not stop"


def receive_update(ws) -> dict:
    """One feed update; a frame's JPEG (the binary message after it) as ``frame["jpeg"]``."""
    msg = ws.receive_json()
    if "frame" in msg:
        msg["frame"]["jpeg"] = ws.receive_bytes()
        assert len(msg["frame"]["jpeg"]) == msg["frame"]["jpeg_bytes"]
    return msg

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

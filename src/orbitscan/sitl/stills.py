"""The SITL camera's full-resolution stills, rendered off the SITL's loop.

A 4000x3000 still takes 1.3 s to render on a quiet machine and 6-11 s on a loaded one; rendered
in the SITL's own loop it stopped every message meanwhile (heartbeats included: MAVSDK drops a
system after ~3 s without one). A real camera is a device of its own, so here too:
:class:`StillRenderer` keeps a second simulator of the same scene and seed in a thread of its
own (its own MuJoCo model, renderer and GL context, made at start: making a renderer holds
the interpreter 1-2 s), and renders each still from a snapshot of
the flying simulator's state at the exposure (positions, velocities, the drone's gimbal and
estimator state, the time): the same pose, blur and photometric model as an in-process photo.
The photo's telemetry is the flying simulator's at that instant (its estimate, not the copy's).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import copy
import dataclasses
import logging
import threading
from typing import Any

import numpy as np

from orbitscan.core.telemetry import Photo, Telemetry
from orbitscan.sim.scene import Scene

__all__ = ["StillRenderer"]

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True, slots=True)
class _Snapshot:
    qpos: np.ndarray
    qvel: np.ndarray
    t_s: float
    drone: Any  # the Quadrotor's DroneState (gimbal angles and jitter, estimator state)
    telemetry: Telemetry  # the flying simulator's at the exposure


class StillRenderer:
    """A thread with its own simulator that renders stills from snapshots; ``close()`` ends it."""

    def __init__(self, scene: Scene, *, seed: int, still_size: tuple[int, int] | None) -> None:
        self._scene, self._seed, self._still_size = scene, seed, still_size
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._sim: Any = None
        self._thread = threading.Thread(target=self._run, name="orbitscan-sitl-stills", daemon=True)
        self._thread.start()
        self._ready.wait(120.0)
        if self._error is not None or self._sim is None:
            raise RuntimeError(f"the still renderer did not start: {self._error}")

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            from orbitscan.vehicles.sim import SimVehicle

            self._sim = SimVehicle(
                self._scene,
                seed=self._seed,
                video_size=(64, 48),
                still_size=self._still_size,
                shadow_size=2048,
            )
            # the renderer is made at the first still and holds the interpreter ~1-2 s:
            # make it now, before the link opens, not during the flight's first photo (one
            # render, without the photo's blur, noise and JPEG)
            sim = self._sim
            sim.world.render(sim.camera_pose(), sim.intrinsics, truth=False)
        except BaseException as exc:  # reported by __init__
            self._error = exc
        finally:
            self._ready.set()
        if self._error is None:
            self._loop.run_forever()
            self._loop.run_until_complete(self._sim.close())
        self._loop.close()

    async def snapshot(self, sim: Any) -> _Snapshot:
        """The flying simulator's state now (call in its loop, between two ticks)."""
        data = sim.world.data
        return _Snapshot(
            qpos=data.qpos.copy(),
            qvel=data.qvel.copy(),
            t_s=float(data.time),
            drone=copy.deepcopy(sim.quad.s),
            telemetry=await sim.telemetry(),
        )

    def render(self, snap: _Snapshot) -> concurrent.futures.Future[Photo]:
        """Start rendering the still of ``snap``; the future gives the Photo."""
        return asyncio.run_coroutine_threadsafe(self._shoot(snap), self._loop)

    async def _shoot(self, snap: _Snapshot) -> Photo:
        sim = self._sim
        data = sim.world.data
        data.qpos[:] = snap.qpos
        data.qvel[:] = snap.qvel
        data.time = snap.t_s
        sim.quad.s = copy.deepcopy(snap.drone)
        photo = await sim.capture_photo()
        return dataclasses.replace(photo, t_s=snap.t_s, telemetry=snap.telemetry)

    def close(self) -> None:
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10.0)

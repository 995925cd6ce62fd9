"""CPU work (detection, photo writing) leaves the asyncio loop on a vehicle flying on the wall
clock, so MAVLink telemetry tasks keep running; the unpaced simulator keeps it inline."""

from __future__ import annotations

import asyncio
import threading
import time

from orbitscan.app.execute import run_cpu


class Paced:
    realtime = True


class Unpaced:
    realtime = False


def busy(seconds: float) -> str:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        pass
    return threading.current_thread().name


def ticks_during(veh: object) -> tuple[int, str]:
    async def go() -> tuple[int, str]:
        ticks = 0

        async def telemetry() -> None:  # a MAVSDK stream task stands in
            nonlocal ticks
            while True:
                await asyncio.sleep(0.01)
                ticks += 1

        task = asyncio.ensure_future(telemetry())
        await asyncio.sleep(0)
        name = await run_cpu(veh, busy, 0.3)
        task.cancel()
        return ticks, name

    return asyncio.run(go())


def test_cpu_work_runs_beside_the_loop_on_a_paced_vehicle() -> None:
    ticks, name = ticks_during(Paced())
    assert ticks > 0 and name != threading.main_thread().name


def test_the_unpaced_simulator_stays_inline() -> None:
    ticks, name = ticks_during(Unpaced())
    assert ticks == 0 and name == threading.main_thread().name

"""MAVLink safety benchmark over the SITL: what a stale setpoint and a lost link cost in metres.

Prints ``safety.<figure>: value unit`` lines, leading with the verdict:

- ``stale_setpoint.drift_m.watchdog``: true distance flown after ``set_velocity(1 m/s)``
  followed by a 4 s await that is not the vehicle's sleep (a slow photo), with the setpoint
  watchdog (1 s); ``...no_watchdog``: the same with the watchdog's age set beyond the await
  (the behaviour before issue 16: MAVSDK re-sends the last setpoint);
- ``link_loss.error_after_s``: wall seconds from the last telemetry to the error reaching the
  mission, when the SITL drops the link both ways: ``link_timeout_s`` (2 s), then the zero and
  the offboard stop (MAVSDK stops re-sending at once; the Hold it asks for waits up to
  ``recovery_timeout_s`` for an answer that cannot come);
- ``link_loss.drift_after_m``: distance the drone moved after the drop, seen once the link is
  back (PX4's offboard-loss failsafe holds it once the setpoints stop).

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/mavlink_safety.py``
"""

from __future__ import annotations

import asyncio
import os
import socket
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from orbitscan.sitl import Sitl, SitlParams
from orbitscan.sitl.params import Fault
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def stale_drift(max_age_s: float) -> float:
    with Sitl(params=SitlParams(port=free_udp_port(), camera=False)) as s:
        v = await MavlinkVehicle.connect(
            f"udpin://127.0.0.1:{s.params.port}", MavlinkParams(setpoint_max_age_s=max_age_s)
        )
        try:
            await v.takeoff(2.0)
            p0 = s.true_position_in_world
            await v.set_velocity(1.0, 0.0, 0.0, 0.0)
            await asyncio.sleep(4.0)
            moved = float(np.linalg.norm((s.true_position_in_world - p0)[:2]))
            await v.hold()
            await v.land()
            return moved
        finally:
            await v.close()


async def link_loss() -> tuple[float, float]:
    fault = Fault(kind="drop-link", at_s=6.0, duration_s=6.0)
    with Sitl(params=SitlParams(port=free_udp_port(), camera=False, faults=(fault,))) as s:
        v = await MavlinkVehicle.connect(f"udpin://127.0.0.1:{s.params.port}")
        try:
            await v.takeoff(2.0)
            with_error = False
            try:
                for _ in range(400):
                    await v.set_velocity(0.8, 0.0, 0.0, 0.0)
                    await v.sleep(0.1)
            except VehicleError:
                with_error = True
            stop_s = time.monotonic() - v._last_position_wall
            p_drop = s.true_position_in_world
            await asyncio.sleep(8.0)  # the link comes back
            drift = float(np.linalg.norm((s.true_position_in_world - p_drop)[:2]))
            assert with_error
            await v.land()
            return stop_s, drift
        finally:
            await v.close()


def main() -> None:
    t0 = time.monotonic()
    on = asyncio.run(stale_drift(1.0))
    off = asyncio.run(stale_drift(60.0))
    stop_s, drift = asyncio.run(link_loss())
    ok = on < 0.6 * off
    print(f"safety.verdict: {'watchdog stops stale setpoints' if ok else 'STALE SETPOINTS FLY ON'}")
    print(f"safety.stale_setpoint.drift_m.watchdog: {on:.2f} m")
    print(f"safety.stale_setpoint.drift_m.no_watchdog: {off:.2f} m")
    print(f"safety.link_loss.error_after_s: {stop_s:.2f} s")
    print(f"safety.link_loss.drift_after_m: {drift:.2f} m")
    print(f"safety.wall_s: {time.monotonic() - t0:.1f} s")


if __name__ == "__main__":
    main()

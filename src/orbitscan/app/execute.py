"""Motions on a :class:`Vehicle`: the mission's commands, the return to a pose, the stick probe."""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from orbitscan.app.params import GoToParams, ShiftProbeParams
from orbitscan.core.frames import wrap_angle
from orbitscan.core.mission import Capture, Command, Hover, Land, SetGimbal, Stick, Velocity, Warn
from orbitscan.core.telemetry import Photo
from orbitscan.vehicles.base import Vehicle

__all__ = ["execute_command", "go_to", "measure_shift_lag", "run_cpu"]

log = logging.getLogger(__name__)

T = TypeVar("T")


async def run_cpu(veh: Vehicle, fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)`` in the default executor when ``veh`` flies on the wall clock (a real drone,
    a paced simulator), else inline.

    CPU work (marker detection, encoding and writing a 20 MP photo: 0.57 s) inside the asyncio
    loop stalls the MAVLink telemetry tasks and the setpoint watchdog; a simulator that is not
    paced to the wall clock has no such tasks and stays inline (and byte-for-byte the same).
    """
    if not getattr(veh, "realtime", True):
        return fn(*args)
    return await asyncio.get_running_loop().run_in_executor(None, lambda: fn(*args))


async def execute_command(veh: Vehicle, cmd: Command, on_photo: Callable[[Photo], None]) -> None:
    """Carry out one mission command; a photo taken goes to ``on_photo``."""
    if isinstance(cmd, Velocity):
        await veh.set_velocity(cmd.forward_m_s, cmd.left_m_s, cmd.up_m_s, cmd.yaw_rate_rad_s)
    elif isinstance(cmd, Stick):
        await veh.send_stick(cmd.pitch, cmd.roll, cmd.yaw, cmd.throttle, cmd.duration_s)
    elif isinstance(cmd, Hover):
        await veh.set_velocity(0.0, 0.0, 0.0, 0.0)
    elif isinstance(cmd, Capture):
        if cmd.delay_s > 0:
            await veh.sleep(cmd.delay_s)
        await run_cpu(veh, on_photo, await veh.capture_photo())
    elif isinstance(cmd, SetGimbal):
        await veh.set_gimbal(cmd.pitch)
    elif isinstance(cmd, Land):
        await veh.land()
    elif isinstance(cmd, Warn):
        log.warning("%s", cmd.message)


async def go_to(
    veh: Vehicle, xy: NDArray[np.float64], yaw: float, p: GoToParams = GoToParams()
) -> dict[str, float]:
    """Fly to a horizontal position and yaw on the vehicle's own telemetry, then hover."""
    t0 = (await veh.telemetry()).t_s
    first = float("nan")
    err_m = float("nan")
    while True:
        tel = await veh.telemetry()
        d = np.asarray(xy, float) - np.asarray(tel.position_in_world, float)[:2]
        dyaw = wrap_angle(yaw - tel.yaw)
        err_m = float(np.linalg.norm(d))
        if not math.isfinite(first):
            first = err_m
        if (err_m < p.tol_m and abs(dyaw) < p.tol_yaw) or tel.t_s - t0 > p.timeout_s:
            break
        c, s = math.cos(tel.yaw), math.sin(tel.yaw)
        forward, left = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        gain = p.gain_per_s
        v = min(p.max_speed_m_s, gain * err_m) / max(err_m, 1e-9)
        yaw_rate = max(-p.max_yaw_rate, min(p.max_yaw_rate, gain * dyaw))
        await veh.set_velocity(forward * v, left * v, 0.0, yaw_rate)
        await veh.sleep(p.period_s)
    await veh.set_velocity(0.0, 0.0, 0.0, 0.0)
    await veh.sleep(p.settle_s)
    return {"offset_before_m": first, "offset_after_m": err_m}


async def measure_shift_lag(
    veh: Vehicle,
    speed_m_s: float,
    duration_s: float,
    *,
    yaw_step: float = 0.0,
    yaw_rate: float = math.radians(20.0),
    arc: bool = False,
    p: ShiftProbeParams = ShiftProbeParams(),
) -> float:
    """Seconds by which a lateral stick of ``speed_m_s`` for ``duration_s`` falls short.

    The probe flies the loop's own cycle ``p.shifts`` times to the right: the shift,
    ``p.settle_s`` of hover (the analysis), a yaw of ``yaw_step`` counter-clockwise (the heading
    the orbit turns per shot), hover again; then the mirrored cycle as often to the left (turn
    back first, then shift), which retraces the way out to the start pose. The lag is
    ``duration_s`` minus the mean displacement per cycle along the stick's axis over the speed,
    from the vehicle's own position telemetry after the hover. The first cycle of each
    direction is not counted (it starts from rest). With ``arc`` the yaw is turned during the
    shift, in the same stick, as the loop's ``shift_yaw = "arc"`` does.

    Measured in the simulator (0.14 m shifts at 0.3 m/s, wind 1 m/s): 0.143 m per cycle
    without the yaw, 0.125 m with it, and 0.142 m for alternating right/left shifts, which is
    why the probe repeats the loop's cycle instead of alternating single shifts.
    """

    async def position() -> NDArray[np.float64]:
        # telemetry positions carry a few centimetres of white noise: average half a second
        samples = []
        for _ in range(p.samples):
            samples.append(np.asarray((await veh.telemetry()).position_in_world, float)[:2])
            await veh.sleep(p.sample_period_s)
        return np.mean(samples, axis=0)

    moved = []
    yaw0 = (await veh.telemetry()).yaw

    async def turn(sign: float) -> None:
        # DJI yaw > 0 is clockwise: a right shift turns counter-clockwise
        if yaw_step > 0 and not arc:
            await veh.send_stick(0.0, 0.0, -sign * yaw_rate, 0.0, yaw_step / yaw_rate)
            await veh.sleep(p.settle_s)

    for sign in (1.0, -1.0):
        for k in range(p.shifts):
            p0 = await position()
            if sign < 0:  # the way back turns first, so that it retraces the way out
                await turn(sign)
            yaw = (await veh.telemetry()).yaw
            right = np.array([math.sin(yaw), -math.cos(yaw)])
            arc_rate = -sign * yaw_step / duration_s if arc and duration_s > 0 else 0.0
            await veh.send_stick(0.0, sign * speed_m_s, arc_rate, 0.0, duration_s)
            await veh.sleep(p.settle_s)
            if sign > 0:
                await turn(sign)
            p1 = await position()
            if k > 0:
                moved.append(float(sign * (p1 - p0) @ right))
    # back to the start heading (the yaw steps cancel up to their execution errors)
    dyaw = wrap_angle(yaw0 - (await veh.telemetry()).yaw)
    if abs(dyaw) > p.yaw_tolerance:
        await veh.send_stick(0.0, 0.0, -math.copysign(yaw_rate, dyaw), 0.0, abs(dyaw) / yaw_rate)
    lag = duration_s - float(np.mean(moved)) / speed_m_s
    log.info("shift probe: moved %s m per cycle, lag %.3f s", np.round(moved, 3), lag)
    return min(max(lag, 0.0), duration_s)

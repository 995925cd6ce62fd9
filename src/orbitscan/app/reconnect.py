"""After a lost link: wait for it to come back, then continue the mission or land, as the
pilot says.

On a lost link the MAVLink backend stops its setpoints at once and leaves the vehicle to its
own failsafe (vehicles/mavlink/offboard.py); the mission's next call raises
:class:`~orbitscan.vehicles.mavlink.LinkLostError`. :class:`LinkRecovery` wraps the vehicle:
on that error it waits up to ``wait_s`` for telemetry to come back, then asks ``decide``:

- continue: the call is made again and the mission goes on from where it was (the next
  setpoint restarts offboard);
- land: it raises, and the runner holds and lands over the link that is back.

The link not back within ``wait_s``: the error goes on as it came (the runner's hold and land
are still tried; the autopilot's failsafe flies). After a take-over during the loss (the
autopilot's RTL) the mode watch refuses every command, as always.

:func:`ask_on_terminal` is the default ``decide``: a prompt on a terminal, and with no
terminal (stdin not a TTY) the safe default, land, said in one line.
"""

from __future__ import annotations

import asyncio
import logging
import sys
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TextIO, TypeVar

from orbitscan.core.telemetry import Frame, Photo, Telemetry
from orbitscan.vehicles.mavlink import LinkLostError

__all__ = ["Decide", "LinkRecovery", "ask_on_terminal"]

log = logging.getLogger(__name__)

T = TypeVar("T")

Decide = Callable[[str], Awaitable[bool]]


async def ask_on_terminal(
    what: str, *, stdin: TextIO | None = None, out: TextIO | None = None, timeout_s: float = 30.0
) -> bool:
    """Ask the pilot whether to continue (True) or land (False) after ``what`` happened.

    No terminal on ``stdin`` (a service, a pipe): land, and say so. No answer within
    ``timeout_s``: land. Only ``c`` or ``continue`` continues.
    """
    stdin = stdin if stdin is not None else sys.stdin
    out = out if out is not None else sys.stderr
    isatty = getattr(stdin, "isatty", None)
    if stdin.closed or isatty is None or not isatty():
        print(f"orbitscan: {what}; no terminal to ask: landing (the safe default)", file=out)
        return False
    print(f"orbitscan: {what}. [c]ontinue the mission or [l]and? (land in {timeout_s:g} s) ",
          end="", file=out, flush=True)  # fmt: skip
    loop = asyncio.get_running_loop()
    answer: asyncio.Future[str] = loop.create_future()

    def read() -> None:  # a daemon thread: a blocked read never keeps the process alive
        try:
            line = stdin.readline()
        except (OSError, ValueError):
            line = ""
        loop.call_soon_threadsafe(_settle, answer, line)

    threading.Thread(target=read, name="orbitscan-ask", daemon=True).start()
    try:
        line = await asyncio.wait_for(answer, timeout_s)
    except TimeoutError:
        print(f"\norbitscan: no answer within {timeout_s:g} s: landing", file=out)
        return False
    go_on = line.strip().lower() in ("c", "continue")
    print("orbitscan: " + ("continuing the mission" if go_on else "landing"), file=out)
    return go_on


def _settle(answer: asyncio.Future[str], line: str) -> None:
    if not answer.done():
        answer.set_result(line)


class LinkRecovery:
    """Delegate to ``inner`` (a MavlinkVehicle); on a lost link wait, then continue or land.

    ``wait_s`` is how long (wall) the link may stay lost; ``decide(what)`` answers True to
    continue. Once a lost link ended the mission (land chosen, or not back in time), or the
    runner holds or lands, errors pass through unchanged: nothing more is waited for or asked.
    """

    def __init__(
        self, inner: Any, decide: Decide = ask_on_terminal, *, wait_s: float = 60.0
    ) -> None:
        if not wait_s > 0:
            raise ValueError(f"LinkRecovery wait_s must be > 0, got {wait_s!r}")
        self.inner = inner
        self.decide = decide
        self.wait_s = wait_s
        self.recoveries = 0  # link losses after which the mission went on
        self._ending = False

    async def _guarded(self, make: Callable[[], Awaitable[T]]) -> T:
        while True:
            try:
                return await make()
            except LinkLostError as exc:
                if self._ending:
                    raise
                self._ending = True  # until the pilot says to continue
                await self._recover(exc)
                self._ending = False

    async def _recover(self, exc: LinkLostError) -> None:
        """Return when the pilot chose to continue; raise otherwise."""
        inner = self.inner
        limit = inner.params.link_timeout_s
        t0 = time.monotonic()
        log.error("%s: waiting up to %g s for the link", exc, self.wait_s)
        while inner.link_age_s() > limit:
            if time.monotonic() - t0 > self.wait_s:
                raise exc
            await asyncio.sleep(0.2)
        what = f"the link was lost ({exc.action}) and is back after {time.monotonic() - t0:.1f} s"
        log.warning("%s", what)
        if not await self.decide(what):
            raise LinkLostError(f"{what}: landing, as chosen", action=exc.action) from exc
        self.recoveries += 1
        log.warning("%s: the mission continues", what)

    # --- the Vehicle protocol ----------------------------------------------------------------
    async def takeoff(self, height_m: float) -> None:
        await self.inner.takeoff(height_m)

    async def land(self) -> None:
        self._ending = True
        await self.inner.land()

    async def hold(self) -> None:
        self._ending = True
        await self.inner.hold()

    async def set_gimbal(self, pitch_rad: float, yaw_rad: float = 0.0) -> None:
        await self._guarded(lambda: self.inner.set_gimbal(pitch_rad, yaw_rad))

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        await self._guarded(lambda: self.inner.send_stick(pitch, roll, yaw, throttle, duration_s))

    async def set_velocity(
        self, forward_m_s: float, left_m_s: float, up_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        await self._guarded(
            lambda: self.inner.set_velocity(forward_m_s, left_m_s, up_m_s, yaw_rate_rad_s)
        )

    async def capture_photo(self) -> Photo:
        return await self._guarded(self.inner.capture_photo)

    async def frame(self) -> Frame:
        return await self._guarded(self.inner.frame)

    async def frames(self) -> AsyncIterator[Frame]:
        while True:
            yield await self.frame()

    async def telemetry(self) -> Telemetry:
        return await self._guarded(self.inner.telemetry)

    async def sleep(self, duration_s: float) -> None:
        await self._guarded(lambda: self.inner.sleep(duration_s))

    async def close(self) -> None:
        await self.inner.close()

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

"""A Vehicle wrapper that lets a user interface watch a flight and pause it.

:class:`ObservedVehicle` delegates every protocol call to the vehicle it wraps and

- hands each live frame to ``on_frame`` (the dashboard's live view);
- hands the telemetry it reads to ``on_telemetry``;
- pauses the mission without any hook in the runner: while a pause is requested, the next
  ``frame()`` / ``sleep()`` / motion call commands ``hold()`` on the inner vehicle and does not
  return until :meth:`resume` (or :meth:`release`) is called. The runner simply sees one slow
  call, then a fresh frame.

While holding, the inner vehicle's clock either keeps running (``freeze_clock=False``: the drone
hovers, wind blows and the battery drains, as on a real drone; the wrapper sleeps on the vehicle
clock in small steps, never faster than the wall clock) or stands still (``freeze_clock=True``: nothing happens in the simulated
world until resumed; the right choice for a simulator that is not paced to the wall clock, which
would otherwise burn through simulated minutes of hover per wall second). ``land()`` is never
paused.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator, Callable

from orbitscan.core.telemetry import Frame, Telemetry
from orbitscan.vehicles.base import Vehicle
from orbitscan.vehicles.wrapper import VehicleWrapper

log = logging.getLogger(__name__)

__all__ = ["ObservedVehicle"]


class ObservedVehicle(VehicleWrapper):
    """Delegate to ``inner`` (implements ``Vehicle``), reporting frames and obeying pauses.

    Parameters
    ----------
    inner
        The vehicle that flies.
    on_frame
        Called with every frame the mission takes (synchronously, keep it cheap).
    on_telemetry
        Called with the telemetry the mission reads, and while holding with a running clock
        (the page keeps showing height and battery during a pause).
    freeze_clock
        While paused, do not advance the inner vehicle's clock (see the module doc). ``None``:
        freeze when the inner vehicle says it is not paced to real time (``realtime`` False).
    hold_step_s
        Vehicle-clock step while holding with a running clock.

    Examples
    --------
    >>> import asyncio
    >>> from orbitscan.sim.scene import load_scene
    >>> from orbitscan.vehicles.sim import SimVehicle
    >>> async def demo() -> tuple[bool, bool]:
    ...     v = ObservedVehicle(SimVehicle(load_scene(), video_size=(64, 48), still_size=(64, 48)))
    ...     v.request_pause()
    ...     waiting = asyncio.ensure_future(v.frame())
    ...     await asyncio.sleep(0.05)
    ...     held = v.holding and not waiting.done()
    ...     v.resume()
    ...     frame = await waiting
    ...     await v.close()
    ...     return held, frame.image.shape == (48, 64, 3)
    >>> asyncio.run(demo())
    (True, True)
    """

    def __init__(
        self,
        inner: Vehicle,
        *,
        on_frame: Callable[[Frame], None] | None = None,
        on_telemetry: Callable[[Telemetry], None] | None = None,
        freeze_clock: bool | None = None,
        hold_step_s: float = 0.1,
    ) -> None:
        if not hold_step_s > 0:
            raise ValueError(f"hold_step_s must be > 0, got {hold_step_s}")
        super().__init__(inner)
        self.on_frame = on_frame
        self.on_telemetry = on_telemetry
        if freeze_clock is None:
            freeze_clock = not bool(getattr(inner, "realtime", True))
        self.freeze_clock = freeze_clock
        self.hold_step_s = hold_step_s
        self.latest_frame: Frame | None = None
        self.frames_seen = 0
        self.pauses = 0
        self._pause_requested = False
        self._holding = False
        self._resumed: asyncio.Event | None = None

    # --- pause control (called by the user interface) -------------------------------------
    @property
    def pause_requested(self) -> bool:
        return self._pause_requested

    @property
    def holding(self) -> bool:
        """True while the wrapper keeps the mission waiting with the vehicle holding."""
        return self._holding

    def request_pause(self) -> None:
        """Hold at the next frame or motion call (a running stick command finishes first)."""
        if not self._pause_requested:
            self._pause_requested = True
            self._event().clear()

    def resume(self) -> None:
        """Let the mission go on."""
        self._pause_requested = False
        self._event().set()

    release = resume  # abort: the mission must reach its next frame to land

    def _event(self) -> asyncio.Event:
        if self._resumed is None:
            self._resumed = asyncio.Event()
            self._resumed.set()
        return self._resumed

    async def _checkpoint(self) -> bool:
        """Hold here while a pause is requested; True when it did hold."""
        if not self._pause_requested:
            return False
        await self.inner.hold()
        self._holding = True
        self.pauses += 1
        try:
            while self._pause_requested:
                if self.freeze_clock:
                    await self._event().wait()
                    continue
                wall0 = time.monotonic()
                await self.inner.sleep(self.hold_step_s)
                # never hover faster than real time (a lagging paced sim would race to catch up)
                rest = self.hold_step_s - (time.monotonic() - wall0)
                if rest > 0:
                    await asyncio.sleep(rest)
                if self.on_telemetry is not None:
                    self.on_telemetry(await self.inner.telemetry())
        finally:
            self._holding = False
        return True

    # --- Vehicle protocol -----------------------------------------------------------------
    async def takeoff(self, height_m: float) -> None:
        await self.inner.takeoff(height_m)
        await self._checkpoint()

    async def land(self) -> None:
        await self.inner.land()
        if self.on_telemetry is None:
            return
        # the state after the landing (a backend that waits for the disarm reads its own
        # telemetry, so the page would keep the last state in the air)
        try:
            self.on_telemetry(await self.inner.telemetry())
        except Exception as exc:  # the link may be gone once landed: the landing stands
            log.warning("telemetry after landing not read: %s", exc)

    async def send_stick(
        self, pitch: float, roll: float, yaw: float, throttle: float, duration_s: float
    ) -> None:
        await self.inner.send_stick(pitch, roll, yaw, throttle, duration_s)
        await self._checkpoint()

    def _seen(self, frame: Frame) -> Frame:
        self.latest_frame = frame
        self.frames_seen += 1
        if self.on_frame is not None:
            self.on_frame(frame)
        return frame

    async def frame(self) -> Frame:
        await self._checkpoint()
        return self._seen(await self.inner.frame())

    async def frames(self) -> AsyncIterator[Frame]:
        async for frame in self.inner.frames():
            if await self._checkpoint():
                continue  # taken before the pause: stale now
            yield self._seen(frame)

    async def telemetry(self) -> Telemetry:
        tel = await self.inner.telemetry()
        if self.on_telemetry is not None:
            self.on_telemetry(tel)
        return tel

    async def sleep(self, duration_s: float) -> None:
        await self.inner.sleep(duration_s)
        await self._checkpoint()

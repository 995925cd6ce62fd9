"""Which live stream each dashboard viewer gets: full (the operator) or light (the others).

Every frame is JPEG-encoded once for all viewers of a stream (:class:`~orbitscan.dashboard.live.
View` keeps the bytes); what grows with the number of viewers is what each page decodes and
draws. On a field laptop that also flies the mission, ten pages at 1280x720 and 10 frames/s cost
the flight a fifth of its speed (benchmarks/dashboard.py), so only the first ``full_viewers``
clients get the full stream and the rest a light one: a smaller image at a lower rate, with the
status less often. The operator's page is served first: clients holding the session token come
before read-only viewers, then in the order they connected; a page can ask for the light stream
itself (``/ws?view=light``, e.g. a phone on a slow link), never for more than its place gives.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Literal

__all__ = ["StreamParams", "Tier", "ViewerRegistry"]

Tier = Literal["full", "light"]


@dataclass(frozen=True, kw_only=True, slots=True)
class StreamParams:
    """The two live streams and how many clients get the full one."""

    full_viewers: int = 2  # the operator's page and one spare (a second screen, a reconnect)
    light_fps: float = 2.0  # enough to follow the flight, a fifth of the full 10 frames/s
    light_width_px: int = 640  # a quarter of the pixels of 1280x720
    light_status_period_s: float = 0.5  # the full stream's status comes every 0.2 s

    def __post_init__(self) -> None:
        if not 0 <= self.full_viewers <= 1000:
            raise ValueError(f"full_viewers must be in 0..1000, got {self.full_viewers}")
        if not (math.isfinite(self.light_fps) and 0 < self.light_fps <= 30):
            raise ValueError(f"light_fps must be in (0, 30], got {self.light_fps}")
        if not 32 <= self.light_width_px <= 4096:
            raise ValueError(f"light_width_px must be in 32..4096, got {self.light_width_px}")
        if not (math.isfinite(self.light_status_period_s) and
                0.05 <= self.light_status_period_s <= 10):  # fmt: skip
            raise ValueError(
                f"light_status_period_s must be in [0.05, 10], got {self.light_status_period_s}"
            )


@dataclass(slots=True)
class _Client:
    number: int
    operator: bool
    wants_light: bool


@dataclass(slots=True)
class ViewerRegistry:
    """The connected feed clients, and the tier of each (recomputed as clients come and go).

    >>> reg = ViewerRegistry(StreamParams(full_viewers=1))
    >>> a = reg.join(operator=False)
    >>> b = reg.join(operator=True)
    >>> reg.tier(a), reg.tier(b)
    ('light', 'full')
    >>> reg.leave(b)
    >>> reg.tier(a)
    'full'
    """

    params: StreamParams = field(default_factory=StreamParams)
    _clients: dict[int, _Client] = field(default_factory=dict)
    _numbers: itertools.count[int] = field(default_factory=itertools.count)

    def join(self, *, operator: bool, wants_light: bool = False) -> int:
        """A new client (``operator``: it holds the session token); returns its id."""
        n = next(self._numbers)
        self._clients[n] = _Client(number=n, operator=operator, wants_light=wants_light)
        return n

    def leave(self, client: int) -> None:
        self._clients.pop(client, None)

    def tier(self, client: int) -> Tier:
        """``full`` for the first ``full_viewers`` clients (operators first), else ``light``."""
        me = self._clients.get(client)
        if me is None or me.wants_light:
            return "light"
        ahead = sum(
            1
            for c in self._clients.values()
            if not c.wants_light and (c.operator, -c.number) > (me.operator, -me.number)
        )
        return "full" if ahead < self.params.full_viewers else "light"

    def counts(self) -> dict[str, int]:
        """How many clients get each stream (for the page's status line)."""
        tiers = [self.tier(n) for n in self._clients]
        return {"full": tiers.count("full"), "light": tiers.count("light")}

"""The vehicle's recent states on its own clock, to read the state at a frame's or a photo's
capture instant instead of the newest one.

Samples are keyed by the autopilot's ``time_boot_ms`` (LOCAL_POSITION_NED, ATTITUDE,
GIMBAL_DEVICE_ATTITUDE_STATUS carry it), in seconds. Values are interpolated linearly between
the two samples around the asked instant; angles are stored unwrapped so that a yaw through
+-180 deg interpolates the short way. Slightly past the newest sample (a frame newer than the
last position message) the value is extrapolated with the series' own last slope, up to
``max_extrapolate_s``; farther, or before the oldest sample kept, there is no value.

:class:`BootClock` maps the ground station's monotonic clock to the vehicle's boot clock from
the samples' arrival times: the smallest (arrival - boot) offset seen over a recent window is
the one with the least transport delay.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

__all__ = ["BootClock", "Series"]


class Series:
    """Timed samples of a few numbers, oldest first, at most ``maxlen`` kept.

    ``angles`` lists the indices holding angles (rad), stored unwrapped.

    >>> s = Series(angles=(0,))
    >>> s.add(1.0, [math.radians(179.0)])
    >>> s.add(2.0, [math.radians(-179.0)])
    >>> round(math.degrees(s.at(1.5)[0]) % 360.0, 6)
    180.0
    >>> s.at(0.5) is None, s.at(2.05) is not None, s.at(3.0) is None
    (True, True, True)
    """

    def __init__(
        self, *, angles: tuple[int, ...] = (), maxlen: int = 2000, max_extrapolate_s: float = 0.25
    ) -> None:
        self._t: deque[float] = deque(maxlen=maxlen)
        self._v: deque[NDArray[np.float64]] = deque(maxlen=maxlen)
        self._angles = list(angles)
        self.max_extrapolate_s = max_extrapolate_s

    def __len__(self) -> int:
        return len(self._t)

    @property
    def newest_t(self) -> float:
        """Time of the newest sample (s), -inf when empty."""
        return self._t[-1] if self._t else -math.inf

    def newest(self) -> NDArray[np.float64] | None:
        return self._v[-1].copy() if self._v else None

    def add(self, t_s: float, values: object) -> None:
        """Append a sample; one not newer than the newest (a duplicate, a reorder) is dropped,
        and so is one with a value that is not finite."""
        v = np.array(values, dtype=float).reshape(-1)
        if not (math.isfinite(t_s) and np.isfinite(v).all()) or t_s <= self.newest_t:
            return
        if self._v and self._angles:
            prev = self._v[-1]
            for i in self._angles:  # unwrap against the previous sample
                v[i] = prev[i] + math.remainder(v[i] - prev[i], 2.0 * math.pi)
        self._t.append(float(t_s))
        self._v.append(v)

    def at(self, t_s: float) -> NDArray[np.float64] | None:
        """The value at ``t_s`` (angles unwrapped), None outside the kept span (see module)."""
        n = len(self._t)
        if n == 0 or not math.isfinite(t_s) or t_s < self._t[0]:
            return None
        if t_s >= self._t[-1]:
            if t_s - self._t[-1] > self.max_extrapolate_s:
                return None
            if n == 1:
                return self._v[-1].copy()
            i = n - 2
        else:
            i = self._search(t_s)
        t0, t1 = self._t[i], self._t[i + 1]
        w = (t_s - t0) / (t1 - t0)
        return self._v[i] + w * (self._v[i + 1] - self._v[i])

    def _search(self, t_s: float) -> int:
        """Index i with t[i] <= t_s < t[i + 1] (newest first: captures are recent)."""
        i = len(self._t) - 2
        while i > 0 and self._t[i] > t_s:
            i -= 1
        return i


class BootClock:
    """The vehicle's boot clock (s) from the ground station's monotonic clock (s).

    >>> c = BootClock()
    >>> c.observe(boot_s=10.0, arrival_s=105.03)
    >>> c.observe(boot_s=10.1, arrival_s=105.11)  # the fastest delivery so far
    >>> round(c.boot_from_monotonic(106.01), 3)
    11.0
    """

    def __init__(self, window: int = 30) -> None:  # ~1 s of samples: the offset drifts
        self._offsets: deque[float] = deque(maxlen=window)

    @property
    def known(self) -> bool:
        return bool(self._offsets)

    def observe(self, *, boot_s: float, arrival_s: float) -> None:
        if math.isfinite(boot_s) and math.isfinite(arrival_s):
            self._offsets.append(arrival_s - boot_s)

    def boot_from_monotonic(self, t_s: float) -> float:
        """The boot time of monotonic ``t_s``; NaN before the first sample."""
        if not self._offsets:
            return math.nan
        return t_s - min(self._offsets)

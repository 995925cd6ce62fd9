"""Wall time, process CPU time (all threads) and peak memory of each stage of a reconstruction."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

__all__ = ["StageClock"]

_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")


def _reset_peak() -> None:
    """Restart the kernel's peak-RSS counter of this process (Linux; elsewhere the peak is the
    process's peak so far)."""
    with suppress(OSError):
        _CLEAR_REFS.write_text("5")


def _peak_rss_mb() -> float:
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class StageClock:
    """Times of each stage and of the whole run; ``peak_rss_mb`` per stage (Linux: the peak
    resident memory during that stage alone)."""

    def __init__(self) -> None:
        self.wall_s: dict[str, float] = {}
        self.cpu_s: dict[str, float] = {}
        self.peak_rss_mb: dict[str, float] = {}
        self._t_all = time.perf_counter()
        self._cpu_all = time.process_time()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        _reset_peak()
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall_s[name] = time.perf_counter() - t0
            self.cpu_s[name] = time.process_time() - c0
            self.peak_rss_mb[name] = _peak_rss_mb()

    def total_wall_s(self) -> float:
        return time.perf_counter() - self._t_all

    def total_cpu_s(self) -> float:
        return time.process_time() - self._cpu_all

"""Wall time, process CPU time (all threads) and peak memory of each stage of a reconstruction."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["StageClock"]

# smaps_rollup counts the pages mapped now (a page-table walk; status' VmRSS comes from counters
# the kernel updates lazily per thread). Sampling, unlike the kernel's VmHWM, gives each stage its
# own peak without resetting the process's counters.
_ROLLUP = Path("/proc/self/smaps_rollup")
_SAMPLE_S = 0.05


def _rss_mb() -> float:
    """Resident memory of this process now (Linux), 0 where /proc is not there."""
    try:
        for line in _ROLLUP.read_text().splitlines():
            if line.startswith("Rss:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


class _PeakSampler:
    """The largest resident memory seen every 50 ms while a stage runs (a shorter spike can be
    missed)."""

    def __init__(self) -> None:
        self.peak_mb = _rss_mb()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rss-sampler", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(_SAMPLE_S):
            self.peak_mb = max(self.peak_mb, _rss_mb())

    def stop(self) -> float:
        self._stop.set()
        self._thread.join()
        return max(self.peak_mb, _rss_mb())


class StageClock:
    """Times of each stage and of the whole run, and ``peak_rss_mb``: the peak resident memory
    of the process during each stage (sampled)."""

    def __init__(self) -> None:
        self.wall_s: dict[str, float] = {}
        self.cpu_s: dict[str, float] = {}
        self.peak_rss_mb: dict[str, float] = {}
        self._t_all = time.perf_counter()
        self._cpu_all = time.process_time()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        sampler = _PeakSampler()
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall_s[name] = time.perf_counter() - t0
            self.cpu_s[name] = time.process_time() - c0
            self.peak_rss_mb[name] = sampler.stop()

    def total_wall_s(self) -> float:
        return time.perf_counter() - self._t_all

    def total_cpu_s(self) -> float:
        return time.process_time() - self._cpu_all

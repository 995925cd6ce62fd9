"""SIGTERM and SIGHUP (a closed terminal, a service stopped) land the drone instead of killing
the process: while :func:`landing_on_signals` is active they only raise an abort flag, which the
runner polls in every phase (app/runner.py) and answers with hold, then land. Ctrl-C (SIGINT)
stays a KeyboardInterrupt, which the runner answers the same way.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType

__all__ = ["AbortFlag", "any_abort", "landing_on_signals"]

log = logging.getLogger(__name__)

LANDING_SIGNALS = tuple(
    s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None
)


class AbortFlag:
    """A callable that returns True once a landing signal (or :meth:`set`) arrived."""

    def __init__(self) -> None:
        self.reason: str | None = None

    def set(self, reason: str) -> None:
        if self.reason is None:
            self.reason = reason

    def __call__(self) -> bool:
        return self.reason is not None


def any_abort(*aborts: Callable[[], bool] | None) -> Callable[[], bool]:
    """One abort callable that is True when any of ``aborts`` is."""
    given = [a for a in aborts if a is not None]
    return lambda: any(a() for a in given)


@contextlib.contextmanager
def landing_on_signals(signals: tuple[int, ...] = LANDING_SIGNALS) -> Iterator[AbortFlag]:
    """Within the block, the landing signals set the yielded flag; the old handlers come back.

    Outside the main thread (where Python cannot install handlers) the flag is yielded
    unarmed and a warning logged.
    """
    flag = AbortFlag()
    if threading.current_thread() is not threading.main_thread():
        log.warning("signals are not watched outside the main thread: SIGTERM will not land")
        yield flag
        return

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if flag():
            log.warning("%s again: still landing", name)
        else:
            log.error("%s: holding and landing", name)
        flag.set(f"{name}: hold and land")

    previous = {s: signal.signal(s, on_signal) for s in signals}
    try:
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)

"""Checks on the numbers an incoming MAVLink message carries: a NaN, an infinity or an absurd
value is refused by the handler (acked DENIED / MISSION_INVALID, logged), never acted on."""

from __future__ import annotations

import logging
import math
from typing import Any

__all__ = ["finite_or_none", "in_range", "refuse"]

log = logging.getLogger("orbitscan.sitl")


def finite_or_none(value: Any) -> float | None:
    """``value`` as a float, or None when it is NaN, infinite or not a number at all."""
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return x if math.isfinite(x) else None


def in_range(value: Any, low: float, high: float) -> bool:
    """True when ``value`` is a finite number within [low, high]."""
    x = finite_or_none(value)
    return x is not None and low <= x <= high


def refuse(kind: str, reason: str) -> None:
    """Log one line for a refused message."""
    log.warning("SITL: %s refused: %s", kind, reason)

"""Shared CLI plumbing: one console, JSON output, unit parsing, one-line errors."""

from __future__ import annotations

import json
import math
import re
from typing import Any

from rich.console import Console

from orbitscan.io.jsonable import to_jsonable

__all__ = [
    "CliError",
    "console",
    "err_console",
    "parse_length_m",
    "parse_xy",
    "print_json",
]

console = Console()
err_console = Console(stderr=True)


class CliError(ValueError):
    """A user error the CLI reports as one line, exit code 2."""


_LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "km": 1e3, "": 1.0}


def parse_length_m(text: str, *, what: str = "length", default_unit: str = "m") -> float:
    """Parse '2mm', '1.5cm', '0.02m' or a bare number (in ``default_unit``) into metres.

    >>> parse_length_m("2mm"), parse_length_m("1.5cm"), parse_length_m("3")
    (0.002, 0.015, 3.0)
    """
    m = re.fullmatch(r"\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*(mm|cm|m|km)?\s*(?:/px)?\s*", text)
    if not m:
        raise CliError(f"{what} {text!r} is not a length; use e.g. 2mm, 1.5cm, 0.02m")
    unit = m.group(2) if m.group(2) is not None else default_unit
    value = float(m.group(1)) * _LENGTH_UNITS[unit]
    if not math.isfinite(value):
        raise CliError(f"{what} {text!r} is not finite")
    return value


def parse_xy(text: str, *, what: str, n: int = 2) -> tuple[float, ...]:
    """Parse 'a,b' (or 'a,b,c' with n=3) into floats."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        example = ",".join(["1.5"] * n)
        raise CliError(f"{what} {text!r} must be {n} comma-separated numbers, e.g. {example}")
    return values


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout (no rich markup)."""
    print(json.dumps(to_jsonable(obj), indent=2, sort_keys=False))

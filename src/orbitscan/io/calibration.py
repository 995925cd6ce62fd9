"""Marker calibration files: a small TOML file with one ``[marker]`` table."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

from orbitscan.core.markers.calibration_table import calibration_from_table, calibration_to_table
from orbitscan.core.markers.colour import MarkerCalibration

__all__ = ["load_calibration", "save_calibration"]

_HEADER = "# orbitscan marker colour calibration (8-bit RGB; HSV_FULL hue units)\n"


def save_calibration(calibration: MarkerCalibration, path: str | Path) -> None:
    """Write the calibration as a small TOML file (``[marker]`` table)."""
    text = _HEADER + tomli_w.dumps({"marker": calibration_to_table(calibration)})
    Path(path).write_text(text, encoding="utf-8")


def load_calibration(path: str | Path) -> MarkerCalibration:
    """Read a calibration written by :func:`save_calibration`.

    A missing or malformed file raises ``ValueError`` naming the file and the bad field.
    """
    p = Path(path)
    source = f"calibration file {str(p)!r}"
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{source} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{source} cannot be read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source} is not valid TOML: {exc}") from None
    table = data.get("marker")
    if not isinstance(table, dict):
        raise ValueError(f"{source} has no [marker] table")
    return calibration_from_table(table, source)

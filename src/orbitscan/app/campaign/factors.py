"""The factors a campaign may vary, and how a level becomes a key of the fly or scene file.

Every factor is a key of the scene file (wind, sun, markers), of the fly configuration
(controller, shots, analysis latency, detector, any ``[mission]`` key as ``mission.<key>``), a
simulator fault (``fault``), or the scene itself (``scene``: a shipped scene, a file, or a
variant named in the campaign's ``[scenes]``). A level's value is checked here by type; the
fly and scene models then check its range when the campaign is expanded, before anything runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from orbitscan.app.faults import FAULT_HELP, parse_faults

__all__ = [
    "FACTORS",
    "MARKER_COLOURS",
    "FactorSpec",
    "apply_levels",
    "check_level",
    "factor_names_help",
    "fault_specs",
]

Kind = Literal["number", "integer", "text", "flag"]


@dataclass(frozen=True, kw_only=True, slots=True)
class FactorSpec:
    """One factor: its value type and the file key it sets (``target`` and ``key``)."""

    name: str
    kind: Kind
    target: Literal["scene", "fly", "fault", "special"]
    key: tuple[str, ...] = ()
    help: str = ""


# The marker colours the project measured (benchmarks/mission.py's red and orange balls).
MARKER_COLOURS: dict[str, tuple[int, int, int]] = {
    "red": (200, 25, 30),
    "orange": (235, 110, 20),
}

FACTORS: dict[str, FactorSpec] = {
    f.name: f
    for f in (
        FactorSpec(name="scene", kind="text", target="special",
                   help="shipped scene name, scene file, or a [scenes] variant"),
        FactorSpec(name="wind_speed_m_s", kind="number", target="scene",
                   key=("wind", "speed_m_s")),
        FactorSpec(name="wind_from_deg", kind="number", target="scene",
                   key=("wind", "from_deg")),
        FactorSpec(name="gust_std_m_s", kind="number", target="scene",
                   key=("wind", "gust_std_m_s")),
        FactorSpec(name="gust_ratio", kind="number", target="special",
                   help="gust std as a fraction of the mean wind speed"),
        FactorSpec(name="sun_elevation_deg", kind="number", target="scene",
                   key=("sun", "elevation_deg")),
        FactorSpec(name="sun_azimuth_deg", kind="number", target="scene",
                   key=("sun", "azimuth_deg")),
        FactorSpec(name="sun_backlit", kind="flag", target="scene", key=("sun", "backlit")),
        FactorSpec(name="marker_count", kind="integer", target="scene",
                   key=("markers", "count")),
        FactorSpec(name="marker_colour", kind="text", target="special",
                   help=f"{', '.join(MARKER_COLOURS)} or #rrggbb"),
        FactorSpec(name="controller", kind="text", target="fly", key=("controller",)),
        FactorSpec(name="shots", kind="integer", target="fly", key=("shots",)),
        FactorSpec(name="analysis_latency_s", kind="number", target="fly",
                   key=("analysis_latency_s",)),
        FactorSpec(name="detector", kind="text", target="fly", key=("detector",)),
        FactorSpec(name="fault", kind="text", target="fault",
                   help=f"'none' or fault specs separated by spaces ({FAULT_HELP})"),
    )
}  # fmt: skip
_MISSION = "mission."
_HEX = re.compile(r"#([0-9a-fA-F]{2})([0-9a-fA-F]{2})([0-9a-fA-F]{2})")


def factor_names_help() -> str:
    """The accepted factor names, for error messages."""
    return ", ".join([*FACTORS, "mission.<key of the fly config's [mission] table>"])


def _spec(name: str) -> FactorSpec:
    if name in FACTORS:
        return FACTORS[name]
    if name.startswith(_MISSION) and len(name) > len(_MISSION):
        return FactorSpec(name=name, kind="text", target="fly", key=("mission", name[8:]))
    raise ValueError(f"unknown factor {name!r}; accepted: {factor_names_help()}")


def check_level(name: str, value: Any) -> Any:
    """``value`` as a level of factor ``name``, checked by type (a ValueError names both)."""
    spec = _spec(name)
    shown = f"factor {name} level {str(value)[:40]!r}"
    if not isinstance(value, str | int | float | bool):
        raise ValueError(f"{shown}: accepted a number, text or true/false, not a table or list")
    is_number = isinstance(value, int | float) and not isinstance(value, bool)
    if is_number and not math.isfinite(float(value)):
        raise ValueError(f"{shown}: accepted a finite number")
    if name.startswith(_MISSION):
        if not (is_number or isinstance(value, str | bool)):
            raise ValueError(f"{shown}: accepted a number, text or true/false")
        return value
    if spec.kind == "number" and not is_number:
        raise ValueError(f"{shown}: accepted a number")
    if spec.kind == "integer" and not (is_number and float(value).is_integer()):
        raise ValueError(f"{shown}: accepted a whole number")
    if spec.kind == "flag" and not isinstance(value, bool):
        raise ValueError(f"{shown}: accepted true or false")
    if spec.kind == "text" and not isinstance(value, str):
        raise ValueError(f"{shown}: accepted text ({spec.help or 'a name'})")
    if name == "marker_colour":
        _rgb(str(value))
    if name == "fault":
        fault_specs(str(value))
    return int(value) if spec.kind == "integer" else value


def _rgb(value: str) -> list[int]:
    if value in MARKER_COLOURS:
        return list(MARKER_COLOURS[value])
    m = _HEX.fullmatch(value)
    if m is None:
        raise ValueError(
            f"factor marker_colour level {value!r}; accepted: {', '.join(MARKER_COLOURS)} "
            "or #rrggbb"
        )
    return [int(g, 16) for g in m.groups()]


def fault_specs(value: str) -> tuple[str, ...]:
    """The fault specs of a ``fault`` level (``"none"``: none), each checked."""
    specs = tuple(value.split()) if value.strip().lower() != "none" else ()
    parse_faults(specs)
    return specs


def _set(doc: dict[str, Any], key: tuple[str, ...], value: Any) -> None:
    for part in key[:-1]:
        doc = doc.setdefault(part, {})
        if not isinstance(doc, dict):
            raise ValueError(f"key {'.'.join(key)}: {part} is not a table")
    doc[key[-1]] = value


def apply_levels(
    levels: Mapping[str, Any], fly: dict[str, Any], scene: dict[str, Any]
) -> tuple[str, ...]:
    """Set each factor's level in the fly and scene documents (in place); returns the fault
    specs. ``scene`` (the choice of scene) is made before, by the caller; ``gust_ratio`` is
    applied last, on the mission's wind speed."""
    faults: tuple[str, ...] = ()
    for name, value in levels.items():
        spec = _spec(name)
        if spec.target == "scene":
            _set(scene, spec.key, value)
        elif spec.target == "fly":
            _set(fly, spec.key, value)
        elif spec.target == "fault":
            faults = fault_specs(value)
        elif name == "marker_colour":
            _set(scene, ("markers", "rgb"), _rgb(value))
    if "gust_ratio" in levels:
        wind = scene.get("wind", {})
        speed = wind.get("speed_m_s", 0.0) if isinstance(wind, dict) else None
        if not isinstance(speed, int | float) or isinstance(speed, bool):
            raise ValueError("factor gust_ratio needs the scene's wind.speed_m_s as a number")
        _set(scene, ("wind", "gust_std_m_s"), float(levels["gust_ratio"]) * speed)
    return faults

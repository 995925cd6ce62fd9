"""QGroundControl .plan files for the mission verbs: checked before anything is sent (a missing
file, bad JSON or a malformed item is one clear error), and written back from the items a
vehicle holds."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.exports import plan_envelope

__all__ = ["PlanFile", "plan_document_from_items", "read_plan", "write_plan_items"]

MAX_PLAN_BYTES = 16 * 2**20
MAX_ITEMS = 10_000  # MAVLink's mission count is 16 bits; QGC plans stay far below
_PLAN_HINT = "a QGroundControl .plan (JSON with fileType 'Plan' and mission.items)"


@dataclass(frozen=True, kw_only=True, slots=True)
class PlanFile:
    """A checked .plan: its path, the number of SimpleItems and complex items, and the planned
    home position (lat, lon degrees; alt metres AMSL) when it gives one."""

    path: Path
    simple_items: int
    complex_items: int
    home: tuple[float, float, float] | None


def read_plan(path: Path | str) -> PlanFile:
    """Check a .plan file; ValueError (or OSError for an unreadable file) says what is wrong.

    The items themselves are converted by MAVSDK's ``import_qgroundcontrol_mission`` on
    upload; this check refuses what it would choke on or misread.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file; give {_PLAN_HINT}")
    if p.stat().st_size > MAX_PLAN_BYTES:
        raise ValueError(f"{p}: {p.stat().st_size} bytes is too big for a .plan")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{p}: not valid JSON ({exc.msg} at line {exc.lineno}); give {_PLAN_HINT}"
        ) from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ValueError(f"{p}: fileType is not 'Plan'; give {_PLAN_HINT}")
    mission = doc.get("mission")
    if not isinstance(mission, dict):
        raise ValueError(f"{p}: no mission in it; give {_PLAN_HINT}")
    items = mission.get("items")
    if not isinstance(items, list) or not items:
        raise ValueError(f"{p}: mission.items is missing or empty; give {_PLAN_HINT}")
    if len(items) > MAX_ITEMS:
        raise ValueError(f"{p}: {len(items)} items; at most {MAX_ITEMS} are accepted")
    simple = complex_ = 0
    for i, item in enumerate(items):
        kind = item.get("type") if isinstance(item, dict) else None
        if kind == "SimpleItem":
            _check_simple(p, i, item)
            simple += 1
        elif kind == "ComplexItem":
            complex_ += 1
        else:
            raise ValueError(f"{p}: item {i + 1} is not a SimpleItem or ComplexItem")
    return PlanFile(path=p, simple_items=simple, complex_items=complex_, home=_home(p, mission))


def _check_simple(p: Path, i: int, item: dict[str, Any]) -> None:
    where = f"{p}: item {i + 1}"
    for key in ("command", "frame"):
        value = item.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 65535:
            raise ValueError(f"{where}: {key} {value!r} is not a whole number 0..65535")
    params = item.get("params")
    if not isinstance(params, list) or len(params) != 7:
        raise ValueError(f"{where}: params must be a list of 7 numbers (null = unset)")
    for j, v in enumerate(params):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isinf(v):
            raise ValueError(f"{where}: param{j + 1} {v!r} is not a finite number or null")
    if item.get("frame") in (0, 3, 5, 6, 10, 11) and params[4] is not None:
        lat, lon = params[4], params[5]
        if lon is None or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ValueError(f"{where}: latitude/longitude {lat}, {lon} are out of range")


def _home(p: Path, mission: dict[str, Any]) -> tuple[float, float, float] | None:
    home = mission.get("plannedHomePosition")
    if home is None:
        return None
    ok = isinstance(home, list) and len(home) == 3
    ok = ok and all(isinstance(v, (int, float)) and math.isfinite(v) for v in home)
    if not ok or not (-90 <= home[0] <= 90 and -180 <= home[1] <= 180):
        raise ValueError(f"{p}: plannedHomePosition {home!r} is not [lat, lon, alt]")
    return float(home[0]), float(home[1]), float(home[2])


def plan_document_from_items(
    items: list[Any], *, home: tuple[float, float, float] | None, firmware: int
) -> dict[str, Any]:
    """A .plan (JSON-ready dict) holding MAVLink mission items (``seq``, ``frame``,
    ``command``, ``autocontinue``, ``param1..4``, ``x``/``y`` in degE7 for global frames, ``z``),
    all as SimpleItems: what QGroundControl writes for a downloaded mission."""
    out: list[dict[str, Any]] = []
    for n, it in enumerate(items):
        global_frame = int(it.frame) in (0, 3, 5, 6, 10, 11)
        x = it.x * 1e-7 if global_frame else float(it.x)
        y = it.y * 1e-7 if global_frame else float(it.y)
        params = [it.param1, it.param2, it.param3, it.param4, x, y, it.z]
        out.append(
            {
                "type": "SimpleItem",
                "autoContinue": bool(it.autocontinue),
                "command": int(it.command),
                "doJumpId": n + 1,
                "frame": int(it.frame),
                "params": [None if math.isnan(float(v)) else float(v) for v in params],
            }
        )
    mission: dict[str, Any] = {
        "version": 2,
        "firmwareType": firmware,
        "vehicleType": 2,  # MAV_TYPE_QUADROTOR
        "cruiseSpeed": 5,
        "hoverSpeed": 5,
        "items": out,
    }
    if home is not None:
        mission["plannedHomePosition"] = list(home)
    return plan_envelope(mission)


def write_plan_items(
    path: Path | str, items: list[Any], *, home: tuple[float, float, float] | None, firmware: int
) -> Path:
    """Write ``items`` as a .plan (atomically); returns the path."""
    p = Path(path)
    doc = plan_document_from_items(items, home=home, firmware=firmware)
    write_text_atomic(p, json.dumps(doc, indent=2) + "\n")
    return p

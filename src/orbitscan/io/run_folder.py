"""A run folder that is flown again: refused, replaced whole, or continued; never mixed.

A folder holds a run when it has a flight log, a poses.csv or photos in images/. Replacing it
deletes the earlier run's files and folders named by the caller, including what was built from
them (the reconstruction in colmap/): a model of the old photos next to new ones would be
stale. Any other file in the folder (the user's own) is left alone.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.jsonable import to_jsonable

__all__ = [
    "MISSION_STATE",
    "clear_previous_run",
    "describe_run",
    "holds_run",
    "read_mission_state",
    "write_mission_state",
]


def holds_run(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds an earlier run (a flight log, poses.csv or photos)."""
    run_dir = Path(run_dir)
    if (run_dir / "flight.jsonl").is_file() or (run_dir / "poses.csv").is_file():
        return True
    images = run_dir / "images"
    return images.is_dir() and any(images.glob("*.jpg"))


def describe_run(run_dir: Path) -> str:
    """A few words on the run in ``run_dir``: ``"12 photos, a flight log, a model"``."""
    run_dir = Path(run_dir)
    images = run_dir / "images"
    n = len(list(images.glob("*.jpg"))) if images.is_dir() else 0
    parts = [f"{n} photo{'s' if n != 1 else ''}"]
    if (run_dir / "flight.jsonl").is_file():
        parts.append("a flight log")
    models = [m for m in ("colmap", "model") if (run_dir / m).is_dir()]
    if models:
        parts.append("a reconstruction (" + ", ".join(f"{m}/" for m in models) + ")")
    return ", ".join(parts)


def clear_previous_run(run_dir: Path, *, files: Iterable[str], folders: Iterable[str]) -> None:
    """Delete an earlier run's ``files`` and ``folders`` in ``run_dir``, if it holds a run
    (:func:`holds_run`); any other file in it is left alone.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     run = Path(d)
    ...     for name in ("poses.csv", "notes.txt"):
    ...         _ = (run / name).write_text("x")
    ...     clear_previous_run(run, files=["poses.csv"], folders=["images", "colmap"])
    ...     sorted(p.name for p in run.iterdir())
    ['notes.txt']
    """
    run_dir = Path(run_dir)
    if not holds_run(run_dir):
        return
    for name in files:
        (run_dir / name).unlink(missing_ok=True)
    for name in folders:
        if (run_dir / name).is_dir():
            shutil.rmtree(run_dir / name)


MISSION_STATE = "mission.json"


def write_mission_state(run_dir: Path, state: dict[str, Any]) -> None:
    """Replace the run's ``mission.json`` (where the job stands: sortie, photos, progress)
    atomically: a reader or a crash finds the old state or the new, never half of one."""
    text = json.dumps(to_jsonable(state), indent=1, sort_keys=True) + "\n"
    write_text_atomic(Path(run_dir) / MISSION_STATE, text)


def read_mission_state(run_dir: Path) -> dict[str, Any] | None:
    """The run's ``mission.json`` (None when it has none; ValueError when it is not JSON)."""
    path = Path(run_dir) / MISSION_STATE
    if not path.is_file():
        return None
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a mission state ({exc})") from exc
    if not isinstance(state, dict):
        raise ValueError(f"{path}: not a mission state (a JSON object)")
    return state

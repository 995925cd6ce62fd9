"""A run folder that is flown again: what an earlier run wrote is replaced, nothing else."""

from __future__ import annotations

import shutil
from collections.abc import Iterable
from pathlib import Path

__all__ = ["clear_previous_run"]


def clear_previous_run(run_dir: Path, *, files: Iterable[str], folders: Iterable[str]) -> None:
    """Delete an earlier run's ``files`` and ``folders`` in ``run_dir``, if it holds a run.

    A folder is taken as a run folder only when it holds a ``flight.jsonl``; any other file in
    it (the user's own) is left alone.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     run = Path(d)
    ...     for name in ("flight.jsonl", "notes.txt"):
    ...         _ = (run / name).write_text("x")
    ...     clear_previous_run(run, files=["flight.jsonl"], folders=["images"])
    ...     sorted(p.name for p in run.iterdir())
    ['notes.txt']
    """
    run_dir = Path(run_dir)
    if not (run_dir / "flight.jsonl").is_file():
        return
    for name in files:
        (run_dir / name).unlink(missing_ok=True)
    for name in folders:
        if (run_dir / name).is_dir():
            shutil.rmtree(run_dir / name)

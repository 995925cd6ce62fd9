"""flight.jsonl: one JSON object per line for every analysed frame, command, photo and event.

Each line is written and flushed at once, so the file is valid up to the last complete line even
after a crash. Records carry ``t_s`` (vehicle clock) and ``kind`` (``frame``, ``command``,
``photo``, ``event``); the ``command`` records are the mission's command history. A resumed run
appends its sortie to the same log, its clock moved on past the last record (``t_offset_s``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

from orbitscan.io.jsonable import to_jsonable

__all__ = ["FlightLog", "last_time", "read_flight_log"]


class FlightLog:
    """Append-only JSON-lines writer.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with FlightLog(Path(d) / "flight.jsonl") as log:
    ...         log.write("event", 0.0, message="start", value=float("nan"))
    ...     read_flight_log(Path(d) / "flight.jsonl")
    [{'t_s': 0.0, 'kind': 'event', 'message': 'start', 'value': None}]
    """

    def __init__(self, path: Path, *, t_offset_s: float = 0.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.t_offset_s = float(t_offset_s)  # added to every record's t_s (a later sortie)
        _drop_torn_line(self.path)
        self._fh: IO[str] | None = self.path.open("a", encoding="utf-8")
        self.records = 0

    def write(self, kind: str, t_s: float, **fields: Any) -> None:
        """Append one record (NaN and inf become null; numpy values become JSON numbers)."""
        if self._fh is None:
            raise ValueError(f"flight log {self.path} is closed")
        t = float(t_s) + self.t_offset_s if self.t_offset_s else float(t_s)
        record = {"t_s": round(t, 4), "kind": kind, **fields}
        self._fh.write(json.dumps(to_jsonable(record), separators=(",", ":")) + "\n")
        self._fh.flush()
        self.records += 1

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _drop_torn_line(path: Path) -> None:
    """A killed writer may leave a last line without its end: cut it before appending."""
    if not path.is_file() or path.stat().st_size == 0:
        return
    with path.open("rb+") as fh:
        fh.seek(-1, 2)
        if fh.read(1) == b"\n":
            return
        fh.seek(0)
        data = fh.read()
        fh.truncate(data.rfind(b"\n") + 1)


def last_time(path: Path) -> float | None:
    """The largest finite ``t_s`` in a flight log (None: no log, or no timed record)."""
    p = Path(path)
    if not p.is_file():
        return None
    times = [r["t_s"] for r in read_flight_log(p) if isinstance(r.get("t_s"), int | float)]
    return max(times) if times else None


def read_flight_log(path: Path) -> list[dict[str, Any]]:
    """All complete records of a flight log (a truncated last line is skipped)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"flight log {p} does not exist")
    out: list[dict[str, Any]] = []
    for line in p.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return out

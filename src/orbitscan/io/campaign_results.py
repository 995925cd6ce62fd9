"""The campaign results table: one Parquet row per mission (or per batch reconstruction).

Columns, in this order (``factor.*`` and ``metric.*`` depend on the campaign):

=================  ========  ==============================================================
``mission_id``     string    stable hash of the mission's factors and seed
``campaign``       string    the campaign's name
``index``          int64     the mission's place in the campaign's design (0-based)
``kind``           string    ``"mission"`` or ``"reconstruct"``
``factor.<name>``  float64   a number factor's level; string for any other level
``seed``           int64     the simulator's seed (``-1``: not known, a reconstruction)
``ok``             bool      landed with its round complete and no error (a reconstruction:
                             its report is complete)
``land_reason``    string    why the mission landed ("" for a reconstruction)
``error``          string    the error that ended it, "" if none
``metric.<key>``   float64   every numeric figure of the summary, nested keys joined by dots
``wall_s``         float64   wall-clock seconds of the task
``cpu_s``          float64   CPU seconds of the task's process
``worker_max_rss_mb`` float64 the worker process's peak resident memory so far (MB; a worker
                             runs many tasks: what a worker needs), null if not measured
``attempts``       int64     how many times the task was started (a killed worker: > 1)
``code_version``   string    package version + git commit (``+dirty``)
``replay``         string    the command that does that mission again
=================  ========  ==============================================================

A campaign folder holds ``results.parquet`` (the compacted table) and ``parts/`` (one file per
mission finished since the last compaction, written atomically the moment it finishes).
:func:`read_results` reads either the table file or the whole folder (parts win over the table:
they are newer), so a campaign stopped halfway keeps every mission it finished.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from orbitscan.io.atomic import open_atomic

__all__ = [
    "FACTOR_PREFIX",
    "METRIC_PREFIX",
    "PARTS_DIR",
    "RESULTS_FILE",
    "compact_results",
    "factor_columns",
    "flatten_metrics",
    "metric_columns",
    "read_results",
    "results_table",
    "write_part",
    "write_rows",
]

FACTOR_PREFIX = "factor."
METRIC_PREFIX = "metric."
RESULTS_FILE = "results.parquet"
PARTS_DIR = "parts"

_HEAD: tuple[tuple[str, pa.DataType], ...] = (
    ("mission_id", pa.string()),
    ("campaign", pa.string()),
    ("index", pa.int64()),
    ("kind", pa.string()),
)
_MIDDLE: tuple[tuple[str, pa.DataType], ...] = (
    ("seed", pa.int64()),
    ("ok", pa.bool_()),
    ("land_reason", pa.string()),
    ("error", pa.string()),
)
_TAIL: tuple[tuple[str, pa.DataType], ...] = (
    ("wall_s", pa.float64()),
    ("cpu_s", pa.float64()),
    ("worker_max_rss_mb", pa.float64()),
    ("attempts", pa.int64()),
    ("code_version", pa.string()),
    ("replay", pa.string()),
)
_FIXED = {name: kind for name, kind in (*_HEAD, *_MIDDLE, *_TAIL)}
_OPTIONAL = ("worker_max_rss_mb",)  # null where not measured
_KINDS = ("mission", "reconstruct")
_ID = re.compile(r"[0-9a-zA-Z_-]{1,64}")


def flatten_metrics(summary: Mapping[str, Any], *, skip: Iterable[str] = ()) -> dict[str, float]:
    """Every numeric value of ``summary`` as ``metric.<key>`` floats, nested dicts' keys joined
    by dots; booleans, strings, lists and the keys in ``skip`` (top level) are left out.

    >>> flatten_metrics({"images": 9, "plan": {"time_s": 1.5, "text": "x"}, "ok": True})
    {'metric.images': 9.0, 'metric.plan.time_s': 1.5}
    """
    skipped = set(skip)
    out: dict[str, float] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            out[METRIC_PREFIX + prefix] = float(value)

    for key, value in summary.items():
        if key not in skipped:
            walk(str(key), value)
    return out


def _check_row(row: Mapping[str, Any]) -> None:
    missing = [name for name in _FIXED if name not in row and name not in _OPTIONAL]
    if missing:
        raise ValueError(f"campaign row lacks {missing}; every row needs {list(_FIXED)}")
    if row["kind"] not in _KINDS:
        raise ValueError(f"campaign row kind {row['kind']!r}; accepted: {', '.join(_KINDS)}")
    if not _ID.fullmatch(str(row["mission_id"])):
        raise ValueError(f"campaign row mission_id {row['mission_id']!r}: 1-64 of [0-9a-zA-Z_-]")
    unknown = [
        k for k in row if k not in _FIXED and not k.startswith((FACTOR_PREFIX, METRIC_PREFIX))
    ]
    if unknown:
        raise ValueError(
            f"campaign row has unknown column(s) {unknown}; accepted: {list(_FIXED)}, "
            "factor.<name>, metric.<key>"
        )


def _factor_type(values: Sequence[Any]) -> pa.DataType:
    given = [v for v in values if v is not None]
    if given and all(isinstance(v, int | float) and not isinstance(v, bool) for v in given):
        return pa.float64()
    return pa.string()


def _factor_value(value: Any, kind: pa.DataType) -> Any:
    if value is None:
        return None
    if kind == pa.float64():
        return float(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def results_table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """The rows as a table with the schema of this module (columns in its order; a factor or
    metric a row lacks is null there).

    >>> t = results_table([dict(mission_id="a1", campaign="c", index=0, kind="mission",
    ...     seed=3, ok=True, land_reason="round complete", error="", wall_s=1.0, cpu_s=0.9,
    ...     attempts=1, code_version="0.1.0", replay="orbitscan fly --seed 3",
    ...     **{"factor.wind_speed_m_s": 3, "metric.images": 9.0})])
    >>> t.column_names[4], t.schema.field("factor.wind_speed_m_s").type, t.num_rows
    ('factor.wind_speed_m_s', DataType(double), 1)
    """
    for row in rows:
        _check_row(row)
    factors = sorted({k for r in rows for k in r if k.startswith(FACTOR_PREFIX)})
    metrics = sorted({k for r in rows for k in r if k.startswith(METRIC_PREFIX)})
    fields: list[pa.Field] = [pa.field(n, t) for n, t in _HEAD]
    factor_types = {f: _factor_type([r.get(f) for r in rows]) for f in factors}
    fields += [pa.field(f, factor_types[f]) for f in factors]
    fields += [pa.field(n, t) for n, t in _MIDDLE]
    fields += [pa.field(m, pa.float64()) for m in metrics]
    fields += [pa.field(n, t) for n, t in _TAIL]
    columns: dict[str, list[Any]] = {f.name: [] for f in fields}
    for row in rows:
        for name in columns:
            value = row.get(name)
            if name in factor_types:
                value = _factor_value(value, factor_types[name])
            elif name.startswith(METRIC_PREFIX):
                value = None if value is None else float(value)
            columns[name].append(value)
    return pa.table(columns, schema=pa.schema(fields))


def _write_table(path: Path, table: pa.Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open_atomic(path) as fh:
        pq.write_table(table, fh)


def write_rows(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``rows`` (dicts keyed by column name) as one Parquet file, atomically."""
    path = Path(path)
    _write_table(path, results_table(rows))
    return path


def write_part(folder: Path, row: Mapping[str, Any]) -> Path:
    """One finished mission's row as ``folder/parts/<mission_id>.parquet`` (atomic; a task Ray
    ran twice writes the same file, so the table keeps one row per mission)."""
    _check_row(row)
    return write_rows(Path(folder) / PARTS_DIR / f"{row['mission_id']}.parquet", [row])


def _rows_of(table: pa.Table) -> list[dict[str, Any]]:
    rows = table.to_pylist()
    for row in rows:
        for key, value in list(row.items()):
            if value is None and key.startswith((FACTOR_PREFIX, METRIC_PREFIX)):
                del row[key]  # a factor or metric this row lacks: absent, not a value
    return rows


def _read_rows(path: Path) -> list[dict[str, Any]]:
    try:
        return _rows_of(pq.read_table(path))
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"{path}: not a readable Parquet results table ({exc})") from exc


def _folder_rows(folder: Path) -> list[dict[str, Any]]:
    by_id: dict[str, dict[str, Any]] = {}
    table = folder / RESULTS_FILE
    if table.is_file():
        by_id.update((r["mission_id"], r) for r in _read_rows(table))
    parts = folder / PARTS_DIR
    if parts.is_dir():
        for part in sorted(parts.glob("*.parquet")):
            by_id.update((r["mission_id"], r) for r in _read_rows(part))
    return sorted(by_id.values(), key=lambda r: (r["index"], r["mission_id"]))


def read_results(path: Path) -> pa.Table:
    """The results of a campaign: its folder (``results.parquet`` plus ``parts/``) or one
    Parquet file. One row per mission, ordered by ``index``.

    Raises
    ------
    ValueError
        When the path is neither, or a file is not a results table.
    """
    path = Path(path)
    if path.is_dir():
        rows = _folder_rows(path)
        if not rows and not (path / RESULTS_FILE).is_file():
            raise ValueError(
                f"{path}: no campaign results here; accepted: a campaign folder (with "
                f"{RESULTS_FILE} or {PARTS_DIR}/) or a results .parquet file"
            )
        return results_table(rows)
    if not path.is_file():
        raise ValueError(f"{path}: no such file or folder; accepted: a campaign results folder")
    return results_table(_read_rows(path))


def compact_results(folder: Path) -> Path:
    """Fold ``parts/`` into ``results.parquet`` (written atomically first, then the folded parts
    removed: a crash in between leaves parts that say the same as the table)."""
    folder = Path(folder)
    parts = sorted((folder / PARTS_DIR).glob("*.parquet")) if (folder / PARTS_DIR).is_dir() else []
    rows = _folder_rows(folder)
    out = write_rows(folder / RESULTS_FILE, rows)
    for part in parts:
        part.unlink(missing_ok=True)
    return out


def factor_columns(table: pa.Table) -> list[str]:
    """The table's ``factor.*`` column names."""
    return [c for c in table.column_names if c.startswith(FACTOR_PREFIX)]


def metric_columns(table: pa.Table) -> list[str]:
    """The table's ``metric.*`` column names."""
    return [c for c in table.column_names if c.startswith(METRIC_PREFIX)]

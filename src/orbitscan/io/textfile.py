"""Reading small input files (worlds, polygons, Moving AI maps) safely: size-capped UTF-8 text,
and JSON or TOML whose every failure is one ValueError naming the file and the problem."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["MAX_INPUT_BYTES", "load_json", "load_toml", "read_text_file"]

MAX_INPUT_BYTES = 64 * 1024 * 1024  # the largest Moving AI map is a few MB, a world a few kB


def read_text_file(path: Path | str, what: str, *, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The text of ``path`` (UTF-8), or ValueError naming ``what`` and ``path`` when it is
    missing, not a file, larger than ``max_bytes`` or not UTF-8 text."""
    p = Path(path)
    if not p.is_file():
        kind = "is not a file" if p.exists() else "does not exist"
        raise ValueError(f"{what} {p} {kind}; accepted: the path of a UTF-8 text file")
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise ValueError(
                f"{what} {p} is {size / 2**20:.1f} MiB; accepted: at most {max_bytes / 2**20:g} MiB"
            )
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read {what} {p}: {exc.strerror or exc}") from exc
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{what} {p} is not UTF-8 text (byte {exc.start}); accepted: a UTF-8 text file"
        ) from None


def load_json(text: str, path: Path | str) -> Any:
    """Parse JSON; a syntax error or absurd nesting is one ValueError naming ``path``."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})"
        ) from None
    except RecursionError:
        raise ValueError(f"{path}: not valid JSON (nested too deeply)") from None


def load_toml(text: str, path: Path | str) -> dict[str, Any]:
    """Parse TOML; a syntax error or absurd nesting is one ValueError naming ``path``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: not valid TOML (nested too deeply)") from None

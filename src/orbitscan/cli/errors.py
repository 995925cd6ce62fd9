"""The CLI's error edge: any exception becomes one line on stderr and an exit code.

A user error (a bad value, a bad file, a job too big for the machine) is one line
``orbitscan: error: <what is wrong>; <what is accepted>`` and exit code 2. Anything else is a bug:
one line ``orbitscan: internal error: ...`` naming the file its traceback was saved to, exit 1.
Never a traceback on the terminal.

The third-party exception types (shapely, OpenCV, pydantic) are looked up in ``sys.modules``
only: an exception of a library that was never imported cannot have been raised, and importing
it here would slow every ``orbitscan --help``.
"""

from __future__ import annotations

import errno
import os
import re
import sys
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

__all__ = ["EXIT_INTERNAL", "EXIT_USER", "describe_user_error", "one_line", "save_traceback"]

EXIT_USER = 2
EXIT_INTERNAL = 1

# COLMAP's checks (THROW_CHECK_*) prefix the message with "[file.cc:line]".
_COLMAP_MESSAGE = re.compile(r"^\s*\[[\w./-]+\.(?:cc|h|cpp):\d+\]")

_OS_HINTS = {
    errno.ENOENT: "check the path",
    errno.EEXIST: "choose another name or remove it first",
    errno.EISDIR: "give a file name, not a folder",
    errno.ENOTDIR: "give a folder, not a file",
    errno.EACCES: "choose a path you may read and write",
    errno.EPERM: "choose a path you may read and write",
    errno.EROFS: "choose a path on a writable disk",
    errno.ENOSPC: "free some disk space or write elsewhere",
    errno.EDQUOT: "free some disk space or write elsewhere",
    errno.ENAMETOOLONG: "give a shorter path",
    errno.EADDRINUSE: "choose another port or stop the program using it",
    errno.EADDRNOTAVAIL: "give an address of this machine, e.g. 127.0.0.1",
}


def one_line(text: str) -> str:
    """``text`` on one line: line breaks (with the spaces around them) become '; '.

    >>> one_line("bad value\\n  for x\\n")
    'bad value; for x'
    """
    return re.sub(r"\s*[\r\n]+\s*", "; ", text.strip())


def _module_type(module: str, name: str) -> type[BaseException] | None:
    mod = sys.modules.get(module)
    typ = getattr(mod, name, None) if mod is not None else None
    return typ if isinstance(typ, type) and issubclass(typ, BaseException) else None


def _is(exc: BaseException, module: str, name: str) -> bool:
    typ = _module_type(module, name)
    return typ is not None and isinstance(exc, typ)


def _os_error(exc: OSError) -> str:
    if exc.errno is None or not exc.strerror:
        return str(exc) or type(exc).__name__  # raised with a message of our own
    paths = [p for p in (exc.filename, exc.filename2) if p is not None]
    where = " -> ".join(repr(os.fsdecode(p)) for p in paths)
    hint = _OS_HINTS.get(exc.errno)
    return f"{exc.strerror}" + (f": {where}" if where else "") + (f"; {hint}" if hint else "")


def _validation_error(exc: BaseException) -> str:
    errors = exc.errors()  # type: ignore[attr-defined]
    parts = [
        f"{'.'.join(str(x) for x in e.get('loc', ())) or 'value'}: {e.get('msg', '')}"
        for e in errors[:5]
    ]
    more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
    return "; ".join(parts) + more


def describe_user_error(exc: BaseException) -> str | None:
    """The one-line message of a user error, or ``None`` when ``exc`` is a bug.

    >>> describe_user_error(ValueError("--height nan is not accepted"))
    '--height nan is not accepted'
    >>> describe_user_error(MemoryError()).startswith("out of memory")
    True
    >>> describe_user_error(KeyError("x")) is None
    True
    """
    if isinstance(exc, MemoryError):
        detail = f" ({exc})" if str(exc) else ""
        return (
            f"out of memory{detail}: the job needs more memory than this machine has; "
            "ask for a smaller job (fewer photos or levels, a coarser grid, a smaller area)"
        )
    if _is(exc, "shapely.errors", "ShapelyError"):
        return f"invalid geometry ({exc}); check the polygon and the numbers that shape it"
    if _is(exc, "cv2", "error"):
        what = getattr(exc, "err", "") or str(exc)
        func = getattr(exc, "func", "")
        where = f" in {func}" if func else ""
        return f"image processing failed (OpenCV: {what}{where}); check the image files and sizes"
    if isinstance(exc, RuntimeError) and _COLMAP_MESSAGE.match(str(exc)):
        return f"COLMAP failed: {exc}; check the run folder's images and the reconstruct options"
    if _is(exc, "orbitscan.vehicles.base", "VehicleError"):  # the autopilot refused or is gone
        return f"the vehicle: {exc}; the run folder keeps what was written"
    if _is(exc, "pydantic", "ValidationError"):
        return f"invalid settings: {_validation_error(exc)}"
    if isinstance(exc, UnicodeDecodeError):
        return (
            f"a file is not UTF-8 text ({exc.reason} at byte {exc.start}); "
            "give a text file of the expected kind"
        )
    if _is(exc, "tomllib", "TOMLDecodeError"):
        return f"not valid TOML ({exc}); give a TOML file of the expected kind"
    if _is(exc, "json", "JSONDecodeError"):
        return f"not valid JSON ({exc}); give a JSON file of the expected kind"
    if isinstance(exc, OSError):
        return _os_error(exc)
    if isinstance(exc, ValueError):
        return str(exc) or type(exc).__name__
    return None


def _crash_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "orbitscan"


def save_traceback(exc: BaseException, argv: Sequence[str]) -> Path:
    """Write the traceback of ``exc`` (with the command line) to a new crash file; its path.

    The file goes to ``$XDG_CACHE_HOME/orbitscan`` (``~/.cache/orbitscan``), or to the temp
    folder when that cannot be written. ``OSError`` when neither can.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{time.time_ns() % 1_000_000_000:09d}"
    text = (
        f"orbitscan {' '.join(argv)}\n"
        f"python {sys.version.split()[0]}, pid {os.getpid()}\n\n"
        + "".join(traceback.format_exception(exc))
    )
    last: OSError | None = None
    name = f"crash-{stamp}-{os.getpid()}.txt"
    for folder, prefix in ((_crash_dir(), ""), (Path(tempfile.gettempdir()), "orbitscan-")):
        path = folder / f"{prefix}{name}"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with open(path, "x", encoding="utf-8") as f:
                f.write(text)
        except OSError as e:
            last = e
            continue
        return path
    assert last is not None
    raise last

"""Replace a file in one step: written next to it, flushed to the disk, then renamed over it, so
a reader (or a crash, or a power cut) sees the old content or the new, never half of it.

The write goes to ``<name>.tmp``; the file is fsynced before the rename and the folder after it
(the rename itself is then on the disk too). A failed write removes the ``.tmp`` and raises the
first error, so a full disk leaves no empty ``.tmp`` behind. Inside :func:`without_fsync` the
writes stay atomic but are not flushed to the disk (a campaign task, flown again whole if its
worker dies, app/campaign/tasks.py: ~320 fsyncs of a mission's wall time saved).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO

__all__ = [
    "append_durable",
    "fsync_dir",
    "open_atomic",
    "without_fsync",
    "write_bytes_atomic",
    "write_text_atomic",
]

_SKIP_FSYNC = [0]  # how many without_fsync blocks are open in this process


@contextlib.contextmanager
def without_fsync() -> Iterator[None]:
    """Inside the block, atomic writes and appends are not flushed to the disk (os.fsync)."""
    _SKIP_FSYNC[0] += 1
    try:
        yield
    finally:
        _SKIP_FSYNC[0] -= 1


def _fsync(fd: int) -> None:
    if not _SKIP_FSYNC[0]:
        os.fsync(fd)


def fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (a new or renamed file in it) to the disk; a no-op where the
    system cannot open folders (Windows)."""
    if _SKIP_FSYNC[0]:
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on a folder: nothing more can be done
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def open_atomic(path: Path) -> Iterator[IO[bytes]]:
    """A binary file that replaces ``path`` when the block ends without an error.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = Path(d) / "a.bin"
    ...     with open_atomic(p) as fh:
    ...         _ = fh.write(b"new")
    ...     p.read_bytes(), sorted(x.name for x in Path(d).iterdir())
    (b'new', ['a.bin'])
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with tmp.open("wb") as fh:
            yield fh
            fh.flush()
            _fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_dir(path.parent)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically and durably (see :func:`open_atomic`)."""
    with open_atomic(path) as fh:
        fh.write(data)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically and durably (see :func:`open_atomic`)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def append_durable(path: Path, text: str, *, header: str | None = None) -> None:
    """Append ``text`` (UTF-8) to ``path`` and flush it to the disk; ``header`` first when the
    file is new or empty. A new file's folder entry is flushed too."""
    path = Path(path)
    new = not path.exists()
    with path.open("a", encoding="utf-8", newline="") as fh:
        if header is not None and fh.tell() == 0:
            fh.write(header)
        fh.write(text)
        fh.flush()
        _fsync(fh.fileno())
    if new:
        fsync_dir(path.parent)

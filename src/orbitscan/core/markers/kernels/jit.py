"""The decorator of the marker kernels: numba's njit with its on-disk cache, tolerant and whole.

numba keys a cached function on its own source file (the index sits in ``__pycache__`` next to
it, or under ``NUMBA_CACHE_DIR``/the user cache for a read-only install, and holds a hash of that
file). A kernel calling a helper of another kernel file would then load stale machine code after
the helper's file changed: the stamp of every kernel of this package covers all its kernel files.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from numba import njit  # type: ignore[import-untyped]
from numba.core.caching import FunctionCache  # type: ignore[import-untyped]

log = logging.getLogger(__name__)

_PACKAGE = __name__.rpartition(".")[0]  # the kernels package
_cache_warned = False
# One cache per kernel source file of the package: their locators give the files' stamps.
_file_caches: dict[str, _TolerantCache] = {}


def _warn_no_cache(reason: object) -> None:
    global _cache_warned
    if not _cache_warned:
        _cache_warned = True
        log.warning(
            "numba cannot cache the marker kernels (%s): they are compiled in this process "
            "on first use (tens of seconds); set NUMBA_CACHE_DIR to a writable directory",
            reason,
        )


def package_stamp() -> tuple[tuple[str, Any], ...]:
    """(file name, numba's source stamp) of every kernel file of the package, sorted by name."""
    return tuple(
        sorted(
            (Path(path).name, cache._impl.locator.get_source_stamp())
            for path, cache in _file_caches.items()
        )
    )


class _TolerantCache(FunctionCache):  # type: ignore[misc]
    """numba's on-disk cache, with a failed read or write a warning instead of an error.

    For a kernel of this package the index is stamped with every kernel file (numba stamps it
    with the function's own file), so a change in any of them recompiles all kernels.
    """

    def __init__(self, py_func: Callable[..., Any]) -> None:
        super().__init__(py_func)
        self._in_package = py_func.__module__.startswith(_PACKAGE + ".")
        if self._in_package:
            _file_caches.setdefault(py_func.__code__.co_filename, self)

    def _stamp_with_package(self) -> None:
        # Set at use, not at decoration: by the first call every kernel file is imported.
        if self._in_package:
            self._cache_file._source_stamp = package_stamp()

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            self._stamp_with_package()
            return super().load_overload(sig, target_context)
        except OSError as e:
            _warn_no_cache(e)
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            self._stamp_with_package()
            super().save_overload(sig, data)
        except OSError as e:
            _warn_no_cache(e)


def cached_njit(fn: Callable[..., Any] | None = None, *, inline: bool = False) -> Any:
    """``njit(cache=True, nogil=True)``, without the cache where numba cannot keep one.

    numba raises at decoration when no cache directory is writable (a read-only install and
    no writable home: RuntimeError "no locator available"), and a cache directory that fails
    later raises OSError at the first call's save; both fall back to compiling in-process,
    with one logged warning. ``inline``: the function's code is inlined into its callers (numba
    ``inline="always"``), for a step of a kernel's inner loop.
    """
    if fn is None:
        return functools.partial(cached_njit, inline=inline)
    how: Literal["always", "never"] = "always" if inline else "never"
    try:
        disp: Any = njit(cache=True, nogil=True, inline=how)(fn)
    except RuntimeError as e:
        _warn_no_cache(e)
        return njit(nogil=True, inline=how)(fn)
    if isinstance(getattr(disp, "_cache", None), FunctionCache):
        disp._cache = _TolerantCache(fn)  # what Dispatcher.enable_caching does, tolerant
    return disp

"""numba's on-disk cache for the package's kernels, made safe on read-only file systems.

``@njit(cache=True)`` asks numba for a cache directory when the function is *decorated*, i.e. at import. numba tries
``NUMBA_CACHE_DIR`` (if set), the ``__pycache__`` next to the source, then a user-wide directory under ``HOME``
(``~/.cache/numba``). In a read-only container (read-only site-packages *and* read-only ``HOME``) none is writable and
the import itself fails with ``RuntimeError: cannot cache function '_pinv_svd': no locator available``.

:func:`njit` here is numba's ``njit`` with one more step when that happens, for the decorated function only:

1. cache in a private per-user directory under the temp dir (``<tmp>/redundant_avoid_numba-<uid>``, mode 0700,
   used only if it is owned by this user and no one else can write to it: numba's cache index is a pickle, so a
   directory another user could plant files in must never be read);
2. else do not cache (every process compiles again: ~25 s for everything the envs use).

Either way one :class:`RuntimeWarning` per process says so, and nothing else changes: the same compiled code runs.
numba's global settings (``numba.config.CACHE_DIR``) are touched only for the duration of one decoration, so other
packages' numba caching is unaffected.
"""

from __future__ import annotations

import os
import stat
import tempfile
import threading
import warnings
from collections.abc import Callable
from typing import Any

import numba
import numba.core.config

__all__ = ["fallback_cache_dir", "njit"]

_lock = threading.Lock()
_warned = False


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``, used as ``@njit`` or ``@njit(cache=True, ...)``; with ``cache=True`` it falls back to a private
    temp directory, then to no cache, instead of failing where numba finds no writable cache directory."""
    if len(args) == 1 and callable(args[0]) and not options:
        return _decorate(args[0], {})
    if args:
        raise TypeError("njit takes the function, or keyword options only (no signatures)")
    return lambda func: _decorate(func, options)


def fallback_cache_dir() -> str | None:
    """The private per-user cache directory used when numba finds none (created if missing), or ``None`` when it
    cannot be created or is not safe (not a directory of ours, or writable by others)."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    path = os.path.join(tempfile.gettempdir(), f"redundant_avoid_numba-{uid}")
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != uid) or st.st_mode & 0o022:
        return None
    return path


def _decorate(func: Callable[..., Any], options: dict[str, Any]) -> Any:
    if not options.get("cache"):
        return numba.njit(**options)(func)
    try:
        return numba.njit(**options)(func)
    except RuntimeError as exc:
        if "cannot cache" not in str(exc):
            raise
    cache_dir = fallback_cache_dir()
    if cache_dir is not None:
        with _lock:
            saved = numba.core.config.CACHE_DIR
            numba.core.config.CACHE_DIR = cache_dir  # read once, when the locator is made for this function
            try:
                dispatcher = numba.njit(**options)(func)
            except RuntimeError:
                dispatcher = None
            finally:
                numba.core.config.CACHE_DIR = saved
        if dispatcher is not None:
            _warn_once(f"numba cannot write its cache next to the package or under HOME (read-only file system); "
                       f"compiled kernels are cached in {cache_dir} instead")
            return dispatcher
    _warn_once("numba cannot write its cache next to the package, under HOME or in the temp dir (read-only file "
               "system); compiled kernels are not cached, so each process compiles them again (~25 s)")
    return numba.njit(**{**options, "cache": False})(func)


def _warn_once(message: str) -> None:
    global _warned
    with _lock:
        if _warned:
            return
        _warned = True
    warnings.warn(message, RuntimeWarning, stacklevel=4)

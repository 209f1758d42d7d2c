"""numba's on-disk cache for the package's kernels: portable, shippable, and safe on read-only file systems.

Every ``cache=True`` function defined in this package's files (``@njit`` below *and* a plain
``@numba.njit(cache=True)``; no list to maintain) gets a :class:`PackageCacheLocator`: the cache lives inside the
package, in ``redundant_avoid_env/_numba_cache/`` (a subpackage's functions in the same relative folder under it, e.g.
``_numba_cache/kernels/``; a wheel ships it, see :mod:`redundant_avoid_env.warm`), and its source stamp is the
SHA-256 of the source file's contents and of the kernels' package's (whose functions it may inline), not their
mtimes, so it stays valid wherever the package is copied. numba still keys each entry by Python and numba version,
bytecode and CPU (another CPU: a miss, one :class:`RuntimeWarning`).

Where the cache is read and written, the first that is writable: ``NUMBA_CACHE_DIR`` if set (and only it, as numba
means it); the package's ``_numba_cache/``; ``~/.cache/numba``; a private per-user directory under the temp dir
(mode 0700, owned by this user and writable by nobody else: numba's index is a pickle); else no cache. In the third
and fourth case the shipped entries are copied there first. numba's global settings are touched only for the
duration of one decoration. The README ("The compiled kernels' cache") tells the whole story.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable
from typing import Any

import numba
import numba.core.config
from numba.core import caching

__all__ = ["CACHE_DIR", "PACKAGE_DIR", "PackageCacheLocator", "cache_key", "fallback_cache_dir", "njit",
           "read_manifest", "record_in_manifest"]

#: The package's own folder (every ``.py`` file under it is served by :class:`PackageCacheLocator`).
PACKAGE_DIR = os.path.dirname(os.path.realpath(__file__))
#: The cache inside the package: what a checkout writes and a wheel ships.
CACHE_DIR = os.path.join(PACKAGE_DIR, "_numba_cache")
#: The compiled kernels' package: a cached function may inline (compile into itself) functions of these files, while
#: numba stamps its entry with the function's own file only; so every entry's stamp covers them too (an edit of a
#: kernel there would otherwise leave the entries of its callers elsewhere stale).
KERNELS_DIR = os.path.join(PACKAGE_DIR, "kernels")
#: Written next to the shipped cache by :func:`redundant_avoid_env.warm.warm_cache` (JSON, no pickle).
MANIFEST_NAME = "manifest.json"

_lock = threading.RLock()
_warned = False
_seeded: set[tuple[str, str]] = set()
_checked_cpu = False
_fallback_in_use: str | None = None  # the private temp cache while _decorate decorates with it


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``, used as ``@njit`` or ``@njit(cache=True, ...)``; with ``cache=True`` it falls back to a private
    temp directory, then to no cache, instead of failing where no cache directory is writable."""
    if len(args) == 1 and callable(args[0]) and not options:
        return _decorate(args[0], {})
    if args:
        raise TypeError("njit takes the function, or keyword options only (no signatures)")
    return lambda func: _decorate(func, options)


def fallback_cache_dir() -> str | None:
    """The private per-user cache directory used when nothing else is writable (created if missing), or ``None``
    when it cannot be created or is not safe (not a directory of ours, or writable by others)."""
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


def cache_key() -> list[str]:
    """What numba keys this machine's cache entries by: ``[numba version, Python version, target triple, CPU name,
    CPU features]`` (entries made under another key are misses)."""
    from numba.core.registry import cpu_target

    python = f"{sys.version_info[0]}.{sys.version_info[1]}"
    return [numba.__version__, python, *(str(part) for part in cpu_target.target_context.codegen().magic_tuple())]


def read_manifest(cache_dir: str) -> list[list[str]] | None:
    """The :func:`cache_key` values a cache folder holds entries for (its ``manifest.json``); ``None`` if none."""
    try:
        with open(os.path.join(cache_dir, MANIFEST_NAME), encoding="utf-8") as f:
            keys = json.load(f)["keys"]
        return [[str(part) for part in key] for key in keys]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def record_in_manifest(cache_dir: str) -> None:
    """Add this machine's :func:`cache_key` to ``cache_dir``'s manifest (JSON: never a pickle)."""
    keys = read_manifest(cache_dir) or []
    key = cache_key()
    if key in keys:
        return
    os.makedirs(cache_dir, exist_ok=True)
    path = os.path.join(cache_dir, MANIFEST_NAME)
    tmp = f"{path}.tmp.{os.getpid()}.{threading.get_ident()}"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump({"keys": [*keys, key]}, f, indent=1)
    os.replace(tmp, path)


@functools.cache
def _source_hash(path: str, mtime_ns: int, size: int) -> str:
    # Memoised per (path, mtime, size): hashed once per process, again if the file changes while it runs.
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _sources_stamp(py_file: str) -> str:
    """SHA-256 over the contents of ``py_file`` and of every module of the kernels' package (see KERNELS_DIR)."""
    try:
        shared = sorted(os.path.join(KERNELS_DIR, name) for name in os.listdir(KERNELS_DIR) if name.endswith(".py"))
    except OSError:
        shared = []
    digest = hashlib.sha256()
    for path in dict.fromkeys([py_file, *shared]):
        st = os.stat(path)
        digest.update(_source_hash(path, st.st_mtime_ns, st.st_size).encode())
    return digest.hexdigest()


class PackageCacheLocator(caching._CacheLocator):
    """numba cache locator for this package's files: the cache moves with the package, its stamp is the source's
    content hash (not its mtime and size); see the module docstring for where it is written."""

    def __init__(self, py_func: Callable[..., Any], py_file: str, cache_path: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = cache_path

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self) -> tuple[str, str]:
        return ("sha256", _sources_stamp(self._py_file))

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> PackageCacheLocator | None:
        real = os.path.realpath(py_file)
        try:
            ours = os.path.isfile(real) and os.path.commonpath([real, PACKAGE_DIR]) == PACKAGE_DIR
        except ValueError:  # another drive (Windows)
            ours = False
        if not ours:
            return None  # not ours: numba's own locators decide
        relative = os.path.relpath(os.path.dirname(real), PACKAGE_DIR)
        shipped = os.path.normpath(os.path.join(CACHE_DIR, relative))
        subpath = cls.get_suitable_cache_subpath(real)
        candidates = []  # (folder, seed it from the shipped cache)
        if numba.core.config.CACHE_DIR:
            # NUMBA_CACHE_DIR as numba means it: that folder only (a fresh one is "no cache at all", which is what
            # scripts/bench_env.py --cold-start measures); the private temp fallback of _decorate is seeded.
            candidates.append((os.path.join(numba.core.config.CACHE_DIR, subpath),
                               numba.core.config.CACHE_DIR == _fallback_in_use))
        candidates.append((shipped, False))
        from numba.misc.appdirs import AppDirs

        candidates.append((os.path.join(AppDirs(appname="numba", appauthor=False).user_cache_dir, subpath), True))
        for path, seed in candidates:
            locator = cls(py_func, real, path)
            try:
                locator.ensure_cache_path()
            except OSError:
                continue
            if seed:
                _seed(shipped, path)
            _check_cpu_once(shipped, path)
            return locator
        return None


def _register() -> None:
    # First in numba's list, so it also serves functions decorated with plain numba.njit(cache=True) in this
    # package; for every other file from_function returns None and numba's own locators run as before.
    classes = list(caching.CacheImpl._locator_classes)
    if PackageCacheLocator not in classes:
        caching.CacheImpl._locator_classes = [PackageCacheLocator, *classes]


_register()


def _seed(shipped: str, target: str) -> None:
    """Copy the shipped cache entries into the writable cache ``target`` where its copy is missing or older
    (index last, each file replaced atomically, so a concurrent reader sees the old or the new entry)."""
    key = (shipped, target)
    with _lock:
        if key in _seeded:
            return
        _seeded.add(key)
    try:
        names = os.listdir(shipped)
    except OSError:
        return
    for index in (name for name in names if name.endswith(".nbi")):
        source, dest = os.path.join(shipped, index), os.path.join(target, index)
        try:
            if os.path.exists(dest) and os.stat(dest).st_mtime >= os.stat(source).st_mtime:
                continue
            base = index[:-len(".nbi")]
            for name in [n for n in names if n.startswith(base + ".") and n.endswith(".nbc")] + [index]:
                _copy_atomic(os.path.join(shipped, name), os.path.join(target, name))
        except OSError:
            continue  # a miss then: the function compiles


def _copy_atomic(source: str, dest: str) -> None:
    tmp = f"{dest}.tmp.{os.getpid()}.{threading.get_ident()}"
    try:
        shutil.copy2(source, tmp)
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _check_cpu_once(shipped_path: str, cache_path: str) -> None:
    """One warning per process when the shipped cache was made for another CPU or numba/Python version (its entries
    will miss); the writable cache then records this machine, so the next process (which hits) does not warn."""
    global _checked_cpu
    with _lock:
        if _checked_cpu:
            return
        _checked_cpu = True
    # The shipped folder's own manifest (warm_cache writes one per cache folder), else the package cache's.
    shipped = read_manifest(shipped_path) or read_manifest(CACHE_DIR)
    if shipped is None:
        return  # no shipped cache: nothing to explain
    try:
        key = cache_key()
    except Exception:  # noqa: BLE001 - a diagnostic only; numba reports real problems when it compiles
        return
    if key in shipped or key in (read_manifest(cache_path) or []):
        return
    made = ", ".join(f"{k[3]!r} (numba {k[0]}, Python {k[1]})" for k in shipped)
    _warn_once(f"the shipped numba cache was compiled for {made}; this machine is {key[3]!r} (numba {key[0]}, "
               f"Python {key[1]}): the kernels compile once (~20 s) and are cached in {cache_path}")
    try:
        record_in_manifest(cache_path)
    except OSError:
        pass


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
            global _fallback_in_use
            saved = numba.core.config.CACHE_DIR
            numba.core.config.CACHE_DIR = _fallback_in_use = cache_dir  # read once, when the locator is made
            try:
                dispatcher = numba.njit(**options)(func)
            except RuntimeError:
                dispatcher = None
            finally:
                numba.core.config.CACHE_DIR = saved
                _fallback_in_use = None
        if dispatcher is not None:
            _warn_once(f"numba cannot write its cache next to the package or under HOME (read-only file system); "
                       f"compiled kernels are cached in {cache_dir} instead")
            return dispatcher
    _warn_once("numba cannot write its cache next to the package, under HOME or in the temp dir (read-only file "
               "system); compiled kernels are not cached, so each process compiles them again (~20 s)")
    return numba.njit(**{**options, "cache": False})(func)


def _warn_once(message: str) -> None:
    global _warned
    with _lock:
        if _warned:
            return
        _warned = True
    warnings.warn(message, RuntimeWarning, stacklevel=4)

"""The package's numba cache moves with the package (``redundant_avoid_env._jit.PackageCacheLocator``).

A cache made in one folder is used after the package is copied elsewhere with new mtimes (a wheel install, a fresh
clone), is rejected once the source changes, and a cache made for another CPU is a miss with one warning. Each case
runs fresh interpreters on copies of the package (so the checkout's own cache is not touched), and reads numba's
own cache statistics (``dispatcher.stats``: hits and misses per signature) to tell a load from a compile.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numba
import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "redundant_avoid_env"

CHILD = r"""
import json, warnings
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from redundant_avoid_env import _jit, kernels
    wrapped = float(kernels.wrap_angle(4.0))
    stats = kernels.wrap_angle.stats
    if "record" in __import__("sys").argv:
        _jit.record_in_manifest(stats.cache_path)
print(json.dumps({
    "file": __import__("redundant_avoid_env").__file__,
    "wrapped": wrapped,
    "hits": sum(stats.cache_hits.values()),
    "misses": sum(stats.cache_misses.values()),
    "cache_path": stats.cache_path,
    "warnings": [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)],
}))
"""


def _copy_package(site: Path) -> Path:
    shutil.copytree(PACKAGE, site / "redundant_avoid_env",
                    ignore=shutil.ignore_patterns("__pycache__", "_numba_cache"))
    return site / "redundant_avoid_env"


def _run(site: Path, home: Path, *args: str, **extra_env: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")}
    env.update(HOME=str(home), PYTHONPATH=str(site), **extra_env)
    proc = subprocess.run([sys.executable, "-c", CHILD, *args], env=env, cwd=site, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(result["file"]).resolve().parent == (site / "redundant_avoid_env").resolve()
    assert result["wrapped"] == pytest.approx(4.0 - 2 * 3.141592653589793)
    return result


def _touch_all(root: Path, when: float) -> None:
    for path in [root, *root.rglob("*")]:
        os.utime(path, (when, when))


def test_cache_made_in_one_folder_is_used_after_a_copy_with_new_mtimes(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    first = _copy_package(tmp_path / "a")
    made = _run(tmp_path / "a", home)
    assert (made["misses"], made["hits"]) == (1, 0)
    # The kernels' subpackage caches in the same relative folder under the package's cache.
    assert Path(made["cache_path"]).resolve() == (first / "_numba_cache" / "kernels").resolve()
    assert list((first / "_numba_cache" / "kernels").glob("geometry.wrap_angle-*.nbi"))
    assert not list(first.glob("__pycache__/*.nbi")) and not list(home.rglob("*"))

    # Installed elsewhere: another absolute path, and every file with another mtime (as pip or git leave them).
    shutil.copytree(first, tmp_path / "b" / "redundant_avoid_env")
    second = tmp_path / "b" / "redundant_avoid_env"
    _touch_all(second, time.time() + 3600)
    moved = _run(tmp_path / "b", home)
    assert (moved["misses"], moved["hits"]) == (0, 1), moved
    assert Path(moved["cache_path"]).resolve() == (second / "_numba_cache" / "kernels").resolve()
    assert moved["warnings"] == []

    # A changed source (same line numbers, same bytecode: only the contents' hash differs) is a miss.
    source = second / "kernels" / "geometry.py"
    source.write_text(source.read_text() + "\n# an edit\n")
    edited = _run(tmp_path / "b", home)
    assert (edited["misses"], edited["hits"]) == (1, 0), edited
    # So is an edit of another module of the kernels' package: an entry may hold kernels inlined from there.
    again = _run(tmp_path / "b", home)
    assert (again["misses"], again["hits"]) == (0, 1), again
    other = second / "kernels" / "settings.py"
    other.write_text(other.read_text() + "\n# an edit\n")
    edited = _run(tmp_path / "b", home)
    assert (edited["misses"], edited["hits"]) == (1, 0), edited


def test_cache_made_for_another_cpu_is_a_miss_with_one_warning(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    package = _copy_package(tmp_path / "a")
    _run(tmp_path / "a", home, "record")  # this machine's entry, and its key in the manifest
    assert json.loads((package / "_numba_cache" / "kernels" / "manifest.json").read_text())["keys"]

    other = _run(tmp_path / "a", home, NUMBA_CPU_NAME="generic")  # numba keys entries by CPU name and features
    assert (other["misses"], other["hits"]) == (1, 0), other
    assert len(other["warnings"]) == 1 and "'generic'" in other["warnings"][0], other["warnings"]
    # The new entry was added next to the first: both CPUs now load, and neither warns again.
    again = _run(tmp_path / "a", home, NUMBA_CPU_NAME="generic")
    assert (again["misses"], again["hits"], again["warnings"]) == (0, 1, [])
    here = _run(tmp_path / "a", home)
    assert (here["misses"], here["hits"], here["warnings"]) == (0, 1, [])


def test_numba_cache_dir_is_used_as_is(tmp_path: Path) -> None:
    # NUMBA_CACHE_DIR: that folder only, as numba means it (a fresh one is the "no cache" of the cold-start bench);
    # the seeding of the user-wide and temp caches is in test_readonly_import.py.
    home = tmp_path / "home"
    home.mkdir()
    _copy_package(tmp_path / "a")
    _run(tmp_path / "a", home)  # the package's own cache holds the entry
    user_dir = tmp_path / "numba-cache"
    fresh = _run(tmp_path / "a", home, NUMBA_CACHE_DIR=str(user_dir))
    assert (fresh["misses"], fresh["hits"]) == (1, 0), fresh
    assert Path(fresh["cache_path"]).resolve().is_relative_to(user_dir.resolve())
    again = _run(tmp_path / "a", home, NUMBA_CACHE_DIR=str(user_dir))
    assert (again["misses"], again["hits"]) == (0, 1), again


def test_every_cached_function_of_the_package_gets_the_locator() -> None:
    # No list: kernels' @njit(cache=True) and planning's plain @numba.njit(cache=True) alike.
    from redundant_avoid_env import _jit, kernels, planning

    for dispatcher in (kernels.task_rows, kernels.wrap_angle, planning._ik):
        assert isinstance(dispatcher._cache._impl.locator, _jit.PackageCacheLocator), dispatcher

    def outside(x):  # defined in tests/, not in the package: numba's own locators as before
        return x + 1

    foreign = numba.njit(cache=True)(outside)
    assert not isinstance(foreign._cache._impl.locator, _jit.PackageCacheLocator)

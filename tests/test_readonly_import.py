"""Importing the package on a read-only file system (read-only package folder and read-only HOME) must work.

numba's ``cache=True`` used to fail at import there (``RuntimeError: cannot cache function '_pinv_svd': no locator
available``). Each case runs a fresh interpreter on a copy of the package whose folder, HOME (and, in the last case,
the temp dir) are really read-only: read-only bind mounts in a private mount namespace when we are root (root
ignores permission bits), plain permission bits otherwise. A copy that ships a numba cache (as a wheel does) loads
from it even so: the entries are copied into the private temp cache first.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "redundant_avoid_env"

CHILD = r"""
import json, os, sys, tempfile, warnings
tempfile.tempdir = os.environ.get("TMPDIR") or None  # the temp dir under test, even when it is read-only
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import numpy as np
    import redundant_avoid_env
    from redundant_avoid_env import kernels
    wrapped = float(kernels.wrap_angle(4.0))  # compiles (and caches, where it can) a small kernel
print(json.dumps({
    "file": redundant_avoid_env.__file__,
    "wrapped": wrapped,
    "hits": sum(kernels.wrap_angle.stats.cache_hits.values()),
    "misses": sum(kernels.wrap_angle.stats.cache_misses.values()),
    "cache_warnings": [str(w.message) for w in caught if "cache" in str(w.message).lower()],
}))
"""

_MOUNT = (
    'for d in "$@"; do mount --bind "$d" "$d" && mount -o remount,bind,ro "$d" "$d" || exit 97; done; '
    'exec "$PY" -c "$CHILD"'
)


def _can_unshare() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True)
    return probe.returncode == 0


def _run_readonly(tmp_path: Path, readonly_tmpdir: bool, shipped: bool = False, readonly_home: bool = True) -> dict:
    root = tmp_path / "site"
    shutil.copytree(PACKAGE, root / "redundant_avoid_env", ignore=shutil.ignore_patterns("__pycache__",
                                                                                         "_numba_cache"))
    home = tmp_path / "home"
    home.mkdir()
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    readonly = [root] + ([home] if readonly_home else []) + ([tmpdir] if readonly_tmpdir else [])
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH",
                                                            "REDUNDANT_AVOID_BACKEND")}
    env.update(HOME=str(home), TMPDIR=str(tmpdir), PYTHONPATH=str(root), PY=sys.executable, CHILD=CHILD)
    if shipped:  # made while still writable, in the package's own _numba_cache (as a wheel ships it)
        made = subprocess.run([sys.executable, "-c", CHILD], env=env, cwd=tmp_path, capture_output=True, text=True,
                              timeout=300)
        assert made.returncode == 0 and '"misses": 1' in made.stdout, made.stderr[-3000:]
    shipped_files = sorted(root.rglob("*.nb[ic]"))
    if os.geteuid() == 0:
        if not _can_unshare():
            pytest.skip("running as root without mount namespaces: cannot make a folder read-only for root")
        cmd = ["unshare", "-m", "--propagation", "private", "sh", "-c", _MOUNT, "sh", *map(str, readonly)]
    else:
        for top in readonly:
            for path in [top, *top.rglob("*")]:
                if path.is_dir():
                    path.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
        cmd = [sys.executable, "-c", CHILD]
    try:
        proc = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    finally:
        for top in readonly:
            for path in [top, *top.rglob("*")]:
                if path.is_dir():
                    path.chmod(stat.S_IRWXU)
    assert proc.returncode != 97, f"could not mount read-only: {proc.stderr}"
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    # The copy was imported, not the checkout, and it really was read-only: nothing was written into it.
    assert Path(result["file"]).resolve().parent == (root / "redundant_avoid_env").resolve()
    assert sorted(root.rglob("*.nb[ic]")) == shipped_files
    result["home"] = home
    if readonly_home:
        assert not list(home.rglob("*"))
    assert result["wrapped"] == pytest.approx(4.0 - 2 * 3.141592653589793)
    result["tmpdir"] = tmpdir
    return result


def test_import_on_readonly_package_and_home_caches_in_private_temp_dir(tmp_path: Path) -> None:
    result = _run_readonly(tmp_path, readonly_tmpdir=False)
    assert len(result["cache_warnings"]) == 1, result["cache_warnings"]
    cache_dir = result["tmpdir"] / f"redundant_avoid_numba-{os.getuid()}"
    assert str(cache_dir) in result["cache_warnings"][0]
    assert list(cache_dir.rglob("geometry.wrap_angle-*.nbi")), "the kernel was not cached in the fallback directory"
    assert stat.S_IMODE(cache_dir.stat().st_mode) == 0o700


def test_readonly_install_loads_the_shipped_cache(tmp_path: Path) -> None:
    result = _run_readonly(tmp_path, readonly_tmpdir=False, shipped=True)
    assert (result["misses"], result["hits"]) == (0, 1), result
    assert len(result["cache_warnings"]) == 1, result["cache_warnings"]
    cache_dir = result["tmpdir"] / f"redundant_avoid_numba-{os.getuid()}"
    assert list(cache_dir.rglob("geometry.wrap_angle-*.nbi")), "the shipped entry was not copied to the temp cache"


def test_readonly_package_with_writable_home_loads_the_shipped_cache_from_home(tmp_path: Path) -> None:
    # A site-packages this user cannot write: numba's user-wide cache under HOME, seeded from the shipped entries.
    result = _run_readonly(tmp_path, readonly_tmpdir=False, shipped=True, readonly_home=False)
    assert (result["misses"], result["hits"]) == (0, 1), result
    assert result["cache_warnings"] == []
    assert list((result["home"] / ".cache" / "numba").rglob("geometry.wrap_angle-*.nbi"))


def test_import_with_nothing_writable_runs_uncached(tmp_path: Path) -> None:
    result = _run_readonly(tmp_path, readonly_tmpdir=True)
    assert len(result["cache_warnings"]) == 1, result["cache_warnings"]
    assert "not cached" in result["cache_warnings"][0]
    assert not list(result["tmpdir"].rglob("*"))


def test_unsafe_fallback_dir_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # numba's cache index is a pickle: a shared directory another user can write to must never be used.
    from redundant_avoid_env import _jit

    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    path = tmp_path / f"redundant_avoid_numba-{os.getuid()}"
    path.mkdir(mode=0o777)
    path.chmod(0o777)
    assert _jit.fallback_cache_dir() is None
    path.chmod(0o700)
    assert _jit.fallback_cache_dir() == str(path)


def test_writable_checkout_imports_without_warning() -> None:
    proc = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=300,
                          env={k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1])["cache_warnings"] == []

"""What an installed copy of quadenv does apart from a checkout (quadenv._jit): where
numba's cache lives, the digest that keeps the install-built kernel in use, and data read from the
installed package rather than from the checkout.

An installed quadenv never writes into its own folder: pip leaves files it did not install behind
when it uninstalls, and such a leftover ``quadenv/`` folder shadows a later editable install as an
empty namespace package; a read-only site-packages must work too. The cache tests copy the package
(as an installed copy: no ``pyproject.toml`` above it; or as a checkout: with it) and run a fresh
process that compiles a function of the copy. benchmarks/install_matrix.py installs for real.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadenv import _jit

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba is disabled in this process")

REPOSITORY = Path(__file__).resolve().parent.parent
PROBE = """
from quadenv._jit import njit


@njit
def probe(x):
    return 2.0 * x
"""
CHILD = """
import json
import warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    from quadenv import _cache_probe
    value = _cache_probe.probe(1.5)
print(json.dumps({"file": _cache_probe.__file__, "value": value,
                  "hits": sum(_cache_probe.probe.stats.cache_hits.values()),
                  "warnings": [str(w.message) for w in caught]}))
"""
CACHE_FILES = ("*.nbi", "*.nbc")


def copy_package(tmp_path: Path, checkout: bool) -> Path:
    """quadenv's sources copied to ``tmp_path/src`` with a probe function; as a checkout, with the
    project's ``pyproject.toml`` beside the package."""
    root = tmp_path / "src"
    shutil.copytree(REPOSITORY / "quadenv", root / "quadenv",
                    ignore=shutil.ignore_patterns("__pycache__", "*.so"))  # fmt: skip
    (root / "quadenv" / "_cache_probe.py").write_text(PROBE)
    if checkout:
        shutil.copy(REPOSITORY / "pyproject.toml", root / "pyproject.toml")
    return root


def run(root: Path, tmp_path: Path, **env_vars: str) -> dict:
    """The probe in a fresh interpreter importing quadenv from ``root``, from a folder outside it,
    with the user's cache directory under ``tmp_path`` (``XDG_CACHE_HOME``) unless given."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "QUADENV_DISABLE_JIT")}
    env.update({"PYTHONPATH": str(root), "XDG_CACHE_HOME": str(tmp_path / "user-cache"), **env_vars})
    cwd = tmp_path / "elsewhere"
    cwd.mkdir(exist_ok=True)
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=120, check=False)  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(result["file"]).is_relative_to(root), f"quadenv imported from {result['file']}"
    return result


def cache_files(folder: Path) -> list[Path]:
    return sorted(p for pattern in CACHE_FILES for p in folder.rglob(pattern))


def test_an_installed_copy_caches_in_the_user_s_cache_directory_not_in_the_package(tmp_path):
    root = copy_package(tmp_path, checkout=False)
    first = run(root, tmp_path)
    warm = run(root, tmp_path)
    assert (first["value"], first["hits"], warm["hits"]) == (3.0, 0, 1)
    assert cache_files(root) == []
    assert cache_files(tmp_path / "user-cache" / "numba")


def test_a_checkout_caches_beside_its_sources(tmp_path):
    root = copy_package(tmp_path, checkout=True)
    assert (run(root, tmp_path)["hits"], run(root, tmp_path)["hits"]) == (0, 1)
    assert cache_files(root / "quadenv" / "__pycache__")
    assert not (tmp_path / "user-cache").exists()


def test_numba_cache_dir_wins(tmp_path):
    root = copy_package(tmp_path, checkout=False)
    assert (run(root, tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))["hits"]) == 0
    assert cache_files(tmp_path / "numba-cache")
    assert cache_files(root) == []
    assert not (tmp_path / "user-cache").exists()


def test_no_writable_cache_directory_compiles_uncached_with_a_warning(tmp_path):
    root = copy_package(tmp_path, checkout=False)
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # a cache directory under a file cannot be made
    first = run(root, tmp_path, XDG_CACHE_HOME=str(blocked), NUMBA_CACHE_DIR=str(blocked / "numba"))
    second = run(root, tmp_path, XDG_CACHE_HOME=str(blocked), NUMBA_CACHE_DIR=str(blocked / "numba"))
    assert (first["value"], first["hits"], second["hits"]) == (3.0, 0, 0)
    assert any("numba's cache is off" in message for message in first["warnings"])
    assert cache_files(root) == []


def test_an_installed_copy_has_the_checkout_s_source_digest(tmp_path):
    # the install puts baselines/ and train/ inside the package; the built kernel records the
    # digest of the checkout it was built from
    installed = tmp_path / "quadenv"
    skip = shutil.ignore_patterns("__pycache__", "*.so")
    shutil.copytree(REPOSITORY / "quadenv", installed, ignore=skip)
    shutil.copytree(REPOSITORY / "baselines", installed / "baselines", ignore=skip)
    shutil.copytree(REPOSITORY / "train", installed / "train", ignore=skip)
    assert _jit.source_digest(str(installed)) == _jit.source_digest()


def test_the_baselines_read_their_data_from_their_own_package(monkeypatch):
    from quadenv.baselines import open_loop

    # as from a folder outside the checkout, where no top-level ``baselines`` is importable
    monkeypatch.setitem(sys.modules, "baselines", None)
    open_loop.figure2_climb_schedule.cache_clear()
    t, delta = open_loop.figure2_climb_schedule()
    assert t.shape == delta.shape and len(t) > 1

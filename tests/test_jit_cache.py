"""numba's disk cache never runs old code after an edit of quadenv's sources (quadenv._jit).

numba alone takes a cached function as fresh while its own file is unchanged; the env kernel
inlines functions of other files. Each test copies the package, runs fresh processes against the
copy (the first fills the cache, the next one loads from it), edits a file other than the one that
defines the compiled function, and sees the next fresh process compute the edited numbers.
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

PACKAGE = Path(__file__).resolve().parent.parent / "quadenv"

# a compiled function that inlines a function of another file, as the env kernel does
PROBE = """
from quadenv._cache_probe_factor import factor
from quadenv._jit import njit


@njit
def probe(x):
    return x * factor()
"""
FACTOR = """
from quadenv._jit import njit


@njit(inline="always")
def factor():
    return {value}
"""
PROBE_CHILD = """
import json
from quadenv import _cache_probe
value = _cache_probe.probe(1.5)
print(json.dumps({"file": _cache_probe.__file__, "value": value,
                  "hits": sum(_cache_probe.probe.stats.cache_hits.values())}))
"""

ENV_CHILD = """
import json
import gymnasium as gym
import numpy as np
import quadenv
from quadenv.envs.batch import task_kernels
from quadenv.tasks.hover import HoverTask
env = gym.make("quadenv/Hover-v0")
obs, _ = env.reset(seed=0)
for _ in range(20):
    obs, *_ = env.step(np.zeros(env.action_space.shape, env.action_space.dtype))
print(json.dumps({"file": quadenv.__file__, "obs": obs.tolist(),
                  "hits": sum(task_kernels(HoverTask).step_blocks.stats.cache_hits.values())}))
"""


def copy_package(tmp_path: Path) -> Path:
    """quadenv's sources copied to ``tmp_path/src`` (no caches, no install-built kernel), a
    checkout's: with the project's pyproject.toml, so that numba caches beside the copied sources."""
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "quadenv", ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    shutil.copy(PACKAGE.parent / "pyproject.toml", root / "pyproject.toml")
    return root


def run(root: Path, code: str, timeout: float) -> dict:
    """``code`` in a fresh interpreter that imports quadenv from ``root``, with numba's default
    cache location (``__pycache__`` beside the copied sources) and the JIT stepping every env."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "QUADENV_DISABLE_JIT")}
    env.update(PYTHONPATH=str(root), QUADENV_DISABLE_AOT="1")
    out = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                         text=True, timeout=timeout, check=False)  # fmt: skip
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(result["file"]).is_relative_to(root), f"quadenv imported from {result['file']}"
    return result


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path.name} no longer holds {old!r} once: update this test"
    path.write_text(text.replace(old, new))


def test_an_edit_of_an_inlined_function_in_another_file_takes_effect(tmp_path):
    root = copy_package(tmp_path)
    factor = root / "quadenv" / "_cache_probe_factor.py"
    (root / "quadenv" / "_cache_probe.py").write_text(PROBE)
    factor.write_text(FACTOR.format(value="2.0"))

    first = run(root, PROBE_CHILD, timeout=120)
    assert (first["value"], first["hits"]) == (3.0, 0)
    warm = run(root, PROBE_CHILD, timeout=120)
    assert (warm["value"], warm["hits"]) == (3.0, 1), "the second process did not load from the cache"

    edit(factor, "return 2.0", "return 3.0")  # probe's own file is unchanged
    edited = run(root, PROBE_CHILD, timeout=120)
    assert (edited["value"], edited["hits"]) == (4.5, 0)


@pytest.mark.slow
def test_an_edit_of_the_physics_changes_the_env_kernel_s_numbers(tmp_path):
    root = copy_package(tmp_path)
    first = run(root, ENV_CHILD, timeout=600)  # compiles the kernel and caches it
    warm = run(root, ENV_CHILD, timeout=600)
    assert warm["hits"] > 0, "the second process did not load the kernel from the cache"
    assert warm["obs"] == first["obs"]

    # gravity doubled in the derivative that the kernel (sim/kernel.py) inlines (Eq. 10)
    dynamics = root / "quadenv" / "sim" / "dynamics.py"
    edit(dynamics, "- vehicle[G] + force[2] / m", "- 2.0 * vehicle[G] + force[2] / m")
    edited = run(root, ENV_CHILD, timeout=600)
    assert edited["hits"] == 0
    assert edited["obs"] != first["obs"], "the env stepped with the kernel compiled before the edit"

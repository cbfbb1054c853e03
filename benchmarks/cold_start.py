"""The cold first step of each shipped task's vector env on a fresh install.

``pip install .`` of this working tree into a new virtual environment, built as
benchmarks/install_matrix.py builds its venvs (numpy, gymnasium, numba and setuptools from one
folder read through a ``.pth`` file; quadenv with ``--no-deps --no-build-isolation``, so the
install compiles what ``setup.py`` compiles). Then, per shipped task and vector size, fresh
processes from a folder outside the clone, each with its own empty numba cache
(``NUMBA_CACHE_DIR`` and ``XDG_CACHE_HOME`` new folders): ``import quadenv``, ``gym.make_vec``,
reset and the first step, timed as benchmarks/throughput.py times its cold first step.
``--without-shipped-cache`` times the same with the install's ``quadenv/_kernels`` set aside: what
the JIT compiles in the first step without the cache the install wrote.

    python benchmarks/cold_start.py                                  # N = 4096 and 16, 2 runs
    python benchmarks/cold_start.py --sizes 4096 --runs 1 --without-shipped-cache
    python benchmarks/cold_start.py --deps DEPS                      # reuse a dependency folder
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the sibling modules
from install_matrix import DEPENDENCIES, REPOSITORY, VERSIONS, Venv, copy_tree, cpu_name, sh
from throughput import _FIRST_STEP_CHILD

TASKS = ("quadenv/Hover-v0", "quadenv/Checkpoint-v0", "quadenv/Track-v0")


def first_step(venv: Venv, outside: Path, task: str, num_envs: int) -> dict:
    """One fresh process's timings (throughput.py's child), with an empty numba cache."""
    with tempfile.TemporaryDirectory(prefix="cache-", dir=outside) as cache:
        env = venv.env(NUMBA_CACHE_DIR=os.path.join(cache, "numba"), XDG_CACHE_HOME=cache)
        out = sh([venv.python, "-c", _FIRST_STEP_CHILD, "0", str(num_envs), task], cwd=outside, env=env)
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--python", default=sys.executable, help="the interpreter of the venv")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4096, 16], help="vector env sizes")
    parser.add_argument("--runs", type=int, default=2, help="fresh processes per task and size")
    parser.add_argument("--deps", help="a folder holding the dependencies (default: pip installs them)")
    parser.add_argument(
        "--without-shipped-cache", action="store_true", help="also time it without quadenv/_kernels"
    )
    args = parser.parse_args(argv)
    # the venv's build puts its numba cache beside the work folder (install_matrix.Venv.install):
    # both inside one temporary folder, removed at the end
    root = Path(tempfile.mkdtemp(prefix="quadenv-cold-start-")).resolve()
    work = root / "work"
    work.mkdir()
    try:
        clone, outside = work / "clone", work / "outside"
        outside.mkdir()
        copy_tree(REPOSITORY, clone)
        deps = Path(args.deps).resolve() if args.deps else work / "deps"
        if not args.deps:
            sh([args.python, "-m", "pip", "install", "--quiet", "--target", str(deps), *DEPENDENCIES])
        venv = Venv(work / "venv", args.python, deps, work)
        t0 = time.perf_counter()
        venv.install(clone)
        installed = time.perf_counter() - t0
        print(f"quadenv cold start: {cpu_name()}, {os.cpu_count()} cores")
        print(sh([args.python, "-c", VERSIONS, str(deps)]).strip())
        print(f"pip install . took {installed:.0f} s (load {os.getloadavg()[0]:.2f})")
        print()
        print("| install cache | task | N | first step [s], each run | median | load (1 min) |")
        print("|---|---|---|---|---|---|")
        shipped = venv.site / "quadenv" / "_kernels"
        for with_cache in (True, False) if args.without_shipped_cache else (True,):
            if not with_cache:
                shipped.rename(work / "_kernels")
            for n in args.sizes:
                for task in TASKS:
                    times = [first_step(venv, outside, task, n)["first_step"] for _ in range(args.runs)]
                    runs = ", ".join(f"{t:.2f}" for t in times)
                    print(
                        f"| {'quadenv/_kernels' if with_cache else 'none'} | {task} | {n} | {runs} |"
                        f" {statistics.median(times):.2f} | {os.getloadavg()[0]:.2f} |",
                        flush=True,
                    )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

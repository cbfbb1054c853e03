"""What ``pip install`` compiles ahead of time (``setup.py`` calls :func:`build`), so that a fresh
process steps an env at once instead of compiling its step first.

* The extension module ``quadenv._step_aot`` (:func:`build`): the one-thread step
  (``step_blocks``) of every shipped task (:data:`quadenv.shipped.SHIPPED_TASKS`) and the Track
  task's reference table, compiled by ``numba.pycc`` from the same source for the platform's
  generic CPU. It needs neither numba nor a compiler at run time; a batch of one env steps with it
  (:func:`quadenv._jit.aot_function` finds it, and where the sources have changed since, finds it
  stale).
* numba's cache files of the shipped tasks' vector steps (:func:`build_cache`): the JIT's
  one-thread and parallel steps for float32 and float64 actions, compiled for this machine's CPU
  into the package's ``_kernels`` folder, which the JIT reads where its own cache has no entry
  (:data:`quadenv._jit.SHIPPED_CACHE`): a fresh install's first vector step loads its step.

Both take minutes on a small machine, so each build keeps what it made in a build cache
(:class:`BuildCache`: ``$XDG_CACHE_HOME/quadenv/build``, else ``~/.cache/quadenv/build``; the
environment variable ``QUADENV_BUILD_CACHE`` names another folder, or ``off`` turns it off), under
a key of everything the output depends on: the package's source digest, ``setup.py``, Python,
numpy, numba and llvmlite, the platform and the host CPU. An install of sources already built here
(``pip install .`` then ``pip install -e .``, a reinstall, another venv with the same versions)
copies them from there in seconds; the newest :data:`BUILD_CACHE_KEEP` entries are kept.

Larger batches keep the JIT, whose host-CPU vector instructions step 16 or more envs 1.3-1.5x
faster than the generic build (docs/performance.md). Both run the same code compiled without
fast-math; ``tests/test_aot.py`` shows that they give the same numbers. ``QUADENV_DISABLE_AOT=1``
makes the JIT step every batch; ``QUADENV_DISABLE_JIT=1`` (interpreted Python) turns this off too.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

from quadenv._jit import AOT_MODULE, SHIP_CACHE_ENV, source_digest
from quadenv.shipped import SHIPPED_TASKS

# step_blocks(first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out,
# work): the argument types QuadBatch binds (tests/test_aot.py checks them against a batch)
SIGNATURE = (
    "int64(int64, int64, float64[:, ::1], int64[:, ::1], float64[:, ::1], float64[::1],"
    " int64[::1], float64[:, :, ::1], uint64[:, ::1], float32[:, ::1], float32[:, ::1],"
    " float64[:, ::1], float64[:, ::1], float64[::1])"
)

# quadenv.sim.trajectory._reference_batch(t, points, count, kind, tconf, base, out)
REFERENCE_SIGNATURE = (
    "void(float64[::1], float64[:, ::1], int64, int64, float64[::1], int64, float64[:, ::1])"
)


def shipped_task_classes() -> list[type]:
    """The shipped tasks' classes, in :data:`~quadenv.shipped.SHIPPED_TASKS` order."""
    classes = []
    for _, path, _ in SHIPPED_TASKS:
        module, _, name = path.partition(":")
        classes.append(getattr(importlib.import_module(module), name))
    return classes


def build(path: str) -> None:
    """Compile the ``step_blocks`` of every shipped task into the extension module file ``path``
    (``setup.py`` calls this while quadenv is installed; it needs numba and a C compiler)."""
    import warnings

    with warnings.catch_warnings():  # numba.pycc warns of its pending deprecation on import
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    from quadenv.envs.batch import task_kernels
    from quadenv.sim.trajectory import _reference_batch as jit_reference_batch

    digest = source_digest()

    def digest_of_sources():
        return digest

    cc = CC(AOT_MODULE.rsplit(".", 1)[1], source_module=__name__)
    cc.output_dir, cc.output_file = os.path.split(os.path.abspath(path))
    for task in shipped_task_classes():
        step = _exported(task_kernels(task).step_blocks, task.__name__)
        cc.export(f"step_blocks_{task.__name__}", SIGNATURE)(step)
    cc.export("source_digest", "int64()")(digest_of_sources)

    def reference_batch(t, points, count, kind, tconf, base, out):
        jit_reference_batch(t, points, count, kind, tconf, base, out)

    cc.export("reference_batch", REFERENCE_SIGNATURE)(reference_batch)
    cc.compile()


def _exported(jit_step_blocks, name: str):
    """A plain function calling a task's JIT ``step_blocks``, for pycc to export (named after
    the task: each export compiles apart)."""

    def step_blocks(
        first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out, work
    ):
        # the JIT dispatcher's own options (error model, no fast-math) compile the step
        return jit_step_blocks(
            first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, rows, info, out, work
        )

    step_blocks.__name__ = step_blocks.__qualname__ = f"step_blocks_{name}"
    return step_blocks


def build_cache(folder: str, source_root: str) -> None:
    """Compile the shipped tasks' vector steps with the JIT into numba cache files in ``folder``
    (the install's ``quadenv/_kernels``), in a fresh interpreter that imports quadenv from
    ``source_root``: each task's one-thread and parallel step, for float32 and float64 actions,
    and the action check of the vector env; ``RuntimeError`` with the child's output if it fails."""
    os.makedirs(folder, exist_ok=True)
    env = {**os.environ, SHIP_CACHE_ENV: os.path.abspath(folder), "QUADENV_DISABLE_AOT": "1"}
    env.pop("QUADENV_DISABLE_JIT", None)
    env["PYTHONPATH"] = os.pathsep.join([source_root, *filter(None, [env.get("PYTHONPATH")])])
    code = "from quadenv._aot import compile_vector_steps; compile_vector_steps()"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling the vector steps failed:\n{done.stdout}{done.stderr}")


BUILD_CACHE_ENV = "QUADENV_BUILD_CACHE"
BUILD_CACHE_KEEP = 4  # entries of the build cache kept, the most recently used


class BuildCache:
    """The outputs of earlier builds of this machine (the module docstring): ``restore_module``
    and ``restore_kernels`` copy an entry's files into a build, ``save`` keeps a build's files.
    Neither raises for the cache's sake: an unreadable or unwritable cache means a build like any
    other."""

    def __init__(self, folder: Path, key: str):
        self.folder, self.key = folder, key
        self.entry = folder / key

    @classmethod
    def for_build(cls, setup_file: str) -> BuildCache | None:
        """The cache of this machine's builds, keyed for this one (None where it is turned off)."""
        value = os.environ.get(BUILD_CACHE_ENV)
        if value is not None and value.strip().lower() in ("", "0", "off", "no", "false"):
            return None
        if value:
            folder = Path(value)
        else:
            base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
            folder = Path(base) / "quadenv" / "build"
        return cls(folder, build_key(Path(setup_file).read_bytes()))

    def restore_module(self, module: str) -> bool:
        """Copy the entry's extension module to the path ``module``; False where it has none."""
        stored = self.entry / os.path.basename(module)
        try:
            shutil.copyfile(stored, module)
            os.utime(self.entry)  # most recently used
        except OSError:
            return False
        return True

    def restore_kernels(self, kernels: str) -> bool:
        """Copy the entry's cache files of the vector steps into the folder ``kernels`` (made
        anew); False where it has none."""
        stored = self.entry / "_kernels"
        if not stored.is_dir():
            return False
        try:
            shutil.rmtree(kernels, ignore_errors=True)
            shutil.copytree(stored, kernels)
        except OSError:
            return False
        return True

    def save(self, module: str, kernels: str | None) -> None:
        """Keep the built ``module`` (and the ``kernels`` folder) as this key's entry: written
        beside it and renamed into place, so a build running at the same time never reads half an
        entry; then only the newest :data:`BUILD_CACHE_KEEP` entries are kept."""
        staging = None
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=".partial-", dir=self.folder))
            old = self.entry / "_kernels"
            if self.entry.is_dir() and kernels is None and old.is_dir():  # keep what it has
                shutil.copytree(old, staging / "_kernels")
            shutil.copyfile(module, staging / os.path.basename(module))
            if kernels is not None and os.path.isdir(kernels):
                shutil.copytree(kernels, staging / "_kernels")
            if self.entry.is_dir():
                shutil.rmtree(self.entry, ignore_errors=True)
            os.rename(staging, self.entry)
        except OSError:
            if staging is not None:
                shutil.rmtree(staging, ignore_errors=True)
            return
        entries = [p for p in self.folder.iterdir() if p.is_dir() and not p.name.startswith(".")]
        entries.sort(key=lambda p: p.stat().st_mtime, reverse=True)
        for stale in entries[BUILD_CACHE_KEEP:]:
            shutil.rmtree(stale, ignore_errors=True)
        for partial in self.folder.glob(".partial-*"):  # left by a build that was killed
            if time.time() - partial.stat().st_mtime > 3600:
                shutil.rmtree(partial, ignore_errors=True)


def build_key(setup_source: bytes) -> str:
    """The build cache's key: a digest of what the built files depend on (the module docstring)."""
    import llvmlite
    import llvmlite.binding as llvm
    import numba
    import numpy

    parts = [
        str(source_digest()),
        hashlib.sha256(setup_source).hexdigest(),
        sys.version,
        sysconfig.get_config_var("EXT_SUFFIX") or "",
        platform.platform(),
        numpy.__version__,
        numba.__version__,
        llvmlite.__version__,
        llvm.get_host_cpu_name(),
        llvm.get_host_cpu_features().flatten(),
        os.environ.get("NUMBA_CPU_NAME", ""),  # what numba compiles for, where it is told
        os.environ.get("NUMBA_CPU_FEATURES", ""),
    ]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:24]


def compile_vector_steps() -> None:
    """Step a vector env of every shipped task on one thread and on two, with float32 and
    float64 actions: what compiles (or loads) their JIT steps (:func:`build_cache`'s child)."""
    import gymnasium as gym
    import numpy as np

    import quadenv  # noqa: F401  (registers the envs)
    from quadenv._threads import PARALLEL_MIN_ENVS

    n = PARALLEL_MIN_ENVS
    for env_id, _, _ in SHIPPED_TASKS:
        for threads in (1, 2):
            env = gym.make_vec(env_id, num_envs=n, num_threads=threads)
            env.reset(seed=0)
            for dtype in (np.float32, np.float64):
                env.step(np.zeros((n, 4), dtype=dtype))
            env.close()

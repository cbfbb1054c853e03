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

Larger batches keep the JIT, whose host-CPU vector instructions step 16 or more envs 1.3-1.5x
faster than the generic build (docs/performance.md). Both run the same code compiled without
fast-math; ``tests/test_aot.py`` shows that they give the same numbers. ``QUADENV_DISABLE_AOT=1``
makes the JIT step every batch; ``QUADENV_DISABLE_JIT=1`` (interpreted Python) turns this off too.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys

from quadenv._jit import AOT_MODULE, SHIP_CACHE_ENV, source_digest
from quadenv.shipped import SHIPPED_TASKS

# step_blocks(first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, info, out, work):
# the argument types QuadBatch binds (tests/test_aot.py checks them against a batch)
SIGNATURE = (
    "int64(int64, int64, float64[:, ::1], int64[:, ::1], float64[:, ::1], float64[::1],"
    " int64[::1], float64[:, :, ::1], uint64[:, ::1], float32[:, ::1], float64[:, ::1],"
    " float64[:, ::1], float64[::1])"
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

    def step_blocks(first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, info, out, work):
        # the JIT dispatcher's own options (error model, no fast-math) compile the step
        return jit_step_blocks(
            first, last, fbuf, ibuf, action, fconf, iconf, goals, draws, obs, info, out, work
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

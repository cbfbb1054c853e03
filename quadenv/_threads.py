"""Running a compiled batch kernel on several cores.

A batch of ``PARALLEL_MIN_ENVS`` envs or more runs the ``parallel=True`` version of its kernel:
numba's threading layer runs one contiguous run of blocks of envs per thread. (Python threads
around the ``nogil`` kernel were measured slower: waking them and handing the GIL over cost
about as much as the second core gained, docs/performance.md.) Envs are independent, so the
result does not depend on the number of threads, bit for bit.

Fork safety. Where TBB is not installed, numba's threading layer is GNU OpenMP, which cannot run
a parallel region in a process forked from one that already ran one (numba terminates such a
child). A forked child of a process that stepped a parallel batch therefore steps its batches on
one thread: slower, never wrong. Processes started with ``spawn`` or ``forkserver`` (the default
of Stable-Baselines3's ``SubprocVecEnv``), or a threading layer set by ``NUMBA_THREADING_LAYER``
that is fork-safe, keep their threads.
"""

from __future__ import annotations

import os

# A batch at least this large is split over the threads (below it, starting the threads costs
# more than the work they take over).
PARALLEL_MIN_ENVS = 256

_parallel_pid: int | None = None  # the process whose parallel regions this module started


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def check_num_threads(num_threads) -> int:
    if num_threads is None:
        return available_cores()
    if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 1:
        raise ValueError(f"num_threads must be a positive integer or None, got {num_threads!r}")
    return num_threads


def thread_count(n: int, num_threads: int | None = None) -> int:
    """How many threads step a batch of n envs: ``num_threads`` (default: the cores available)
    from ``PARALLEL_MIN_ENVS`` envs up, else one."""
    threads = check_num_threads(num_threads)
    return threads if n >= PARALLEL_MIN_ENVS else 1


def may_run_parallel() -> bool:
    """Whether this process may start numba's parallel regions (False only in a forked child of a
    process that ran them under a fork-unsafe threading layer)."""
    global _parallel_pid
    pid = os.getpid()
    if _parallel_pid is None or _parallel_pid == pid:
        _parallel_pid = pid
        return True
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel region ran before the fork
        _parallel_pid = pid
        return True
    return layer != "omp"

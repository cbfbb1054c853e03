"""Running a compiled batch kernel over several cores.

The kernels are compiled with ``nogil=True``, so plain threads run them truly in parallel: the
batch is cut into one contiguous block of envs per thread, the calling thread takes the first
block and a small pool the others. (numba's own ``parallel=True`` loops were measured slower than
a single thread on these kernels, docs/performance.md.) Envs are independent, so the result does
not depend on the number of threads, bit for bit.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

# A batch at least this large is split over the threads (below it, waking a thread costs more
# than the work it takes over).
PARALLEL_MIN_ENVS = 256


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


def blocks(n: int, parts: int) -> list[slice]:
    """``parts`` contiguous slices covering range(n), sizes differing by at most one."""
    edges = [round(k * n / parts) for k in range(parts + 1)]
    return [slice(edges[k], edges[k + 1]) for k in range(parts) if edges[k + 1] > edges[k]]


class BlockRunner:
    """Calls ``kernel(*args(block))`` for each block of a batch of n, one block per thread."""

    def __init__(self, n: int, num_threads: int | None = None) -> None:
        threads = check_num_threads(num_threads)
        self.blocks = blocks(n, threads if n >= PARALLEL_MIN_ENVS else 1)
        self._pool = None

    @property
    def parallel(self) -> bool:
        return len(self.blocks) > 1

    def run(self, kernel, args) -> None:
        if not self.parallel:
            kernel(*args(self.blocks[0]))
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(len(self.blocks) - 1, thread_name_prefix="quadenv")
        futures = [self._pool.submit(kernel, *args(block)) for block in self.blocks[1:]]
        kernel(*args(self.blocks[0]))
        for future in futures:
            future.result()

    def __getstate__(self) -> dict:
        return {"blocks": self.blocks, "_pool": None}

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

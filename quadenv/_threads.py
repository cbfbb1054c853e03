"""Running a compiled batch kernel on several cores.

A batch of ``PARALLEL_MIN_ENVS`` envs or more runs the ``parallel=True`` version of its kernel:
numba's threading layer runs one contiguous run of blocks of envs per thread. (Python threads
around the ``nogil`` kernel were measured slower: waking them and handing the GIL over cost
about as much as the second core gained, docs/performance.md.) Envs are independent, so the
result does not depend on the number of threads, bit for bit.

Python threads. numba's ``workqueue`` layer (what numba falls back to without OpenMP or TBB)
aborts the process when two Python threads launch parallel regions at once, so every parallel
kernel call holds :data:`PARALLEL_LOCK`: two threads stepping large vector envs take turns
(each call has the cores to itself; the layers that allow concurrent launches would have split the
same cores between them).

Load from elsewhere. With another process busy on one of two cores, the thread that shares that
core runs its half at half speed and the other waits (GNU OpenMP spins while it waits, on a core
that Python needs too): measured, two threads then stepped at half the one-thread rate. A batch
whose thread count is left to the default therefore times its steps both ways now and then
(:class:`ThreadChoice`) and steps the faster way; the results are the same bit for bit.

Fork safety. Where TBB is not installed, numba's threading layer is GNU OpenMP, which cannot run
a parallel region in a process forked from one that already ran one (numba terminates such a
child). A forked child of a process that stepped a parallel batch therefore steps its batches on
one thread: slower, never wrong. Processes started with ``spawn`` or ``forkserver`` (the default
of Stable-Baselines3's ``SubprocVecEnv``), or a threading layer set by ``NUMBA_THREADING_LAYER``
that is fork-safe, keep their threads.
"""

from __future__ import annotations

import math
import os
import threading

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


PARALLEL_LOCK = threading.Lock()  # held by every parallel kernel call (the workqueue layer)


class ThreadChoice:
    """Whether a batch steps on its threads or on one, the faster as measured.

    At the first steps, then after an interval, a probe: the other way for at least ``PROBE``
    steps (on one thread after one unmeasured step, which may compile the kernel), then this way
    again; the way with the shorter mean step is kept (a switch needs a 5 % gain). The threads are
    timed for ``PROBE_S`` seconds at least, and by their mean, not their fastest step: with
    another process on one of two cores, their steps take either their quiet time or the
    scheduler's time slice (measured: 0.25 ms or ~8 ms at N = 4096, in runs of ~15 and ~9 steps),
    so their fastest step says nothing of their rate, and a window of several steps of each kind
    does; one thread's steps keep their time. A probe whose mean over its first ``PROBE`` steps
    or more is over twice the kept way's mean stops there (one slow step, the machine's hiccup,
    does not end it). The interval starts at ``INTERVAL``
    seconds and doubles, up to ``MAX_INTERVAL``, with every probe that changes nothing; it counts
    the batch's own timed steps (the seconds :meth:`record` is given), not the clock on the wall,
    so that what a process does between steps (a training loop's gradient steps, other envs)
    brings no probe nearer and the probes cost a bounded share of the stepping; and where
    the threads are kept and ``SLOWER`` steps in a row take over twice their mean (another process
    took a core), the next probe comes at once. ``adaptive=False``: always the threads."""

    INTERVAL = 0.5  # [s]
    MAX_INTERVAL = 8.0  # [s]
    PROBE = 4  # steps per probe phase, at least
    PROBE_S = 0.05  # [s] of the threads' steps per probe phase, at least
    SLOWER = 3  # steps of the kept way over twice its time that call a probe

    def __init__(self, adaptive: bool) -> None:
        self.adaptive = adaptive
        self.parallel = True  # the way chosen
        self._phase = 1  # 0: steady, 1: the other way, 2: this way again
        self._k = 0  # steps into the phase
        self._sums = [0.0, 0.0]  # measured seconds of the probe's way and of the kept way
        self._counts = [0, 0]  # and their measured steps
        self._kept_time = math.inf  # the kept way's mean step at the last probe
        self._interval = self.INTERVAL
        self._stepped = 0.0  # [s] of timed steps so far: the probes' clock
        self._next = 0.0  # the probes' clock at the next probe
        self._slow = 0  # consecutive kept-way steps over twice its time

    def use_parallel(self) -> bool:
        """Whether the next timed step runs on the threads."""
        return (not self.adaptive) or self.parallel != (self._phase == 1)

    def record(self, seconds: float) -> None:
        """The time of the timed step that :meth:`use_parallel` chose the way of."""
        if not self.adaptive:
            return
        phase, k = self._phase, self._k
        self._stepped += seconds
        if phase == 0:
            if self.parallel:  # the threads are what another process slows down
                self._slow = self._slow + 1 if seconds > 2.0 * self._kept_time else 0
            if self._slow >= self.SLOWER or self._stepped >= self._next:
                self._phase, self._k, self._slow = 1, 0, 0
            return
        on_threads = self.parallel != (phase == 1)
        way = 0 if phase == 1 else 1  # the probe's way, or the kept way
        if k > 0 or on_threads:  # a phase's first step on one thread is unmeasured (a compile)
            self._sums[way] += seconds
            self._counts[way] += 1
            count = self._counts[0]
            if (phase == 1 and count >= self.PROBE
                    and self._sums[0] > 2.0 * self._kept_time * count):  # fmt: skip
                self._settle(switched=False)  # no contest: stop the probe
                return
        self._k = k + 1
        if self._counts[way] < self.PROBE or (on_threads and self._sums[way] < self.PROBE_S):
            return
        if phase == 1:
            self._phase, self._k = 2, 0
            return
        probe, kept = (total / count for total, count in zip(self._sums, self._counts))
        switch = probe < 0.95 * kept
        if switch:
            self.parallel = not self.parallel
        self._kept_time = probe if switch else kept
        self._settle(switched=switch)

    def _settle(self, switched: bool) -> None:
        self._interval = self.INTERVAL if switched else min(2.0 * self._interval, self.MAX_INTERVAL)
        self._sums, self._counts = [0.0, 0.0], [0, 0]
        self._phase, self._k = 0, 0
        self._next = self._stepped + self._interval

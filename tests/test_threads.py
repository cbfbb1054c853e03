"""The vector env's threads: never an abort with two Python threads stepping large batches (numba's
workqueue layer), and the faster of threads and one thread chosen by measurement."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv._threads import ThreadChoice, available_cores

TWO_THREADS = textwrap.dedent(
    """
    import threading
    import gymnasium as gym, numba, numpy as np
    import quadenv
    envs = [gym.make_vec("quadenv/Hover-v0", num_envs=512) for _ in range(2)]
    for e in envs:
        e.reset(seed=0)
    def work(e):
        a = np.zeros((512, 4), np.float32)
        for _ in range(200):
            e.step(a)
    threads = [threading.Thread(target=work, args=(e,)) for e in envs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("layer", numba.threading_layer())
    """
)


def test_two_python_threads_stepping_under_the_workqueue_layer_do_not_abort():
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    done = subprocess.run([sys.executable, "-c", TWO_THREADS], env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "layer workqueue" in done.stdout


def choose(parallel_s: float, serial_s: float, steps: int = 30) -> ThreadChoice:
    choice = ThreadChoice(adaptive=True)
    for _ in range(steps):
        choice.record(parallel_s if choice.use_parallel() else serial_s)
    return choice


def test_the_faster_way_is_kept():
    assert choose(parallel_s=1.0, serial_s=1.8).parallel  # a quiet machine: the threads
    assert not choose(parallel_s=16.0, serial_s=0.6).parallel  # a busy core: one thread
    assert choose(parallel_s=1.0, serial_s=0.97).parallel  # within 5 %: no switch
    assert ThreadChoice(adaptive=False).use_parallel()


def test_the_choice_is_measured_again_after_its_interval(monkeypatch):
    choice = choose(parallel_s=16.0, serial_s=0.6)
    assert not choice.parallel
    monkeypatch.setattr(ThreadChoice, "INTERVAL", 0.0)
    choice._next = 0.0
    for _ in range(30):  # the load has gone: the threads are faster again
        choice.record(0.5 if choice.use_parallel() else 0.9)
    assert choice.parallel


def test_a_hopeless_probe_stops_at_once(monkeypatch):
    choice = choose(parallel_s=1.0, serial_s=1.8)
    monkeypatch.setattr(ThreadChoice, "INTERVAL", 0.0)
    choice._next = 0.0
    ways = []
    for _ in range(12):
        ways.append(choice.use_parallel())
        choice.record(1.0 if ways[-1] else 5.0)
    assert ways.count(False) == 1 + ThreadChoice.PROBE  # the unmeasured step and PROBE measured
    assert choice.parallel


def test_threads_sharing_a_core_with_another_process_lose_to_one_thread(monkeypatch):
    """With another process on one of two cores, the threads' steps take their quiet time or the
    scheduler's time slice, in runs (as measured at N = 4096: 0.25 ms or 8 ms, ~15 and ~9 steps):
    their fastest step beats one thread's 0.6 ms, their mean (3.2 ms) does not. Over a minute of
    steps (the choice's clock is the steps' own time), the choice steps near one thread's rate."""
    choice = ThreadChoice(adaptive=True)
    pattern = [0.25e-3] * 15 + [8e-3] * 9  # the threads' steps, in turn
    steps, clock = 0, 0.0
    while clock < 60.0:
        seconds = pattern[steps % len(pattern)] if choice.use_parallel() else 0.6e-3
        clock += seconds
        steps += 1
        choice.record(seconds)
    assert not choice.parallel
    assert 60.0 / steps < 1.05 * 0.6e-3


def test_time_between_steps_brings_no_probe_nearer(monkeypatch):
    """A training loop steps its env between other work (gradient steps, other envs): the probes
    come after the batch's own stepping time, so their share of its steps stays what it is in a
    loop of steps alone. Here 1 s of other work follows every step, on a busy core (one thread
    kept): over a minute of stepping, the probes' steps stay a small share."""
    import quadenv._threads as threads_module

    wall = [0.0]  # a simulated wall clock, for a choice that would read one
    monkeypatch.setattr(threads_module, "perf_counter", lambda: wall[0], raising=False)
    choice = choose(parallel_s=16e-3, serial_s=0.6e-3)
    assert not choice.parallel
    probing, steps, stepped = 0, 0, 0.0
    while stepped < 60.0:
        parallel = choice.use_parallel()
        seconds = 16e-3 if parallel else 0.6e-3
        probing += parallel
        stepped += seconds
        steps += 1
        wall[0] += seconds + 1.0  # the step, then the loop's other work
        choice.record(seconds)
    assert not choice.parallel
    assert probing < 0.01 * steps


def test_one_slow_step_does_not_end_a_probe(monkeypatch):
    """One thread kept (a busy core that has gone), the threads probed: one of their steps is
    slow (a hiccup of the machine), their mean is still the faster, and they are taken back."""
    choice = choose(parallel_s=16.0, serial_s=0.6)
    assert not choice.parallel
    monkeypatch.setattr(ThreadChoice, "PROBE_S", 3.0)  # ten of the threads' steps
    choice._next = 0.0
    times = iter([0.3, 1.5] + [0.3] * 40)  # 1.5: over twice one thread's 0.6
    for _ in range(30):
        choice.record(next(times) if choice.use_parallel() else 0.6)
    assert choice.parallel


def test_a_slowdown_of_the_kept_way_calls_a_probe_at_once():
    choice = choose(parallel_s=1.0, serial_s=1.8)
    choice._next = float("inf")  # no probe due
    for _ in range(15):  # another process starts: the threads slow down 16-fold
        choice.record(16.0 if choice.use_parallel() else 1.8)
    assert not choice.parallel


def test_the_way_chosen_does_not_change_the_numbers():
    """A default vector env (which may switch between threads and one thread) gives the numbers
    of one that always steps on its threads."""
    if available_cores() < 2:
        pytest.skip("one core: the default vector env has one thread, nothing to choose")
    chosen = gym.make_vec("quadenv/Hover-v0", num_envs=300, max_episode_steps=20)
    threads = gym.make_vec("quadenv/Hover-v0", num_envs=300, max_episode_steps=20, num_threads=2)
    assert chosen.unwrapped._batch.thread_choice.adaptive
    assert not threads.unwrapped._batch.thread_choice.adaptive
    choice = chosen.unwrapped._batch.thread_choice
    o1, _ = chosen.reset(seed=3)
    o2, _ = threads.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ways = set()
    for t in range(60):
        if t % 10 == 0:  # switch ways every ten steps
            choice.parallel = not choice.parallel
        ways.add(choice.use_parallel())
        a = rng.uniform(-1, 1, (300, 4)).astype(np.float32)
        r1, r2 = chosen.step(a), threads.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
    assert ways == {True, False}

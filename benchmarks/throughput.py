"""Env-steps per second of quadenv's environments, against CartPole-v1 and the bare physics kernel.

Measured in one run, so that the ratios compare like with like on the same machine and load:

* the single env through ``gymnasium.make("quadenv/Hover-v0", action_mode=m)`` for each action mode,
  and ``quadenv/Checkpoint-v0`` once, with random actions drawn before the timing starts and a reset
  whenever an episode ends;
* the unwrapped single env (``env.unwrapped``: no TimeLimit, OrderEnforcing or PassiveEnvChecker);
* the native vector env ``gymnasium.make_vec("quadenv/Hover-v0", num_envs=N)``, N in
  {1, 64, 1024, 4096, 16384} (env-steps/s = N x vector steps/s; autoreset inside);
* the raw batched integration kernel alone: ``quadenv.sim.dynamics.integrate_batch`` and
  ``integrate_batch_parallel``, one RK4 step of 10 ms per call for 4096 vehicles in preallocated
  arrays; the faster of the two is the "fused integration kernel" reference;
* the references ``CartPole-v1`` through ``gymnasium.make`` (and unwrapped), and PyFlyt's
  ``QuadX-Hover`` when PyFlyt is installed;
* with another process keeping one core busy (a ``while True: pass`` child): the vector env of
  4096 envs with its default thread count (the faster of its threads and one thread, measured as
  it steps), on one thread, and on all threads always, and two Python threads stepping a vector
  env of 2048 envs each.

Each figure is the median of ``--repeats`` timed runs of about ``--budget`` seconds each, after a
warm-up that also sizes the runs; the cases take turns, one timed run each per round, so that a
change of load on the machine falls on all of them alike. The spread column is (max - min) / median
over the repeats.
Memory per env: the bytes of the vector env's per-env arrays, and the growth of the resident set
(``/proc/self/statm``) from 1 to 16384 envs in a fresh process. ``import quadenv`` and the first
step are timed in fresh processes: "cold" with an empty numba cache (``NUMBA_CACHE_DIR`` a new
directory), where the single env steps with the kernel compiled at install (:mod:`quadenv._aot`);
again with that build off, so that numba's JIT compiles the kernel first; and for a vector env of
4096 envs, whose kernel is always the JIT's; "warm" with the cache the cold run left.

    python benchmarks/throughput.py            # the full run (about a minute)
    python benchmarks/throughput.py --quick    # a smoke run with tiny budgets
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from itertools import cycle, islice

import gymnasium as gym
import numpy as np

import quadenv
from quadenv import _jit

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the sibling helper module
from machine import cpu_name

HOVER = "quadenv/Hover-v0"
CHECKPOINT = "quadenv/Checkpoint-v0"
ACTION_MODES = ("rotor_speeds", "thrust_torque", "thrust_rates")
DEFAULT_MODE = "thrust_torque"
VECTOR_SIZES = (1, 64, 1024, 4096, 16384)
QUICK_VECTOR_SIZES = (1, 64, 4096)
KERNEL_N = 4096
VECTOR_COLD_N = 4096  # the vector env of the "cold, vector env" first step (a parallel kernel)
KERNEL_DT = 0.01  # [s], one RK4 step per call, the envs' control period
MEMORY_N = 16384
ACTION_POOL = 2000  # pre-drawn single-env actions, cycled
VECTOR_ACTION_POOL = 8  # pre-drawn vector-env action batches, cycled

# Targets of the performance issue (stated for a 2-core machine).
TARGET_SINGLE_VS_CARTPOLE = 1.0  # single env through gymnasium.make, each action mode
TARGET_VECTOR_4096 = 5e6  # env-steps/s
TARGET_VECTOR_VS_KERNEL = 0.5  # the env around the physics costs at most as much as the physics
TARGET_IMPORT_S = 0.5
# with another process busy, the default thread count is never slower than one thread (within the
# timing's noise)
TARGET_BUSY_VS_ONE_THREAD = 0.95
TARGET_FIRST_STEP_COLD_S = 5.0
TARGET_FIRST_STEP_WARM_S = 1.0


# Measuring ---------------------------------------------------------------------------------------
def size_runs(run: Callable[[int], None], budget: float, warmup: float) -> int:
    """Warm ``run`` up and return the number of calls that takes about ``budget`` seconds.

    The warm-up doubles n until it has run for ``warmup`` seconds (compiling and filling caches on
    the way); its last round gives the time per call.
    """
    n, spent = 1, 0.0
    while True:
        start = time.perf_counter()
        run(n)
        elapsed = time.perf_counter() - start
        spent += elapsed
        if spent >= warmup and elapsed > 0.0:
            return max(1, round(budget * n / elapsed))
        n *= 2


def timed_rate(run: Callable[[int], None], calls: int) -> float:
    """Calls per second of one ``run(calls)``."""
    start = time.perf_counter()
    run(calls)
    return calls / (time.perf_counter() - start)


def measure(run: Callable[[int], None], budget: float, repeats: int, warmup: float) -> list[float]:
    """Calls per second of ``run(n)`` (n calls) in each of ``repeats`` timed runs of ~``budget`` s."""
    calls = size_runs(run, budget, warmup)
    return [timed_rate(run, calls) for _ in range(repeats)]


class Case:
    """One line of the throughput table: ``run(n)`` makes n calls of ``per_call`` env-steps each."""

    def __init__(
        self,
        name: str,
        run: Callable[[int], None],
        per_call: int = 1,
        note: Callable[[], str] | str = "",
        close: Callable[[], None] | None = None,
    ) -> None:
        self.name = name
        self.run = run
        self.per_call = per_call
        self._note = note
        self.close = close
        self.rates: list[float] = []  # calls per second, one per timed repeat

    @property
    def median(self) -> float:
        """Env-steps per second, median over the repeats."""
        return statistics.median(self.rates) * self.per_call

    @property
    def spread(self) -> float:
        return (max(self.rates) - min(self.rates)) / statistics.median(self.rates)

    @property
    def note(self) -> str:
        return self._note() if callable(self._note) else self._note


def paired_ratio(case: Case, reference: Case) -> float:
    """The ratio of two cases' env-steps per second, as the median over the repeats of the ratio
    within each repeat (the two were timed one after the other): a burst of load on the machine
    that falls on one of them in one repeat does not move it."""
    ratios = [a / b for a, b in zip(case.rates, reference.rates)]
    return statistics.median(ratios) * case.per_call / reference.per_call


def measure_interleaved(cases: Sequence[Case], budget: float, repeats: int, warmup: float) -> None:
    """Fill each case's rates: all cases are warmed up and sized, then timed in turn, repeat after
    repeat, so that a change of load on the machine falls on every case alike and the ratios hold."""
    calls = [size_runs(case.run, budget, warmup) for case in cases]
    for _ in range(repeats):
        for case, n in zip(cases, calls):
            case.rates.append(timed_rate(case.run, n))


def single_case(name: str, env: gym.Env, seed: int = 0) -> Case:
    """n steps of ``env`` per run, pre-drawn random actions, a reset whenever an episode ends."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    pool = [env.action_space.sample() for _ in range(ACTION_POOL)]
    step, reset = env.step, env.reset
    counts = {"steps": 0, "episodes": 0}

    def run(n: int) -> None:
        episodes = 0
        for action in islice(cycle(pool), n):
            _, _, terminated, truncated, _ = step(action)
            if terminated or truncated:
                reset()
                episodes += 1
        counts["steps"] += n
        counts["episodes"] += episodes

    def note() -> str:
        if not counts["episodes"]:
            return "no episode ended"
        return f"episodes of {counts['steps'] / counts['episodes']:.0f} steps on average"

    return Case(name, run, note=note, close=env.close)


def vector_case(
    n: int,
    near_hover: bool = False,
    keep_results: bool = False,
    env_id: str = HOVER,
    label: str | None = None,
    **kwargs,
) -> tuple[Case, float | None]:
    """The native vector env of ``n`` envs (autoreset inside); also its per-env array bytes.

    Random actions end an episode every ~56 steps, so autoresets weigh in; ``near_hover`` flies
    the hover action plus small noise instead, episodes run to their time limit, as a trained
    policy's do. ``keep_results``: the loop holds each step's results until the next step has
    returned, as a training loop that binds them to names does (the env then cannot write the
    last step's arrays again, and two sets take turns).
    """
    env = gym.make_vec(env_id, num_envs=n, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    if near_hover:
        from quadenv.sim.actions import encode_thrust_torque

        p = quadenv.QuadParams()
        hover = encode_thrust_torque([p.hover_thrust, 0.0, 0.0, 0.0], p)
        rng = np.random.default_rng(0)
        pool = [(hover + rng.normal(0.0, 0.01, (n, 4))).astype(np.float32)
                for _ in range(VECTOR_ACTION_POOL)]  # fmt: skip
    else:
        pool = [env.action_space.sample() for _ in range(VECTOR_ACTION_POOL)]
    step = env.step

    def run(calls: int) -> None:
        for action in islice(cycle(pool), calls):
            step(action)

    def run_keeping(calls: int) -> None:
        results = None
        for action in islice(cycle(pool), calls):
            results = step(action)  # held until the next step has returned
        del results

    per_env = per_env_array_bytes(env.unwrapped, n) if n > 1 else None
    note = threads_note(env.unwrapped, n)
    name = f"vector env, N = {n}" + (", near-hover actions" if near_hover else "")
    name = label or name
    name += ", results kept a step" if keep_results else ""
    run = run_keeping if keep_results else run
    return Case(name, run, per_call=n, note=note, close=env.close), per_env


BUSY_N = 4096  # the vector env timed beside a busy process
TARGET_DISTURBED = 1.5  # a disturbance's time per step over the plain vector env's, at most
ALL_DISTURBANCES = "all: wind, gusts, noise, randomisation, lag"  # their sum: no target of its own
TARGET_TASK_VS_HOVER = 1.2  # Track-v0's time per step over Hover-v0's, at most
TARGET_REALISM = 1.3  # a realism switch's time per step over the plain vector env's, at most
REALISM = "realism: "  # the label prefix of the realism switches (their target: TARGET_REALISM)


def disturbance_cases() -> list[tuple[Case, Case | None]]:
    """(case, its reference): Hover-v0 plain, with gusts, observation noise, domain randomisation
    and all of them, and with each realism switch; Checkpoint-v0 with its fixed and its random
    course; Track-v0 against Hover-v0. The vector env of BUSY_N envs on its default threads."""
    n = BUSY_N
    hover = vector_case(n, label="Hover-v0 plain")[0]
    checkpoint = vector_case(n, env_id=CHECKPOINT, label="Checkpoint-v0, L course")[0]
    cases: list[tuple[Case, Case | None]] = [(hover, None), (checkpoint, None)]
    for label, disturbances in (
        ("gusts (gust_std 0.5 m/s)", {"gust_std": 0.5}),
        ("observation noise (std 0.01)", {"observation_noise_std": 0.01}),
        ("domain randomisation (20 % mass, inertia)", {"mass_range": 0.2, "inertia_range": 0.2}),
        (ALL_DISTURBANCES, {
            "wind_velocity": (1.0, 0.0, 0.0), "gust_std": 0.5, "observation_noise_std": 0.01,
            "mass_range": 0.2, "inertia_range": 0.2, "k_range": 0.1, "motor_tau": 0.02}),
    ):  # fmt: skip
        case = vector_case(n, label=f"Hover-v0, {label}", disturbances=disturbances)[0]
        cases.append((case, hover))
    imu = {"observation_mode": "imu"}
    both = {"action_delay": (1, 2), "observation_delay": (0, 2)}
    for label, disturbances, kwargs in (  # the switches of the sim-to-real gap
        ("action latency 2 steps", {"action_delay": 2}, {}),
        ("observation delay 2 steps", {"observation_delay": 2}, {}),
        ("latency 1-2, delay 0-2 per episode", both, {}),
        ("k and b within 5 % per episode", {"k_range": 0.05, "b_range": 0.05}, {}),
        ("motor lag 20-80 ms per episode", {"motor_tau_range": (0.02, 0.08)}, {}),
        ("IMU observation, gyro bias 0.02 rad/s", {"gyro_bias_std": 0.02}, imu),
        ("ground effect (rotor radius 0.12 m)", {"ground_effect_radius": 0.12}, {}),
    ):
        label = f"Hover-v0, {REALISM}{label}"
        case = vector_case(n, label=label, disturbances=disturbances, **kwargs)[0]
        cases.append((case, hover))
    random = vector_case(n, env_id=CHECKPOINT, label="Checkpoint-v0, random course", layout="random")[0]
    cases.append((random, checkpoint))
    track = vector_case(n, env_id="quadenv/Track-v0", label="Track-v0, default course")[0]
    cases.append((track, hover))
    return cases


def busy_core_cases() -> list[Case]:
    """The vector env of BUSY_N envs with its thread count chosen by measurement (the default),
    on one thread and on all threads; and two Python threads stepping a vector env each."""
    cases = []
    for label, threads in (("threads chosen", None), ("1 thread", 1), ("all threads", None)):
        env = gym.make_vec(HOVER, num_envs=BUSY_N, num_threads=threads)
        if label == "all threads":  # the default thread count, never switched to one thread
            env.unwrapped._batch.thread_choice.adaptive = False
        env.reset(seed=0)
        env.action_space.seed(0)
        pool = [env.action_space.sample() for _ in range(VECTOR_ACTION_POOL)]

        def run(calls: int, step=env.step, pool=pool) -> None:
            for action in islice(cycle(pool), calls):
                step(action)

        threads_now = env.unwrapped._batch.threads if threads is None else threads
        cases.append(Case(f"vector env, N = {BUSY_N}, {label}", run, per_call=BUSY_N,
                          note=f"{threads_now} numba threads", close=env.close))  # fmt: skip
    cases.append(two_python_threads_case(BUSY_N // 2))
    return cases


def two_python_threads_case(n: int) -> Case:
    """Two Python threads, each stepping a vector env of n envs (env-steps/s of both)."""
    import threading

    envs = [gym.make_vec(HOVER, num_envs=n) for _ in range(2)]
    pools = []
    for env in envs:
        env.reset(seed=0)
        env.action_space.seed(0)
        pools.append([env.action_space.sample() for _ in range(VECTOR_ACTION_POOL)])

    def run(calls: int) -> None:
        def work(env, pool) -> None:
            for action in islice(cycle(pool), calls):
                env.step(action)

        threads = [threading.Thread(target=work, args=pair) for pair in zip(envs, pools)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    def close() -> None:
        for env in envs:
            env.close()

    return Case(f"two Python threads, N = {n} each", run, per_call=2 * n, close=close)


def busy_process() -> subprocess.Popen:
    """Another process that keeps one core busy (until it is terminated)."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def threads_note(vector_env, n: int) -> str:
    """How many threads the vector env's step kernel runs on, as far as its batch tells."""
    batch = getattr(vector_env, "_batch", None)
    threads = getattr(batch, "threads", None)
    if isinstance(threads, int):
        choice = getattr(batch, "thread_choice", None)
        measured = ", or 1 where faster" if getattr(choice, "adaptive", False) else ""
        return f"kernel on {threads} thread{'s' if threads > 1 else ''}{measured}"
    threshold = parallel_min_envs()
    if threshold is None:
        return ""
    return ("parallel" if n >= threshold else "serial") + " kernel"


def parallel_min_envs() -> int | None:
    """The batch size from which the envs split their kernel over the cores, if quadenv says."""
    for name in ("quadenv.envs.batch", "quadenv._threads"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        if hasattr(module, "PARALLEL_MIN_ENVS"):
            return int(module.PARALLEL_MIN_ENVS)
    return None


def kernel_case(parallel: bool) -> Case:
    """One RK4 step of 10 ms per call for KERNEL_N vehicles, arrays preallocated.

    Every vehicle flies torque-free (equal rotor speeds near hover, a small random attitude, no
    body rates), so the state stays finite however long the benchmark runs.
    """
    from quadenv.sim import dynamics

    params = quadenv.QuadParams()
    rng = np.random.default_rng(0)
    n = KERNEL_N
    state = np.zeros((n, 12))
    state[:, 0:3] = rng.uniform(-1.0, 1.0, (n, 3))
    state[:, 3:6] = rng.uniform(-0.2, 0.2, (n, 3))
    omega = np.repeat(params.hover_omega * rng.uniform(0.95, 1.05, (n, 1)), 4, axis=1)
    model = np.tile(params.as_array(), (n, 1))  # one parameter row per env, as the envs hold them
    force = np.zeros((1, 3))
    torque = np.zeros((1, 3))
    kernel = dynamics.integrate_batch_parallel if parallel else dynamics.integrate_batch
    # (state, omega, model, force, torque, drag, gyroscopic, h, substeps, method, floor, radius)
    no_floor = np.zeros(1)
    arguments = (
        state,
        omega,
        model,
        force,
        torque,
        True,
        True,
        KERNEL_DT,
        1,
        dynamics.RK4,
        no_floor,
        0.0,
    )

    def run(calls: int) -> None:
        for _ in range(calls):
            kernel(*arguments)

    name = "integrate_batch_parallel" if parallel else "integrate_batch"
    return Case(f"kernel {name}, N = {n}", run, per_call=n, note="RK4, 10 ms, physics only")


def per_env_array_bytes(vector_env, n: int) -> float | None:
    """Bytes per env of the numpy arrays with a row (or, as the outputs' rows, a column) per env
    held by the vector env and its batch, each buffer counted once (a view, such as the batch's
    ``force`` columns of its float rows, counts as the array it views)."""
    holders = [vector_env, getattr(vector_env, "_batch", None)]
    buffers: dict[int, int] = {}
    for holder in holders:
        if holder is None:
            continue
        for value in vars(holder).values():
            if (
                isinstance(value, np.ndarray)
                and value.ndim >= 1
                and (value.shape[0] == n or (value.ndim >= 2 and value.shape[-1] == n))
            ):
                root = value
                while isinstance(root.base, np.ndarray):
                    root = root.base
                buffers[id(root)] = root.nbytes
    total = sum(buffers.values())
    return total / n if total else None


# Fresh processes ---------------------------------------------------------------------------------
_FIRST_STEP_CHILD = r"""
import json, sys, time
pre_import, num_envs = sys.argv[1] == "1", int(sys.argv[2])
env_id = sys.argv[3] if len(sys.argv) > 3 else "quadenv/Hover-v0"
if pre_import:
    import numpy, gymnasium
t0 = time.perf_counter()
import quadenv
t1 = time.perf_counter()
import gymnasium as gym
if num_envs:
    env = gym.make_vec(env_id, num_envs=num_envs)
else:
    env = gym.make(env_id)
t2 = time.perf_counter()
env.reset(seed=0)
t3 = time.perf_counter()
env.step(env.action_space.sample())
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "make": t2 - t1, "reset": t3 - t2, "step": t4 - t3,
                  "first_step": t4 - t0}))
"""

_MEMORY_CHILD = r"""
import gc, importlib, json, os, sys
import gymnasium as gym
import quadenv

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

def build(n):
    env = gym.make_vec("quadenv/Hover-v0", num_envs=n)
    env.reset(seed=0)
    action = env.action_space.sample()
    for _ in range(3):
        env.step(action)
    return env

n, threshold = int(sys.argv[1]), int(sys.argv[2])
build(max(2, threshold)).close()  # load the serial and the parallel kernel before the baseline
gc.collect()
small = build(1)
gc.collect()
before = rss()
large = build(n)
gc.collect()
after = rss()
print(json.dumps({"before": before, "after": after, "per_env": (after - before) / (n - 1)}))
"""


def run_child(
    code: str, args: Sequence[str], cache_dir: str | None = None, jit_only: bool = False
) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON line, returned as a dict.
    ``jit_only``: with ``QUADENV_DISABLE_AOT=1`` (quadenv._aot)."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    if jit_only:
        env["QUADENV_DISABLE_AOT"] = "1"
    out = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, check=False
    )
    if out.returncode != 0:
        raise RuntimeError(f"child process failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def fresh_process(cold_runs: int, warm_runs: int) -> dict[str, dict | None]:
    """Median timings of ``import quadenv`` + ``gym.make`` + reset + first step in fresh processes.

    cold: each run with its own empty numba cache directory; "cold_jit" the same with the
    ahead-of-time build off (QUADENV_DISABLE_AOT), so that the JIT compiles the kernel; "cold_vector"
    the same for ``gym.make_vec`` with VECTOR_COLD_N envs, whose kernel is always the JIT's. warm:
    runs with the cache the first cold run filled ("own": the same, with numpy and gymnasium
    imported before the clock starts). With no cold run, the warm runs use the default numba cache
    as it stands.
    """
    results: dict[str, list[dict]] = {"cold": [], "cold_jit": [], "cold_vector": [], "warm": [],
                                      "own": [], "cold_vector_checkpoint": [],
                                      "cold_vector_track": [], "cold_track": []}  # fmt: skip

    def warm(cache: str | None) -> None:
        for _ in range(warm_runs):
            results["warm"].append(run_child(_FIRST_STEP_CHILD, ["0", "0"], cache))
            results["own"].append(run_child(_FIRST_STEP_CHILD, ["1", "0"], cache))

    def cold(kind: str, args: list[str], jit_only: bool) -> None:
        with tempfile.TemporaryDirectory(prefix="quadenv-numba-") as cache:
            results[kind].append(run_child(_FIRST_STEP_CHILD, args, cache, jit_only))

    if cold_runs == 0:
        warm(None)
    for k in range(cold_runs):
        with tempfile.TemporaryDirectory(prefix="quadenv-numba-") as cache:
            results["cold"].append(run_child(_FIRST_STEP_CHILD, ["0", "0"], cache))
            if k == 0:
                warm(cache)
        cold("cold_jit", ["0", "0"], jit_only=True)
        cold("cold_vector", ["0", str(VECTOR_COLD_N)], jit_only=False)
        cold("cold_vector_checkpoint", ["0", str(VECTOR_COLD_N), CHECKPOINT], jit_only=False)
        cold("cold_vector_track", ["0", str(VECTOR_COLD_N), "quadenv/Track-v0"], jit_only=False)
        cold("cold_track", ["0", "0", "quadenv/Track-v0"], jit_only=False)
    return {
        kind: {key: statistics.median(r[key] for r in runs) for key in runs[0]} if runs else None
        for kind, runs in results.items()
    }


# Reporting ---------------------------------------------------------------------------------------
def git_revision() -> str:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, check=True,
                              timeout=5).stdout  # fmt: skip

    try:
        rev = git("rev-parse", "--short", "HEAD").strip()
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + (" (modified)" if dirty.strip() else "")


def print_machine(pyflyt_version: str | None) -> None:
    import numba

    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"cores available to this process: {cores}, numba threads: {numba.get_num_threads()}")
    versions = (
        f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__},"
        f" numba {numba.__version__}, quadenv {quadenv.__version__} (git {git_revision()})"
    )
    if pyflyt_version:
        versions += f", PyFlyt {pyflyt_version}"
    print(versions)
    print(f"env step compiled at install (quadenv._aot): {_jit.aot_status()}")
    if os.environ.get("QUADENV_DISABLE_JIT", "0") not in ("", "0"):
        print("note: QUADENV_DISABLE_JIT is set, so the physics runs as plain Python")
    if os.cpu_count() != 2:
        print("note: the targets are stated for a 2-core machine")


def print_table(rows: Sequence[Case], cartpole: float) -> None:
    print(f"{'benchmark':<44}{'env-steps/s':>14}{'spread':>9}{'x CartPole':>12}  note")
    for row in rows:
        print(
            f"{row.name:<44}{row.median:>14,.0f}{row.spread:>8.0%} {row.median / cartpole:>11.2f}"
            f"  {row.note}"
        )


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def load_pyflyt() -> tuple[str | None, str | None]:
    """(PyFlyt's QuadX-Hover env id, PyFlyt's version), or Nones when PyFlyt is not installed."""
    try:
        import PyFlyt
        import PyFlyt.gym_envs
    except ImportError:
        return None, None
    ids = [env_id for env_id in gym.registry if env_id.startswith("PyFlyt/QuadX-Hover")]
    if not ids:
        return None, getattr(PyFlyt, "__version__", "unknown")
    env_id = max(ids, key=lambda i: int(i.rsplit("-v", 1)[1]) if i.rsplit("-v", 1)[1].isdigit() else -1)
    return env_id, getattr(PyFlyt, "__version__", "unknown")


# Main --------------------------------------------------------------------------------------------
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="tiny budgets, fewer sizes: a smoke run")
    p.add_argument("--budget", type=float, help="seconds per timed repeat (default 0.5; quick 0.03)")
    p.add_argument("--repeats", type=int, help="timed repeats per figure, median taken (default 7)")
    p.add_argument("--warmup", type=float, help="warm-up seconds per figure (default 0.3)")
    p.add_argument("--sizes", type=int, nargs="+", help=f"vector env sizes (default {VECTOR_SIZES})")
    p.add_argument(
        "--cold-runs",
        type=int,
        help="fresh processes with an empty numba cache (default 3; 0 skips them)",
    )
    p.add_argument("--warm-runs", type=int, help="fresh processes with a filled cache (default 5)")
    args = p.parse_args(argv)
    quick = args.quick
    defaults = {
        "budget": 0.03 if quick else 0.5,
        "repeats": 3 if quick else 7,
        "warmup": 0.02 if quick else 0.3,
        "sizes": list(QUICK_VECTOR_SIZES if quick else VECTOR_SIZES),
        "cold_runs": 1 if quick else 3,
        "warm_runs": 1 if quick else 5,
    }
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.budget <= 0 or args.warmup < 0 or args.repeats < 1:
        p.error("--budget must be positive, --warmup non-negative and --repeats at least 1")
    if any(n < 1 for n in args.sizes):
        p.error("--sizes must be positive integers")
    if args.cold_runs < 0 or args.warm_runs < 1:
        p.error("--cold-runs must be non-negative and --warm-runs at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    pyflyt_id, pyflyt_version = load_pyflyt()
    print("quadenv throughput benchmark")
    print_machine(pyflyt_version)
    print(
        f"timing: median of {args.repeats} repeats of ~{args.budget:g} s after a {args.warmup:g} s"
        " warm-up, all cases in turn; random actions drawn beforehand; resets on episode end included;"
        " target ratios: median of the ratios within each repeat"
    )
    print()

    # Every case is built first, then all are timed in turn (measure_interleaved).
    cartpole = single_case("CartPole-v1, gymnasium.make", gym.make("CartPole-v1"))
    cases = [cartpole, single_case("CartPole-v1, unwrapped", gym.make("CartPole-v1").unwrapped)]
    if pyflyt_id is not None:
        cases.append(single_case(f"{pyflyt_id}, gymnasium.make", gym.make(pyflyt_id)))
    single = [
        single_case(f"Hover-v0 {mode}, gymnasium.make", gym.make(HOVER, action_mode=mode))
        for mode in ACTION_MODES
    ]
    cases += single
    cases.append(single_case(f"Hover-v0 {DEFAULT_MODE}, unwrapped", gym.make(HOVER).unwrapped))
    cases.append(single_case("Checkpoint-v0, gymnasium.make", gym.make(CHECKPOINT)))
    vector, memory = {}, {}
    for n in args.sizes:
        vector[n], memory[n] = vector_case(n)
        cases.append(vector[n])
    if 4096 in args.sizes:
        cases.append(vector_case(4096, keep_results=True)[0])
        cases.append(vector_case(4096, near_hover=True)[0])
    kernels = [kernel_case(False), kernel_case(True)]
    cases += kernels
    # timed in turn with each reference next to what is compared with it (the target ratios)
    order = [c for c in cases if c not in kernels and c is not vector.get(4096)]
    if 4096 in vector:
        order += [vector[4096]]
    measure_interleaved(order + kernels, args.budget, args.repeats, args.warmup)
    for case in cases:
        if case.close is not None:
            case.close()
    rows = cases
    print_table(rows, cartpole.median)
    if pyflyt_id is None:
        print("PyFlyt QuadX-Hover: skipped (PyFlyt is not installed)")
    print()

    print(f"tasks and disturbances (vector env, N = {BUSY_N}, time per step against the plain one):")
    task_cases = disturbance_cases()
    measure_interleaved([c for c, _ in task_cases], args.budget, args.repeats, args.warmup)
    disturbance_ratios = []
    for case, reference in task_cases:
        if case.close is not None:
            case.close()
        if reference is None:
            print(f"  {case.name:<52}{case.median:>12.3e} env-steps/s  {case.note}")
            continue
        ratio = paired_ratio(reference, case)  # time per step, the case's over the reference's
        line = (f"  {case.name:<52}{case.median:>12.3e} env-steps/s  {ratio:.2f}x the time of "
                f"{reference.name}")  # fmt: skip
        if case.name.endswith(ALL_DISTURBANCES):  # the sum of the ones above: information only
            print(line)
            continue
        if case.name.startswith("Track"):
            target = TARGET_TASK_VS_HOVER
        else:
            target = TARGET_REALISM if REALISM in case.name else TARGET_DISTURBED
        disturbance_ratios.append((case.name, ratio, target))
        print(f"{line}  (target <= {target:g})  {verdict(ratio <= target)}")
    print()

    print(f"with another process keeping one core busy (vector env, N = {BUSY_N}, Hover-v0):")
    busy_cases = busy_core_cases()
    busy = busy_process()
    try:
        measure_interleaved(busy_cases, args.budget, args.repeats, args.warmup)
    finally:
        busy.terminate()
        busy.wait()
    for case in busy_cases:
        if case.close is not None:
            case.close()
    print_table(busy_cases, cartpole.median)
    chosen_vs_one = paired_ratio(busy_cases[0], busy_cases[1])
    print()

    print("memory per env (vector env, Hover-v0):")
    for n, per_env in memory.items():
        if per_env is not None:
            print(f"  per-env arrays at N = {n}: {per_env:,.0f} B")
    threshold = parallel_min_envs() or 256
    rss = run_child(_MEMORY_CHILD, [str(MEMORY_N), str(threshold)])
    print(
        f"  resident set growth from N = 1 to N = {MEMORY_N} (fresh process):"
        f" {rss['per_env']:,.0f} B per env ({(rss['after'] - rss['before']) / 2**20:.1f} MiB)"
    )
    print()

    fresh = fresh_process(args.cold_runs, args.warm_runs)
    print(
        f"fresh process (median of {args.cold_runs} cold and {args.warm_runs} warm runs; first step ="
        " import + gym.make (gym.make_vec) + reset + step):"
    )
    print(f"  {'':<40}{'import':>9}{'make':>9}{'reset':>9}{'step':>9}{'first step':>12}")
    labels = {
        "cold": "cold (empty numba cache)",
        "cold_jit": "cold, JIT only (QUADENV_DISABLE_AOT)",
        "cold_vector": f"cold, vector env N = {VECTOR_COLD_N}",
        "cold_vector_checkpoint": f"cold, Checkpoint-v0 vector N = {VECTOR_COLD_N}",
        "cold_vector_track": f"cold, Track-v0 vector N = {VECTOR_COLD_N}",
        "cold_track": "cold, Track-v0 single env",
        "warm": "warm (numba cache filled)",
        "own": "warm, numpy + gymnasium preloaded",
    }
    for kind, label in labels.items():
        t = fresh[kind]
        if t is None:
            print(f"  {label:<40}not measured (--cold-runs 0)")
            continue
        print(
            f"  {label:<40}{t['import']:>8.3f}s{t['make']:>8.3f}s{t['reset']:>8.3f}s"
            f"{t['step']:>8.3f}s{t['first_step']:>11.3f}s"
        )
    print()

    print("targets:")
    ratio = min(paired_ratio(case, cartpole) for case in single)
    print(
        f"  single env (gymnasium.make, slowest mode) / CartPole-v1: {ratio:.2f}"
        f" (target >= {TARGET_SINGLE_VS_CARTPOLE:g})  {verdict(ratio >= TARGET_SINGLE_VS_CARTPOLE)}"
    )
    best_kernel = max(kernels, key=lambda r: r.median)
    if 4096 in vector:
        v = vector[4096].median
        print(
            f"  vector env N = 4096 / 5e6 env-steps/s: {v / TARGET_VECTOR_4096:.2f}"
            f" (target >= 1)  {verdict(v >= TARGET_VECTOR_4096)}"
        )
        ratio = paired_ratio(vector[4096], best_kernel)
        print(
            f"  vector env N = 4096 / {best_kernel.name}: {ratio:.2f}"
            f" (target >= {TARGET_VECTOR_VS_KERNEL:g})  {verdict(ratio >= TARGET_VECTOR_VS_KERNEL)}"
        )
    else:
        print("  vector env N = 4096: not measured (not in --sizes)")
    print(
        f"  vector env N = {BUSY_N}, one core busy, threads chosen / 1 thread: {chosen_vs_one:.2f}"
        f" (target >= {TARGET_BUSY_VS_ONE_THREAD:g})"
        f"  {verdict(chosen_vs_one >= TARGET_BUSY_VS_ONE_THREAD)}"
    )
    t = fresh["warm"]["import"]
    print(
        f"  import quadenv: {t:.3f} s (target < {TARGET_IMPORT_S:g} s)  {verdict(t < TARGET_IMPORT_S)}"
    )
    if fresh["cold"] is not None:
        t = fresh["cold"]["first_step"]
        print(
            f"  first step, cold: {t:.2f} s (target < {TARGET_FIRST_STEP_COLD_S:g} s)"
            f"  {verdict(t < TARGET_FIRST_STEP_COLD_S)}"
        )
    t = fresh["warm"]["first_step"]
    print(
        f"  first step, warm: {t:.2f} s (target < {TARGET_FIRST_STEP_WARM_S:g} s)"
        f"  {verdict(t < TARGET_FIRST_STEP_WARM_S)}"
    )
    for name, ratio, target in disturbance_ratios:
        print(f"  {name}: {ratio:.2f}x the plain step's time (target <= {target:g})"
              f"  {verdict(ratio <= target)}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

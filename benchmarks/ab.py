"""A/B of env-steps per second between two builds of quadenv, measured in one run.

Each side is a Python interpreter with its own quadenv installed (a worktree of the other commit
with its own virtual environment, built with ``pip install -e .``). Both are started once as
persistent children; the cases take turns, A then B, one timed run of about ``--budget`` seconds
each per round, so that a change of load on the machine falls on both alike. Printed first: the
machine, each side's quadenv (its source folder, the commit checked out there, ``+changes`` where
the package's files differ from it) and versions, and the load. Per case: the median env-steps/s
of each side over the rounds, the spread ((max - min) / median), the ratio of the medians B / A,
and the paired ratio, the median over the rounds of B / A within a round (A and B ran one after
the other, so a burst of load that falls on one round moves it less). ``--cartpole`` adds
CartPole-v1 (``gymnasium.make``) as a case on side B, against which the single env is compared.

    python benchmarks/ab.py --a ../old/.venv/bin/python --b .venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from machine import MachineLoad, cpu_name

CHILD = r"""
import json, sys, time
import gymnasium as gym
import numpy as np
import quadenv

envs = {}

def build(case):
    env_id, n, kwargs = case["id"], case["n"], case.get("kwargs", {})
    if n == 0:  # a single env through gymnasium.make
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        actions = np.zeros((256, *env.action_space.shape), env.action_space.dtype)
        def run(steps):
            for k in range(steps):
                _, _, te, tr, _ = env.step(actions[k % 256])
                if te or tr:
                    env.reset()
            return steps
    else:
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        actions = (rng.uniform(-1.0, 1.0, (8, n, 4)) * 0.2).astype(np.float32)
        def run(steps):
            for k in range(steps):
                env.step(actions[k % 8])
            return steps * n
    return run

for line in sys.stdin:
    case = json.loads(line)
    if case == "about":  # what this side runs
        import platform
        from importlib.metadata import version
        about = {"quadenv": quadenv.__file__, "python": platform.python_version()}
        about.update({p: version(p) for p in ("numpy", "numba", "gymnasium")})
        print(json.dumps(about), flush=True)
        continue
    key = json.dumps(case, sort_keys=True)
    if case["id"] not in gym.registry:
        print(json.dumps(None), flush=True)
        continue
    if key not in envs:
        run = build(case)
        t = time.perf_counter(); run(5)  # compile / warm up, then size the run
        steps = 1
        while True:
            t = time.perf_counter(); run(steps); dt = time.perf_counter() - t
            if dt > 0.05: break
            steps *= 2
        envs[key] = (run, max(1, int(steps * case["budget"] / dt)))
    run, steps = envs[key]
    t = time.perf_counter(); done = run(steps); dt = time.perf_counter() - t
    print(json.dumps(done / dt), flush=True)
"""

CASES = (
    ("single Hover", {"id": "quadenv/Hover-v0", "n": 0}),
    ("single Checkpoint", {"id": "quadenv/Checkpoint-v0", "n": 0}),
    ("single Track", {"id": "quadenv/Track-v0", "n": 0}),
    ("vector Hover N=64", {"id": "quadenv/Hover-v0", "n": 64}),
    ("vector Hover N=4096", {"id": "quadenv/Hover-v0", "n": 4096}),
    ("vector Checkpoint N=4096", {"id": "quadenv/Checkpoint-v0", "n": 4096}),
    ("vector Hover N=4096 1 thread", {"id": "quadenv/Hover-v0", "n": 4096,
                                      "kwargs": {"num_threads": 1}}),
    ("vector Checkpoint N=4096 1 thread", {"id": "quadenv/Checkpoint-v0", "n": 4096,
                                           "kwargs": {"num_threads": 1}}),
    ("vector Track N=4096 1 thread", {"id": "quadenv/Track-v0", "n": 4096,
                                      "kwargs": {"num_threads": 1}}),
    ("vector Track N=4096", {"id": "quadenv/Track-v0", "n": 4096}),
    ("vector Hover N=4096 gusts", {"id": "quadenv/Hover-v0", "n": 4096,
                                   "kwargs": {"disturbances": {"gust_std": 0.5}}}),
    ("vector Hover N=4096 noise", {"id": "quadenv/Hover-v0", "n": 4096,
                                   "kwargs": {"disturbances": {"observation_noise_std": 0.01}}}),
    ("vector Checkpoint N=4096 random", {"id": "quadenv/Checkpoint-v0", "n": 4096,
                                         "kwargs": {"layout": "random"}}),
)  # fmt: skip


def ask(proc: subprocess.Popen, request):
    """One request to a side's child and its answer (None: the side has no such env)."""
    proc.stdin.write(json.dumps(request) + "\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())


def source_commit(package_file: str) -> str:
    """The commit checked out where a side's quadenv lives, ``+changes`` where the package's files
    differ from it; the folder where it is not a git checkout."""
    folder = os.path.dirname(os.path.dirname(os.path.abspath(package_file)))
    try:
        commit = subprocess.run(
            ["git", "-C", folder, "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        changes = subprocess.run(
            ["git", "-C", folder, "status", "--porcelain", "--", "quadenv"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return folder
    return f"{commit}{' +changes' if changes else ''} ({folder})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--a", required=True, help="the reference side's python")
    parser.add_argument("--b", default=sys.executable, help="the other side's python")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--budget", type=float, default=0.4)
    parser.add_argument("--cases", nargs="*", help="substrings of case names to run (default all)")
    parser.add_argument("--cartpole", action="store_true")
    args = parser.parse_args()
    cases = [(n, c) for n, c in CASES if not args.cases or any(s in n for s in args.cases)]
    if args.cartpole:
        cases.append(("single CartPole-v1", {"id": "CartPole-v1", "n": 0}))
    # -P: the child imports the quadenv its interpreter has installed, not one in the working directory
    sides = {name: subprocess.Popen([python, "-P", "-c", CHILD], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, text=True)
             for name, python in (("A", args.a), ("B", args.b))}  # fmt: skip
    about = {side: ask(proc, "about") for side, proc in sides.items()}
    load = MachineLoad()
    rates = {(name, side): [] for name, _ in cases for side in sides}
    for _ in range(args.rounds):
        for name, case in cases:
            for side, proc in sides.items():
                rates[name, side].append(ask(proc, {**case, "budget": args.budget}))
    for proc in sides.values():
        proc.stdin.close()
        proc.wait()
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores; {args.rounds} rounds of {args.budget} s")
    for side, python in (("A", args.a), ("B", args.b)):
        info = about[side]
        versions = ", ".join(f"{p} {info[p]}" for p in ("python", "numpy", "numba", "gymnasium"))
        print(f"{side} = {python}: quadenv {source_commit(info['quadenv'])}, {versions}")
    print(f"load: {load.report()}")
    print(f"{'case':34s} {'A steps/s':>11s} {'spread':>7s} {'B steps/s':>11s} {'spread':>7s}"
          f" {'B/A':>6s} {'paired':>6s}")  # fmt: skip
    for name, _ in cases:
        row = f"{name:34s}"
        medians = {}
        for side in sides:
            values = [v for v in rates[name, side] if v is not None]
            if values:
                med = statistics.median(values)
                medians[side] = med
                row += f" {med:11.3e} {(max(values) - min(values)) / med:7.2f}"
            else:
                row += f" {'-':>11s} {'':>7s}"
        if len(medians) == 2:
            pairs = zip(rates[name, "A"], rates[name, "B"])
            paired = [b / a for a, b in pairs if a is not None and b is not None]
            row += f" {medians['B'] / medians['A']:6.3f} {statistics.median(paired):6.3f}"
        print(row, flush=True)


if __name__ == "__main__":
    main()

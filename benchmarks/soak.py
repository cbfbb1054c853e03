"""Soak test: millions of vector env-steps with every disturbance and randomisation on.

Hover-v0 and Checkpoint-v0 (a random course at every reset) in every action mode, each a native
vector env of ``--num-envs`` envs with wind, gusts, observation noise, a motor lag and domain
randomisation of mass, inertia and rotor constants, flown by random actions and by bang-bang
actions (every entry -1 or +1) in turn. The envs take equal shares of ``--steps`` million env-steps.
Prints the number of non-finite observation entries and rewards (must be 0), the episode ends by
termination reason and by time limit, and the resident set size over the run (must stay flat).

    python benchmarks/soak.py                 # 10 million env-steps
    python benchmarks/soak.py --steps 0.2     # a short run
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import quadenv  # noqa: F401
from quadenv.sim.actions import ACTION_MODES

DISTURBANCES = {
    "wind_velocity": (3.0, -2.0, 0.5),
    "gust_std": 1.5,
    "gust_timescale": 0.5,
    "observation_noise_std": 0.02,
    "motor_tau": 0.03,
    "mass_range": 0.25,
    "inertia_range": 0.25,
    "k_range": 0.1,
    "b_range": 0.1,
}
TASKS = {"quadenv/Hover-v0": {}, "quadenv/Checkpoint-v0": {"layout": "random"}}
SAMPLES = 10  # resident set samples over the run
POOL = 16  # pre-drawn action batches per kind


def resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def soak(total_steps: int, num_envs: int, seed: int = 0) -> dict:
    """Run the soak; returns its figures (non_finite, ends, rss samples, env_steps, seconds)."""
    envs = []
    for k, (env_id, kwargs) in enumerate(TASKS.items()):
        for j, mode in enumerate(ACTION_MODES):
            env = gym.make_vec(env_id, num_envs=num_envs, action_mode=mode,
                               disturbances=DISTURBANCES, **kwargs)  # fmt: skip
            env.reset(seed=seed + 1000 * (3 * k + j))
            envs.append((f"{env_id.split('/')[1]} {mode}", env))
    rng = np.random.default_rng(seed)
    random_pool = [rng.uniform(-1, 1, (num_envs, 4)).astype(np.float32) for _ in range(POOL)]
    bang_pool = [np.sign(a).astype(np.float32) for a in random_pool]
    steps_per_env = max(1, total_steps // (num_envs * len(envs)))
    non_finite = 0
    ends: collections.Counter = collections.Counter()
    rss = []
    every = max(1, steps_per_env // SAMPLES)
    start = time.perf_counter()
    for t in range(steps_per_env):
        pool = random_pool if (t // 50) % 2 == 0 else bang_pool  # 50 steps of each in turn
        action = pool[t % POOL]
        for _, env in envs:
            obs, reward, terminated, truncated, info = env.step(action)
            if not (np.isfinite(obs).all() and np.isfinite(reward).all()):
                non_finite += int(np.count_nonzero(~np.isfinite(obs)))
                non_finite += int(np.count_nonzero(~np.isfinite(reward)))
            if terminated.any():
                reasons = info["termination_reason"][terminated]
                ends.update(reasons.tolist())
            timeouts = np.count_nonzero(truncated & ~terminated)
            if timeouts:
                ends["time limit"] += int(timeouts)
        if t % every == 0 or t == steps_per_env - 1:
            rss.append((t * num_envs * len(envs), resident_bytes()))
    seconds = time.perf_counter() - start
    for _, env in envs:
        env.close()
    return {
        "non_finite": non_finite,
        "ends": dict(ends),
        "rss": rss,
        "env_steps": steps_per_env * num_envs * len(envs),
        "seconds": seconds,
        "envs": [name for name, _ in envs],
    }


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=float, default=10.0, help="million env-steps in all (default 10)")
    p.add_argument("--num-envs", type=int, default=4096, help="envs per vector env (default 4096)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.steps <= 0 or args.num_envs < 1:
        p.error("--steps and --num-envs must be positive")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    print("quadenv soak: vector envs with every disturbance and randomisation on")
    print(f"disturbances: {DISTURBANCES}")
    result = soak(round(args.steps * 1e6), args.num_envs, args.seed)
    print(f"envs: {', '.join(result['envs'])} ({args.num_envs} each; random course on Checkpoint)")
    print(
        f"env-steps: {result['env_steps']:,} in {result['seconds']:.1f} s"
        f" ({result['env_steps'] / result['seconds']:,.0f} env-steps/s), random and bang-bang actions"
    )
    print(f"non-finite observation entries and rewards: {result['non_finite']}")
    print("episode ends:")
    for reason, count in sorted(result["ends"].items(), key=lambda kv: -kv[1]):
        print(f"  {reason:<16}{count:>12,}")
    print("resident set:")
    for steps, rss in result["rss"]:
        print(f"  after {steps:>13,} env-steps: {rss / 2**20:8.1f} MiB")
    samples = [rss for _, rss in result["rss"]]
    growth = (samples[-1] - samples[min(1, len(samples) - 1)]) / 2**20
    print(f"  growth after the first sample: {growth:+.1f} MiB")
    ok = result["non_finite"] == 0
    print(f"non-finite values: {'none' if ok else 'FOUND'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

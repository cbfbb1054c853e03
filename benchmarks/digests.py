"""Digests of what the envs return on fixed seeds: one line per configuration.

A refactor of the kernel or of the tasks that must not change any number is checked by running
this script on the old commit (built in a worktree) and on the new one and comparing the lines
(``diff``). Each configuration runs a single env and a vector env with autoreset for a few hundred
steps of seeded random actions, resetting where episodes end, and hashes every observation,
reward, terminated and truncated flag, and the info entries (state, rotor speeds, reward terms,
termination reasons, checkpoint index, success, wind force); the disturbed cases' vector envs
also run in SAME_STEP mode (their final observations and infos hashed too) and with 300 envs,
which step on threads.

    python benchmarks/digests.py > digests.txt
    python benchmarks/digests.py --case hover-imu-sensed  # one case
"""

from __future__ import annotations

import argparse
import hashlib
import itertools

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import quadenv  # noqa: F401  (registers the envs)

MODES = ("thrust_torque", "rotor_speeds", "thrust_rates")
DISTURBED = {
    "wind_velocity": (1.0, -0.5, 0.2), "gust_std": 0.8, "gust_timescale": 0.5,
    "observation_noise_std": 0.01, "motor_tau": 0.02, "mass_range": 0.2, "inertia_range": 0.2,
    "k_range": 0.1, "b_range": 0.1,
}  # fmt: skip
# the sensing and latency options: command latency, observation delay, gyro bias, ground effect
SENSED = {
    "action_delay": (0, 2), "observation_delay": (1, 3), "gyro_bias_std": 0.02,
    "ground_effect_radius": 0.1, "observation_noise_std": 0.01, "gust_std": 0.5,
}  # fmt: skip
RANDOMISED = {"mass_range": 0.2, "inertia_range": 0.2, "k_range": 0.1, "b_range": 0.1}
START = (0.2, -0.1, 1.1, 0.05, -0.05, 0.1, 0.1, 0.0, -0.1, 0.0, 0.1, 0.0)  # a reset option's state
# (name, env id, keyword arguments, reset options)
CASES = (
    ("hover", "quadenv/Hover-v0", {}, None),
    ("hover-last-action", "quadenv/Hover-v0", {"include_last_action": True}, None),
    ("hover-target", "quadenv/Hover-v0", {}, {"target": (0.5, -0.5, 1.5)}),
    ("hover-randomised", "quadenv/Hover-v0", {"disturbances": RANDOMISED}, None),
    ("hover-disturbed", "quadenv/Hover-v0", {"disturbances": DISTURBED}, None),
    ("checkpoint-L", "quadenv/Checkpoint-v0", {}, None),
    ("checkpoint-random", "quadenv/Checkpoint-v0", {"task": {"layout": "random"}}, None),
    ("checkpoint-course", "quadenv/Checkpoint-v0", {}, {"checkpoints": [(0.5, 0, 1), (0.5, 0.5, 1)]}),
    ("checkpoint-disturbed", "quadenv/Checkpoint-v0",
     {"disturbances": DISTURBED, "task": {"layout": "random"}, "include_last_action": True}, None),
    ("hover-state", "quadenv/Hover-v0", {"disturbances": DISTURBED}, {"state": START}),
    ("checkpoint-random-state", "quadenv/Checkpoint-v0",
     {"disturbances": RANDOMISED, "task": {"layout": "random"}}, {"state": START}),
    ("track", "quadenv/Track-v0", {}, None),
    ("track-random", "quadenv/Track-v0", {"task": {"trajectory": "random"}}, None),
    ("track-disturbed", "quadenv/Track-v0",
     {"disturbances": DISTURBED, "task": {"trajectory": "random"}, "include_last_action": True}, None),
    ("hover-imu", "quadenv/Hover-v0", {"observation_mode": "imu"}, None),
    ("hover-sensed", "quadenv/Hover-v0", {"disturbances": SENSED, "include_last_action": True}, None),
    ("hover-imu-sensed", "quadenv/Hover-v0",
     {"disturbances": SENSED, "observation_mode": "imu", "include_last_action": True}, None),
    ("checkpoint-imu-sensed", "quadenv/Checkpoint-v0",
     {"disturbances": SENSED, "observation_mode": "imu", "task": {"layout": "random"}}, None),
    ("track-sensed", "quadenv/Track-v0", {"disturbances": SENSED, "include_last_action": True}, None),
    ("hover-history", "quadenv/Hover-v0", {"disturbances": SENSED, "action_history": 8}, None),
    ("checkpoint-integral", "quadenv/Checkpoint-v0",
     {"disturbances": SENSED, "task": {"layout": "random"}, "error_integral": 0.5}, None),
)  # fmt: skip
# the cases whose vector env also runs in SAME_STEP mode and at a size that steps on threads
MORE_VECTOR = ("hover-disturbed", "checkpoint-disturbed", "track-disturbed", "hover-imu-sensed",
               "hover-history", "checkpoint-integral")  # fmt: skip
THREADED_N = 300


def _update(sha, *arrays) -> None:
    for a in arrays:
        sha.update(np.ascontiguousarray(a).tobytes())


def _info(sha, info: dict) -> None:
    for key in sorted(info):
        value = info[key]
        if isinstance(value, dict):
            _update(sha, np.array([value[k] for k in sorted(value)], dtype=np.float64))
        elif isinstance(value, np.ndarray) and value.dtype == object:
            sha.update(repr(value.tolist()).encode())
        else:
            sha.update(key.encode())
            sha.update(repr(np.asarray(value).tolist()).encode())


def single(env_id: str, kwargs: dict, options, steps: int, seed: int) -> str:
    sha = hashlib.sha256()
    env = gym.make(env_id, max_episode_steps=150, **kwargs)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed, options=options)
    _update(sha, obs)
    _info(sha, info)
    for _ in range(steps):
        action = rng.uniform(-1.0, 1.0, 4).astype(np.float32) * 0.3
        obs, reward, terminated, truncated, info = env.step(action)
        _update(sha, obs, np.float64(reward), np.array([terminated, truncated]))
        _info(sha, info)
        if terminated or truncated:
            obs, info = env.reset(options=options)
            _update(sha, obs)
            _info(sha, info)
    return sha.hexdigest()[:16]


def vector(env_id: str, kwargs: dict, options, steps: int, seed: int, n: int,
           autoreset_mode: str = "NextStep") -> str:  # fmt: skip
    sha = hashlib.sha256()
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                       max_episode_steps=60, autoreset_mode=AutoresetMode(autoreset_mode),
                       **kwargs)  # fmt: skip
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed, options=options)
    _update(sha, obs)
    _info(sha, info)
    for _ in range(steps):
        action = (rng.uniform(-1.0, 1.0, (n, 4)) * 0.5).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        _update(sha, obs, reward, terminated, truncated)
        _info(sha, {k: v for k, v in info.items() if k not in ("final_obs", "final_info")})
        if "final_info" in info:
            _update(sha, np.stack([o for o in info["final_obs"] if o is not None]))
            _info(sha, info["final_info"])
    return sha.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--num-envs", type=int, default=40)
    parser.add_argument(
        "--case",
        action="append",
        choices=[c[0] for c in CASES],
        help="run only this case (repeatable; default: all)",
    )
    args = parser.parse_args()
    cases = [c for c in CASES if args.case is None or c[0] in args.case]
    for (name, env_id, kwargs, options), mode in itertools.product(cases, MODES):
        kw = {**kwargs, "action_mode": mode}
        s = single(env_id, kw, options, args.steps, seed=7)
        v = vector(env_id, kw, options, args.steps // 2, seed=11, n=args.num_envs)
        line = f"{name:24s} {mode:14s} single {s}  vector {v}"
        if name in MORE_VECTOR:
            same = vector(env_id, kw, options, args.steps // 2, 11, args.num_envs, "SameStep")
            threaded = vector(env_id, kw, options, args.steps // 4, 13, THREADED_N)
            line += f"  same-step {same}  threaded {threaded}"
        print(line, flush=True)


if __name__ == "__main__":
    main()

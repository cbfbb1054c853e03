"""A Stable-Baselines3 ``VecEnv`` over quadenv's native vector env.

SB3 does not take a Gymnasium vector env, and wrapping N single envs in its ``DummyVecEnv`` would
give up the batched kernel. :class:`QuadSB3VecEnv` drives one :class:`quadenv.envs.QuadVectorEnv`
(in ``SAME_STEP`` autoreset mode, SB3's own convention) and follows ``DummyVecEnv`` to the letter:
a finished env's observation is the first of its next episode, ``infos[i]["terminal_observation"]``
holds the last one of the finished episode and ``infos[i]["TimeLimit.truncated"]`` tells a time
limit from a termination. ``infos[i]["is_success"]`` comes at the end of checkpoint episodes, for
SB3's success-rate logging.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from quadenv.envs.vector import QuadVectorEnv


class QuadSB3VecEnv(VecEnv):
    """``QuadSB3VecEnv("quadenv/Hover-v0", num_envs=16, seed=0, **env_kwargs)``, or wrap an existing
    :class:`QuadVectorEnv` built with ``autoreset_mode=SAME_STEP``."""

    def __init__(self, env: str | QuadVectorEnv, num_envs: int | None = None, seed: int | None = None,
                 **env_kwargs: Any) -> None:  # fmt: skip
        if isinstance(env, str):
            env = gym.make_vec(
                env, num_envs=num_envs or 1, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs
            ).unwrapped
        elif num_envs is not None or env_kwargs:
            raise ValueError("pass num_envs and env kwargs only with an env id")
        if not isinstance(env, QuadVectorEnv):
            raise ValueError(f"env must be an env id or a QuadVectorEnv, got {type(env).__name__}")
        if env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("QuadSB3VecEnv needs a vector env with autoreset_mode=SAME_STEP")
        self.venv = env
        self.render_mode = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_info = info["final_info"]
            for i in np.flatnonzero(dones):
                infos[i] = {
                    "terminal_observation": info["final_obs"][i],
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                }
                if "is_success" in final_info:
                    infos[i]["is_success"] = bool(final_info["is_success"][i])
                if "termination_reason" in final_info and final_info["_termination_reason"][i]:
                    infos[i]["termination_reason"] = final_info["termination_reason"][i]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"the envs of a QuadSB3VecEnv share their configuration; cannot set {attr_name}"
        )

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs):
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

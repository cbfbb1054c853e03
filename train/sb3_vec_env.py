"""A Stable-Baselines3 ``VecEnv`` over quadenv's native vector env.

SB3 does not take a Gymnasium vector env, and wrapping N single envs in its ``DummyVecEnv`` would
give up the batched kernel. :class:`QuadSB3VecEnv` drives one :class:`quadenv.envs.QuadVectorEnv`
(in ``SAME_STEP`` autoreset mode, SB3's own convention) and behaves as ``DummyVecEnv`` over N
single envs made with ``gymnasium.make`` and the same arguments:

* ``step`` returns the same observations, rewards (float32) and dones, and ``infos[i]`` is env i's
  single-env info (``state``, ``rotor_speeds``, ``reward_terms``, the task's own entries such as
  ``checkpoint_index`` and ``is_success``, and where the disturbances or the episode's end have
  them ``wind_force`` and ``termination_reason``) with ``TimeLimit.truncated``; a finished env's
  observation is the first of its next episode, ``infos[i]["terminal_observation"]`` the last of
  the finished one, and
  ``reset_infos[i]`` the new episode's reset info;
* ``reset`` uses the seeds of ``seed()`` and the options of ``set_options()`` once, per env;
* ``env_method("reset", ..., indices=...)`` resets only those envs, each as ``env.reset(...)``
  would, and returns their ``(obs, info)``; ``get_wrapper_attr``, ``set_wrapper_attr`` and
  ``has_wrapper_attr`` work per env too;
* ``get_attr`` gives each env's value (``state``, ``vehicle_params`` and ``np_random`` are per env,
  the configuration is shared); ``set_attr`` stores a value per env that ``get_attr`` then returns,
  as setting an attribute on a wrapped env does (it never changes the simulation);
* ``env_is_wrapped(cls)`` answers as for those single envs: True for the wrappers
  ``gymnasium.make`` puts around them (``PassiveEnvChecker``, ``OrderEnforcing``, ``TimeLimit``)
  and their bases, False for ``Monitor`` (SB3's ``evaluate_policy`` then counts the episodes
  itself, as it does over ``DummyVecEnv``);
* actions must have shape ``(num_envs, 4)``: anything else raises ``ValueError`` (no reshaping).

The per-env info dicts are built from the step's info rows in a few list operations per step
(docs/reliability.md gives the cost).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from quadenv.envs import QuadVectorEnv

_PER_ENV_ATTRS = ("state", "vehicle_params", "np_random")  # what differs between the envs


def _terms_dict_maker(names: tuple[str, ...]):
    """``row -> {name: row[j]}`` over a task's reward terms, as one dict display: half the time of
    ``dict(zip(names, row))``, on the adapter's hot path (one dict per env and step)."""
    if not all(name.isidentifier() for name in names):
        return lambda row: dict(zip(names, row))
    body = ", ".join(f"{name!r}: row[{j}]" for j, name in enumerate(names))
    return eval(f"lambda row: {{{body}}}")  # the source is built from the term names alone


_WRAPPER_METHODS = ("reset", "get_wrapper_attr", "set_wrapper_attr", "has_wrapper_attr")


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
        self._term_names = tuple(env.task.reward_terms)
        # the task's own info entries, as the single env reports them (scalars per env)
        task = env.task
        rows = np.zeros((1, task.int_fields.size), dtype=np.int64)
        self._task_keys = tuple(task.vector_info(rows, np.zeros(1, dtype=np.int64)))
        self._terms_dict = _terms_dict_maker(self._term_names)
        self.render_mode = None
        self._set: list[dict[str, Any]] = [{} for _ in range(env.num_envs)]  # set_attr's values
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._action_shape = (self.num_envs, *env.single_action_space.shape)
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None

    # Stepping and resetting ---------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        n = self.num_envs
        seeds = list(self._seeds)
        options = [dict(o) if o else {} for o in self._options]
        plain = [not o for o in options]
        # one call for the envs without options; each env with options on its own (its rows may
        # differ in shape from the others', a course of another length)
        obs = infos = None
        if all(plain):
            obs, infos = self.venv.reset(seed=_seed_arg(seeds))
            self.reset_infos = self._per_env(infos)
        else:
            self.reset_infos = [{} for _ in range(n)]
            groups = [np.array(plain)] + [np.arange(n) == i for i in range(n) if not plain[i]]
            for i, mask in enumerate(groups):
                if not mask.any():
                    continue
                opts = {"reset_mask": mask, **(options[int(np.argmax(mask))] if i else {})}
                obs, infos = self.venv.reset(seed=[s if m else None for s, m in zip(seeds, mask)],
                                             options=opts)  # fmt: skip
                for j, info in zip(np.flatnonzero(mask).tolist(), self._per_env(infos, mask)):
                    self.reset_infos[j] = info
            obs = obs.copy()
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if np.shape(actions) != self._action_shape:  # no reshaping: DummyVecEnv hands row i to env i
            raise ValueError(
                f"actions must have shape {self._action_shape} (one row per env), got shape "
                f"{np.shape(actions)}"
            )
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        time_limits = (truncated & ~terminated).tolist()
        if not dones.any():
            return obs, rewards.astype(np.float32), dones, self._per_env(info, None, time_limits)
        final = info["final_info"]
        ended = final["_state"]  # the envs whose episode ended
        infos = self._per_env(info, None, time_limits)
        index = np.flatnonzero(ended).tolist()
        finals = self._per_env(final, ended, [time_limits[i] for i in index])
        final_obs = info["final_obs"]
        for i, d in zip(index, finals):
            d["terminal_observation"] = final_obs[i]
            new = infos[i]
            del new["TimeLimit.truncated"]
            self.reset_infos[i] = new
            infos[i] = d
        return obs, rewards.astype(np.float32), dones, infos

    def _per_env(self, info: dict, mask: np.ndarray | None = None, time_limits=None) -> list[dict]:
        """The single-env info dicts of a vector env's info (of the envs in ``mask``, default all;
        with ``TimeLimit.truncated`` from ``time_limits``): views of its rows, built list-wise."""
        index = slice(None) if mask is None else np.flatnonzero(mask)
        state = info["state"]
        names = self._term_names
        rows = self.venv.reward_term_rows(info)  # the terms where the info's rows hold them
        if rows is not None:
            terms = rows[index].tolist()
        else:
            terms = np.column_stack([info["reward_terms"][k][index] for k in names]).tolist()
        term_dicts = map(self._terms_dict, terms)
        states, rotors = list(state[index]), list(info["rotor_speeds"][index])
        if time_limits is None:
            dicts = [
                {"state": s, "rotor_speeds": w, "reward_terms": t}
                for s, w, t in zip(states, rotors, term_dicts)
            ]
        else:
            dicts = [
                {"state": s, "rotor_speeds": w, "reward_terms": t, "TimeLimit.truncated": q}
                for s, w, t, q in zip(states, rotors, term_dicts, time_limits)
            ]
        if "termination_reason" in info:
            reasons = info["termination_reason"][index].tolist()
            for d, reason in zip(dicts, reasons):
                if reason is not None:
                    d["termination_reason"] = reason
        for key in self._task_keys:  # the task's own entries (Task.vector_info)
            if key in info:
                for d, value in zip(dicts, info[key][index].tolist()):
                    d[key] = value
        if "wind_force" in info:
            for d, f in zip(dicts, list(info["wind_force"][index])):
                d["wind_force"] = f
        return dicts

    def close(self) -> None:
        self.venv.close()

    # Attributes and methods per env ---------------------------------------------------------------
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        index = list(self._get_indices(indices))
        for i in index:
            if not 0 <= int(i) < self.num_envs:
                raise IndexError(f"env index {i} out of range for {self.num_envs} envs")
        return [int(i) for i in index]

    def _attr(self, name: str, i: int) -> Any:
        if name in self._set[i]:
            return self._set[i][name]
        if name == "state":
            return self.venv.env_state(i)
        if name == "vehicle_params":
            return self.venv.env_vehicle_params(i)
        if name == "np_random":
            return self.venv.env_np_random(i)
        return getattr(self.venv, name)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [self._attr(attr_name, i) for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._indices(indices):
            self._set[i][attr_name] = value

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs):
        index = self._indices(indices)
        if method_name == "reset":
            return self._reset_envs(index, *method_args, **method_kwargs)
        if method_name == "get_wrapper_attr":
            return [self._attr(*method_args, i, **method_kwargs) for i in index]
        if method_name == "has_wrapper_attr":
            name = method_args[0] if method_args else method_kwargs["name"]
            return [name in self._set[i] or name in _PER_ENV_ATTRS or hasattr(self.venv, name)
                    for i in index]  # fmt: skip
        if method_name == "set_wrapper_attr":
            name, value = method_args[:2]
            self.set_attr(name, value, index)
            return [None for _ in index]
        raise AttributeError(
            f"QuadSB3VecEnv.env_method calls {list(_WRAPPER_METHODS)} per env; the envs share one "
            f"batch, so {method_name!r} is not available per env"
        )

    def _reset_envs(self, index: list[int], *, seed: int | None = None, options: dict | None = None):
        """``env.reset(seed=seed, options=options)`` of each env in ``index`` (the others go on)."""
        if not index:
            return []
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[index] = True
        seeds = None if seed is None else [seed if m else None for m in mask.tolist()]
        obs, infos = self.venv.reset(seed=seeds, options={**(options or {}), "reset_mask": mask})
        # as DummyVecEnv's env_method, which leaves reset_infos to reset() and the autoresets
        by_env = dict(zip(np.flatnonzero(mask).tolist(), self._per_env(infos, mask)))
        return [(obs[i].copy(), by_env[i]) for i in index]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        wrapped = any(issubclass(w, wrapper_class) for w in self._single_wrappers())
        return [wrapped for _ in self._indices(indices)]

    def _single_wrappers(self) -> tuple[type[gym.Wrapper], ...]:
        """The wrappers around each of the single envs this adapter stands for: what
        ``gymnasium.make`` puts around the env of the vector env's spec (the passive checker, order
        enforcing, the time limit where episodes are truncated, the spec's additional wrappers);
        none around a vector env built without a spec, but the time limit where it truncates."""
        from gymnasium.envs.registration import load_env_creator
        from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

        spec, wrappers = self.venv.spec, []
        if spec is not None:
            if not spec.disable_env_checker:
                wrappers.append(PassiveEnvChecker)
            if spec.order_enforce:
                wrappers.append(OrderEnforcing)
        if self.venv.max_episode_steps is not None:
            wrappers.append(TimeLimit)
        if spec is not None:
            wrappers.extend(load_env_creator(w.entry_point) for w in spec.additional_wrappers)
        return tuple(wrappers)

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return indices


def _seed_arg(seeds: list[int | None]) -> list[int | None] | None:
    return None if all(s is None for s in seeds) else seeds

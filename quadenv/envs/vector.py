"""The native vector environments: a ``gymnasium.vector.VectorEnv`` over one :class:`QuadBatch`.

``gymnasium.make_vec("quadenv/Hover-v0", num_envs=N)`` builds them (``vector_entry_point``). The
N envs step in one compiled pass (on all cores from 256 envs up), their autoresets included; step
counting and truncation happen inside.

Seeding: ``reset(seed=s)`` seeds env i with ``s + i`` (as Gymnasium's ``SyncVectorEnv`` does), so
env i of a vector env seeded s follows, step for step, a single env (``gymnasium.make``) seeded
``s + i`` that is reset whenever its episode ends. ``reset(seed=[s_0, ..., s_N-1])`` gives each its
own seed.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadenv.envs.batch import ACTION_DTYPES, CONFIG_KEYS, BatchConfig, QuadBatch, refcount
from quadenv.envs.single import check_action, make_task
from quadenv.sim.kernel import actions_finite
from quadenv.sim.rows import INFO, INFO_TERMS, IROW, TODO_SKIP, TODO_STEP


def _is_seed(seed) -> bool:
    return isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0


class QuadVectorEnv(BatchConfig, VectorEnv):
    """N independent copies of a quadenv task in one batch (see the env card of the task).

    Takes the arguments of the single env (its env card) and ``num_envs``, ``max_episode_steps``
    (truncation, counted inside), ``autoreset_mode`` (``NEXT_STEP``, the default, or
    ``SAME_STEP``) and ``num_threads`` (threads that step a batch of 256 envs or more; default:
    the cores available; numba's threads, see :mod:`quadenv._threads` for processes forked after
    a parallel step). ``reset(seed=s)`` seeds env i with ``s + i``: env i then follows a single
    env made with the same arguments and seeded ``s + i``, step for step, through its autoresets.

    A reset that raises (a bad seed, a bad row of a batched option) changes no env; ``step()``
    before every env has been reset raises ``ResetNeeded``. Its steps run on numba's threads or on
    one, whichever is measured faster (:mod:`quadenv._threads`), unless ``num_threads`` is given.

    ``step`` and ``reset`` hand out arrays that no later call writes into while the caller holds
    them (itself, a view of it, or a dict it is in), so a caller may keep them without a copy. An
    array the caller has let go of is written again by the next call, which keeps it in the
    cache; the others are new.
    """

    TASK: ClassVar[type]

    def __init__(
        self,
        num_envs: int = 1,
        *,
        task=None,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **kwargs,
    ) -> None:
        if render_mode is not None:
            raise ValueError("the vector env does not render; render a single env instead")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode must be NEXT_STEP or SAME_STEP")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        config = {k: kwargs.pop(k) for k in CONFIG_KEYS if k in kwargs}
        task = make_task(self.TASK, task, kwargs)
        self._batch = b = QuadBatch(num_envs, task, **config)
        self.task = task
        self.num_envs = b.num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        self.metadata = {
            "autoreset_mode": self.autoreset_mode,
            "render_modes": [],
            "render_fps": round(1.0 / b.dt),
        }
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.single_observation_space = spaces.Box(
            b.observation_low, b.observation_high, dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        # the step counts the steps, truncates, and in NEXT_STEP mode marks ended episodes
        b.set_autoreset(self.autoreset_mode == AutoresetMode.NEXT_STEP, max_episode_steps)
        self._all = np.arange(self.num_envs)
        self._action_shape = (self.num_envs, 4)
        self._all_true = np.ones(self.num_envs, dtype=np.bool_)
        self._all_true.flags.writeable = False
        self._term_masks = tuple(f"_{name}" for name in task.reward_terms)
        self._reason_names = np.array(self._batch.reasons, dtype=object)  # code -> reason
        self._all_term_masks = dict.fromkeys(self._term_masks, self._all_true)
        self._reasons: np.ndarray | None = None  # the last termination reasons handed out
        self._started = np.zeros(self.num_envs, dtype=np.bool_)  # envs reset at least once
        self._ready = False  # every env has been reset: step() may run
        self._info_width = INFO_TERMS + len(task.reward_terms)

    @property
    def state(self) -> np.ndarray:
        """The physical states (N, 12), a copy."""
        return self._batch.state.copy()

    def env_state(self, i: int) -> np.ndarray:
        """Env i's physical 12-state, a copy."""
        return self._batch.state[i].copy()

    def env_vehicle_params(self, i: int):
        """Env i's simulated vehicle this episode (see the single env's ``vehicle_params``)."""
        return self._batch.vehicle_params(i)

    def env_delays(self, i: int) -> tuple[int, int]:
        """Env i's action latency and observation delay this episode (the single env's
        ``delays``)."""
        return self._batch.episode_delays(i)

    def env_np_random(self, i: int) -> np.random.Generator | None:
        """Env i's generator, up to date (the single env's ``np_random``; None before its first
        reset)."""
        return self._batch.generator(i)

    def courses(self) -> tuple[np.ndarray, np.ndarray]:
        """Each env's course this episode: the points (N, K, 3), a copy, and how many of each
        env's K rows it uses (N,)."""
        return self._batch.goals.copy(), self._batch.ibuf[:, IROW.count].copy()

    def reward_term_rows(self, info: dict) -> np.ndarray | None:
        """The weighted reward terms (N, terms), ``reward_terms`` order, of an info dict this env
        returned, as a view of its rows; None for another dict."""
        rows = info.get("state")
        rows = rows.base if isinstance(rows, np.ndarray) else None
        if isinstance(rows, np.ndarray) and rows.ndim == 2 and rows.shape[1] == self._info_width:
            return rows[:, INFO_TERMS:]
        return None

    # ------------------------------------------------------------------------------------------
    def _options_for(self, options: dict | None, i: int) -> dict | None:
        """Env i's reset options: a batched option (leading axis N) gives each env its row."""
        if not options:
            return None
        per_env = {}
        single_dims = {"state": 1, **self.task.reset_options}
        for key, value in options.items():
            try:
                array = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"options[{key!r}] must be numbers, got {value!r}") from None
            batched = key in single_dims and array.ndim == single_dims[key] + 1
            if batched and array.shape[0] != self.num_envs:
                raise ValueError(f"options[{key!r}] has {array.shape[0]} rows for {self.num_envs} envs")
            per_env[key] = array[i] if batched else value
        return per_env

    def _seeds(self, seed) -> list[int | None]:
        """Each env's seed from ``reset(seed=...)`` (``ValueError`` naming what is wrong)."""
        n = self.num_envs
        if seed is None:
            return [None] * n
        if _is_seed(seed):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (str, bytes)) or not hasattr(seed, "__len__") or len(seed) != n:
            raise ValueError(
                f"seed must be None, a non-negative int or a list of {n} of them (or None), got {seed!r}"
            )
        seeds = list(seed)
        for i, s in enumerate(seeds):
            if s is not None and not _is_seed(s):
                raise ValueError(f"seed[{i}] must be a non-negative int or None, got {s!r}")
        return [None if s is None else int(s) for s in seeds]

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        # Everything that can be wrong is checked, and every env's episode planned, before any env
        # changes: a reset that raises changes nothing (generators included).
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=np.bool_)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},)"
                )
        seeds = self._seeds(seed)
        b = self._batch
        index = np.flatnonzero(mask).tolist()
        rngs = [
            seeding.np_random(seeds[i])[0] if seeds[i] is not None or b.rngs[i] is None else b.rngs[i]
            for i in index
        ]
        plans: list = []
        try:
            for i, rng in zip(index, rngs):
                plans.append(b.plan_episode(i, rng, self._options_for(options, i)))
        except BaseException:
            for rng, plan in zip(rngs, plans):
                b.undo_plan(rng, plan)
            raise
        if isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        pending = b.todo.copy()  # the envs not reset keep their marked autoresets
        pending[index] = TODO_STEP
        b.todo[:] = TODO_SKIP
        try:
            for i, rng, plan in zip(index, rngs, plans):
                b.begin_episode(i, rng, plan)
            # the last returned arrays belong to the caller; the rows of the envs not reset
            # keep their last step's values (masked out)
            b.new_outputs(keep=True)
            b.run_starts()  # the kernel writes the new episodes, their observations and info rows
        finally:
            b.todo[:] = pending
        if not self._ready:
            self._started[index] = True
            self._ready = bool(self._started.all())
        return b.obs, self._infos(np.asarray(index, dtype=np.intp), b.info_rows)

    def step(self, actions):
        if not self._ready:
            never = np.flatnonzero(~self._started).tolist()
            raise ResetNeeded(f"call reset() before step(): env(s) {never} have no episode yet")
        b = self._batch
        # One kernel call steps the envs and starts the episodes that ended at the last step
        # (NEXT_STEP: reward 0, not terminated), marked by the kernel itself; it counts the steps
        # and truncates. It reads a float array of actions where it is, and the arrays it writes
        # are returned without copies.
        if (
            type(actions) is np.ndarray
            and actions.shape == self._action_shape
            and actions.dtype in ACTION_DTYPES
            and (flags := actions.flags).c_contiguous
            and flags.writeable
            and flags.aligned  # else numba would compile the kernel for one more array type
            and actions_finite(actions)
        ):
            count = b.step_in_place(actions)
        else:  # raises what is wrong, or converts
            count = b.step(check_action(actions, self._action_shape), fresh=True)
        reward, (terminated, truncated) = b.rewards, b.flags()
        if count and self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            finished = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in finished:
                final_obs[i] = b.obs[i].copy()
            final_info = self._infos(finished, b.info_rows)
            # final_info keeps the step's info rows; the step's flags and rewards are returned
            b.new_outputs(keep=True)
            b.todo[:] = TODO_SKIP
            try:
                b.start_episodes(finished)
                b.run_starts()  # the new episodes, into copies of the step's obs and infos
            finally:
                b.todo[:] = TODO_STEP
            infos = self._infos(self._all, b.info_rows)
            infos["final_obs"] = final_obs
            infos["_final_obs"] = done.copy()
            infos["final_info"] = final_info
            infos["_final_info"] = done.copy()
        else:
            infos = self._infos(self._all, b.info_rows, terminated.copy(), b.ended(count))
        return b.obs, reward, terminated, truncated, infos

    def _infos(
        self,
        index: np.ndarray,
        rows: np.ndarray,
        terminated: np.ndarray | None = None,
        ended: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> dict:
        """Gymnasium's vector info: arrays over all envs with ``_key`` masks for ``index``; the
        physical entries are views of ``rows`` (info rows in the kernel's layout, owned by the
        dict from here on). A step's infos come with its ``terminated`` flags (a copy, the
        reasons' mask) and the envs whose episode it ended with their codes (``ended``)."""
        b, n = self._batch, self.num_envs
        if len(index) == n:
            mask, masks = self._all_true, self._all_term_masks
        else:
            mask = np.zeros(n, dtype=np.bool_)
            mask[index] = True
            mask.flags.writeable = False  # one mask serves every key
            masks = dict.fromkeys(self._term_masks, mask)
        terms = dict(zip(b.task.reward_terms, rows[:, INFO_TERMS:].T))
        terms.update(masks)
        infos = {
            "state": rows[:, INFO.state : INFO.state + 12],
            "_state": mask,
            "rotor_speeds": rows[:, INFO.rotor : INFO.rotor + 4],
            "_rotor_speeds": mask,
            "reward_terms": terms,
            "_reward_terms": mask,
        }
        if ended is None:  # a reset's infos, or a final info
            terminated = mask & (b.code != 0)
            listed = terminated.nonzero()[0]
            ended = listed, b.code[listed]
        if np.count_nonzero(ended[1]):  # some terminated (the truncated have code 0)
            infos["termination_reason"] = self._termination_reasons(*ended)
            infos["_termination_reason"] = terminated
        for key, value in b.task.vector_info(b.ibuf, b.code).items():
            infos[key] = value
            infos[f"_{key}"] = mask
        if b.disturbances.has_wind:
            infos["wind_force"] = rows[:, INFO.force : INFO.force + 3]
            infos["_wind_force"] = mask
        return infos

    def _termination_reasons(self, ended: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """The termination reasons of the envs ``ended`` (indices; their termination codes, None
        where 0) in an object array over all envs (None elsewhere): the last one handed out if no
        caller holds it any more (building and freeing an object array of N entries costs more
        than the step's other infos)."""
        reasons = self._reasons
        if (
            reasons is not None
            and self._reasons_refs is not None
            and refcount(reasons) == self._reasons_refs
        ):
            reasons[self._reasons_at] = None
        else:
            reasons = self._reasons = np.empty(self.num_envs, dtype=object)  # None
            self._reasons_refs = refcount(reasons)  # with the same names bound as above
        reasons[ended] = self._reason_names.take(codes)
        self._reasons_at = ended.copy()  # not a view of the batch's outputs
        return reasons

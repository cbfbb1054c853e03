"""The single environment: a thin ``gymnasium.Env`` adapter over a :class:`QuadBatch` of one.

:class:`QuadEnv` is every task's single env; a task's own class (``HoverEnv``) sets its ``TASK``
and carries its env card (:func:`quadenv.envs.registry.env_classes` makes both from the task).
"""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding

from quadenv.envs.batch import BatchConfig, QuadBatch
from quadenv.envs.window import Window, check_window
from quadenv.sim.rows import INVALID_ACTION, IROW, OUT

TRAIL_LENGTH = 200  # positions kept for the rendered trail (2 s at 100 Hz)


def check_action(action, shape: tuple[int, ...]) -> np.ndarray:
    """The action as float64 of ``shape``; ``ValueError`` saying what was received otherwise
    (real numbers only: no strings, bools or complex numbers)."""
    array = np.asarray(action)
    if not isinstance(action, np.ndarray) and array.dtype.kind in "fiu" and _holds_bool(action):
        raise ValueError(f"action must be real numbers (float or int), got a bool in {action!r}")
    if array.dtype.kind not in "fiu":
        if array.dtype.kind in "bcSUV" or (array.dtype.kind == "O" and _has_non_real(array)):
            raise ValueError(
                f"action must be real numbers (float or int), got {array.dtype.name}: {action!r}"
            )
        try:
            array = array.astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be real numbers (float or int), got {action!r}") from None
    array = np.asarray(array, dtype=np.float64)
    if array.shape != shape:
        raise ValueError(f"action must have shape {shape}, got shape {array.shape}: {action!r}")
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite, got {action!r}")
    return array


def _holds_bool(value) -> bool:
    """Whether a (nested) list or tuple holds a bool, which numpy would turn into 0 or 1."""
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return isinstance(value, (bool, np.bool_))


def _has_non_real(array: np.ndarray) -> bool:
    return any(
        isinstance(v, (bool, np.bool_, complex, np.complexfloating, str, bytes)) for v in array.flat
    )


def make_task(cls, task, task_kwargs: dict):
    """The task from an instance, a mapping, or keyword arguments (unknown keys raise)."""
    if task is not None and task_kwargs:
        raise ValueError(f"pass the task as task= or as keywords, not both: {task_kwargs}")
    if task is None:
        return cls.from_dict(task_kwargs)
    return task if isinstance(task, cls) else cls.from_dict(task)


class QuadEnv(BatchConfig, gym.Env):
    """The single env of a task (``TASK``): see the env card of a task's own class."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array", "human"], "render_fps": 100}
    TASK: ClassVar[type]  # the task configuration class of the env

    def __init__(
        self,
        *,
        task=None,
        render_mode: str | None = None,
        action_mode: str = "thrust_torque",
        params=None,
        dt: float = 0.01,
        substeps: int = 1,
        integrator: str = "rk4",
        include_last_action: bool = False,
        action_history: int = 0,
        error_integral: float = 0.0,
        error_integral_radius: float | None = None,
        observation_mode: str = "state",
        disturbances=None,
        rate_loop=None,
        drag: bool = True,
        gyroscopic: bool = True,
        **task_kwargs,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = self.metadata["render_modes"]
            raise ValueError(f"render_mode must be one of {modes} or None, got {render_mode!r}")
        if render_mode == "human":
            check_window()
        self.task = make_task(self.TASK, task, task_kwargs)
        self._batch = b = QuadBatch(
            1,
            self.task,
            params=params,
            action_mode=action_mode,
            dt=dt,
            substeps=substeps,
            integrator=integrator,
            include_last_action=include_last_action,
            action_history=action_history,
            error_integral=error_integral,
            error_integral_radius=error_integral_radius,
            observation_mode=observation_mode,
            disturbances=disturbances,
            rate_loop=rate_loop,
            drag=drag,
            gyroscopic=gyroscopic,
        )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / b.dt)}
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Box(b.observation_low, b.observation_high, dtype=np.float32)
        self._renderer = None
        self._window = None  # the "human" mode's window
        self._trail: deque = deque(maxlen=TRAIL_LENGTH)
        self._needs_reset = True

    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator, up to date: the step draws from its state (its row of the batch's
        ``draws``), which Python's Generator follows where Python asks for it."""
        if self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random()
        if self._batch.rngs[0] is self._np_random:
            return self._batch.generator(0)
        return self._np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random = value
        self._np_random_seed = -1

    @property
    def vehicle_params(self):
        """The simulated vehicle this episode (see :class:`quadenv.sim.disturbances.Disturbances`)."""
        return self._batch.vehicle_params(0)

    @property
    def delays(self) -> tuple[int, int]:
        """This episode's action latency and observation delay [control steps] (see
        :class:`quadenv.sim.disturbances.Disturbances`)."""
        return self._batch.episode_delays(0)

    @property
    def state(self) -> np.ndarray:
        """The physical 12-state (a copy; layout of :mod:`quadenv.sim.conventions`)."""
        return self._batch.state[0].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # a reset that raises (a bad seed or option) changes nothing, the generator included
        if seed is not None:
            rng, rng_seed = seeding.np_random(seed)
        elif self._np_random is not None:  # the batch's, which the step keeps up to date
            rng = self._np_random
        else:
            rng = self.np_random
        b = self._batch
        plan = b.plan_episode(0, rng, options)
        if seed is not None:  # the reset goes ahead: what gymnasium.Env.reset(seed=seed) does
            self._np_random, self._np_random_seed = rng, rng_seed
        b.begin_episode(0, rng, plan)
        b.run()  # the kernel writes the episode and its first observation
        self._needs_reset = False
        self._trail.clear()
        self._trail.append(b.state[0, 0:3].copy())
        if self.render_mode == "human":
            self.render()
        return b.obs[0].copy(), b.info()

    def step(self, action):
        if self._needs_reset:
            raise ResetNeeded("call reset() before step(): the env has no episode yet")
        b = self._batch
        if type(action) is not np.ndarray or action.shape != (4,) or action.dtype.kind != "f":
            action = check_action(action, (4,))  # raises for a wrong shape
        b._action0[:] = action  # a non-finite one draws nothing and changes nothing (below)
        b.step()
        info = b.info()
        if "termination_reason" in info:
            if b.code[0] == INVALID_ACTION:  # the kernel left the env unchanged
                raise ValueError(f"action must be finite, got {action!r}")
            terminated = True
        else:
            terminated = False
        if self.render_mode is not None:
            self._trail.append(b.state[0, 0:3].copy())
            if self.render_mode == "human":
                self.render()
        return b._obs0.copy(), b.out.item(OUT.reward, 0), terminated, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._needs_reset:
            raise ResetNeeded("call reset() before render(): the env has no episode yet")
        frame = self._frame()
        if self.render_mode == "human":
            if self._window is None:
                self._window = Window(frame.shape, self.metadata["render_fps"])
            self._window.show(frame)
            return None
        return frame

    def _frame(self) -> np.ndarray:
        from quadenv.envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer()
        b = self._batch
        course = b.goals[0, : b.ibuf[0, IROW.count]]
        return self._renderer.draw(
            b.state[0],
            trail=np.array(self._trail),
            wind=b.force[0] if b.disturbances.has_wind else None,
            **b.task.render_targets(course, b.ibuf[0], b.ibuf[0, IROW.elapsed] * b.dt),
        )

    def close(self) -> None:
        self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None

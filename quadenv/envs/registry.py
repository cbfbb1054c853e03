"""A task's env classes, its registration with Gymnasium, and the tasks the tools know.

:func:`env_classes` makes the single and the native vector env of a task (``HoverEnv`` and
``HoverVectorEnv`` for ``HoverTask``), with the task's env card (``Task.card``) as their
docstring. :func:`register_task` registers a task of one's own under an env id, so that
``gymnasium.make`` and ``gymnasium.make_vec`` build it and ``quadenv train``, ``eval`` and
``benchmark`` find it (:func:`registered_tasks`); the shipped tasks are registered by
``import quadenv`` (:mod:`quadenv.shipped`).
"""

from __future__ import annotations

import importlib
import sys

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from quadenv.envs.single import QuadEnv
from quadenv.envs.vector import QuadVectorEnv
from quadenv.shipped import SHIPPED_TASKS, env_name
from quadenv.tasks.base import Task, fill_card

_REGISTERED: dict[str, type] = {}  # env id -> task class, registered by register_task


def env_classes(task: type, module: str | None = None) -> tuple[type, type]:
    """The single and the native vector env class of a task class: ``<Name>Env`` and
    ``<Name>VectorEnv`` (``Name``: the class name without its ``Task`` suffix), each with
    ``TASK = task`` and the task's card filled in as docstring, defined in ``module`` (default:
    the task's)."""
    if not (isinstance(task, type) and issubclass(task, Task)):
        raise ValueError(f"task must be a quadenv task class (quadenv.tasks.base.Task), got {task!r}")
    name = env_name(task.__name__)
    module = module or task.__module__
    doc = fill_card(task.card.replace("{task}", task.__name__), task())
    single = type(f"{name}Env", (QuadEnv,), {"TASK": task, "__doc__": doc, "__module__": module})
    vector_doc = f"Vector version of :class:`{module}.{name}Env` (same card).\n" + doc
    attributes = {"TASK": task, "__doc__": vector_doc, "__module__": module}
    vector = type(f"{name}VectorEnv", (QuadVectorEnv,), attributes)
    return single, vector


def register_task(
    env_id: str,
    task: type,
    max_episode_steps: int | None,
    *,
    env: type | None = None,
    vector_env: type | None = None,
) -> None:
    """Register ``task`` (a task class) under ``env_id`` (``"namespace/Name-v0"``) with Gymnasium,
    its single env ``env`` and vector env ``vector_env`` (default: :func:`env_classes`, set as
    attributes of the task's module where it has none of that name, so that the entry points
    name them), truncated after ``max_episode_steps``; the tools find it from here on
    (:func:`registered_tasks`). Registering the same task again does nothing."""
    if _REGISTERED.get(env_id) is task and env_id in gym.registry:
        return
    made = env_classes(task) if env is None or vector_env is None else (env, vector_env)
    env, vector_env = env or made[0], vector_env or made[1]
    for cls in (env, vector_env):
        if not (isinstance(cls, type) and issubclass(cls, (QuadEnv, QuadVectorEnv))):
            raise ValueError(f"env classes must derive from QuadEnv or QuadVectorEnv, got {cls!r}")
        module = sys.modules.get(cls.__module__)
        if module is not None and not hasattr(module, cls.__name__):
            setattr(module, cls.__name__, cls)
    gym.register(
        env_id,
        entry_point=f"{env.__module__}:{env.__name__}",
        vector_entry_point=f"{vector_env.__module__}:{vector_env.__name__}",
        max_episode_steps=max_episode_steps,
    )
    _REGISTERED[env_id] = task


def task_class(env_id: str) -> type | None:
    """The task class of a registered env id whose env is a quadenv env, else None
    (``gymnasium.error.Error`` for an unknown id)."""
    entry = gym.spec(env_id).entry_point
    cls = load_env_creator(entry) if isinstance(entry, str) else entry
    if isinstance(cls, type) and issubclass(cls, QuadEnv):
        return getattr(cls, "TASK", None)
    return None


def registered_tasks() -> dict[str, type]:
    """Env id -> task class of the shipped tasks and those registered by :func:`register_task`."""
    tasks = {}
    for env_id, path, _ in SHIPPED_TASKS:
        module, _, name = path.partition(":")
        tasks[env_id] = getattr(importlib.import_module(module), name)
    tasks.update(_REGISTERED)
    return tasks
